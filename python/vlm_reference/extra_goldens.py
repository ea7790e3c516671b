#!/usr/bin/env python3
"""Extra fixtures next to the output of the tiny-model generator (run that first).

Usage:
    python extra_goldens.py [TINY_DIR]     (default: <repo>/data/fixtures/tiny_vlms)

Adds, per model directory:
  config_hub.json           the same model written the way transformers 4.x / the Hub wrote it:
                            smolvlm2 + gemma3: `rope_theta` / `rope_scaling` / `rope_local_base_freq` /
                            `sliding_window_pattern` instead of `rope_parameters` / `layer_types`, `torch_dtype`;
                            qwen2.5-vl: flat (text keys at top level), `rope_scaling: {type: mrope, mrope_section}`,
                            vision `in_chans`.
  preprocessor_config.json  the Hub image-processor file (settings at top level + `processor_class`; Qwen with
                            `min_pixels` / `max_pixels`) equivalent to the inline `image_processor` of the v5
                            processor_config.json.
and, for smolvlm2_tiny only:
  model_bf16.safetensors    every floating tensor of model.safetensors cast to bfloat16 (same names)
  golden_bf16.safetensors   logits of the golden prompts computed by transformers from that bf16 checkpoint
                            upcast to float32 (weights bf16 -> f32 exactly, compute f32, eager)
  golden_bf16.json          manifest.

Every file is verified before it is written: config_hub.json loaded by transformers 5 with the same weights must
reproduce golden.safetensors' logits exactly; preprocessor_config.json alone must reproduce the golden
pixel_values, and the whole directory loaded with AutoProcessor must still give the golden input_ids/pixel_values.
The verification results go to extra_goldens.json in TINY_DIR.
"""
import copy
import json
import os
import shutil
import sys
import tempfile

import numpy as np
import torch
from PIL import Image
from safetensors import safe_open
from safetensors.torch import load_file, save_file

torch.set_num_threads(2)
torch.use_deterministic_algorithms(True, warn_only=True)

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
TINY = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(REPO, "data", "fixtures", "tiny_vlms"))

MODELS = {
    "smolvlm2_tiny": "SmolVLMForConditionalGeneration",
    "gemma3_tiny": "Gemma3ForConditionalGeneration",
    "qwen2_5_vl_tiny": "Qwen2_5_VLForConditionalGeneration",
}


def jload(p):
    with open(p) as f:
        return json.load(f)


def jdump(obj, p):
    with open(p, "w") as f:
        json.dump(obj, f, indent=2, sort_keys=False)
        f.write("\n")


def legacy_dtype(cfg):
    cfg = dict(cfg)
    if "dtype" in cfg:
        cfg["torch_dtype"] = cfg.pop("dtype")
    return cfg


# ------------------------------------------------------------------------------ hub configs
def hub_config_smolvlm(v5):
    hub = legacy_dtype(v5)
    if "_pad_token_id" in hub:
        hub["pad_token_id"] = hub.pop("_pad_token_id")
    tc = dict(hub["text_config"])
    rp = tc.pop("rope_parameters")
    assert rp["rope_type"] == "default", rp
    tc["rope_theta"] = rp["rope_theta"]
    tc["rope_scaling"] = None
    hub["text_config"] = tc
    hub["transformers_version"] = "4.50.0"
    return hub


def hub_config_gemma3(v5):
    hub = legacy_dtype(v5)
    tc = dict(hub["text_config"])
    rp = tc.pop("rope_parameters")
    full, slid = rp["full_attention"], rp["sliding_attention"]
    assert slid["rope_type"] == "default", slid
    tc["rope_theta"] = full["rope_theta"]
    tc["rope_local_base_freq"] = slid["rope_theta"]
    tc["rope_scaling"] = (None if full["rope_type"] == "default"
                          else {k: v for k, v in full.items() if k != "rope_theta"})
    # layer_types -> sliding_window_pattern (layer i is full iff (i+1) % pattern == 0)
    lt = tc.pop("layer_types")
    pat = tc.pop("_sliding_window_pattern", None)
    full_idx = [i for i, t in enumerate(lt) if t == "full_attention"]
    pattern = full_idx[0] + 1
    assert lt == ["sliding_attention" if (i + 1) % pattern else "full_attention" for i in range(len(lt))], lt
    tc["sliding_window_pattern"] = pattern
    tc.pop("use_bidirectional_attention", None)  # not a 4.x Gemma-3 key (it is False here)
    hub["text_config"] = tc
    hub["transformers_version"] = "4.50.0"
    return hub


def hub_config_qwen(v5):
    v5 = legacy_dtype(v5)
    tc = dict(v5["text_config"])
    vc = dict(v5["vision_config"])
    hub = {"architectures": v5["architectures"], "model_type": "qwen2_5_vl"}
    for k in ("image_token_id", "video_token_id", "vision_start_token_id", "vision_end_token_id"):
        hub[k] = v5[k]
    hub["vision_token_id"] = 11  # <|vision_pad|> in the tiny vocabulary (Hub: 151654)
    rp = tc.pop("rope_parameters")
    assert rp["rope_type"] == "default", rp
    tc.pop("model_type")
    lt = tc.pop("layer_types")
    assert all(t == "full_attention" for t in lt) and not tc["use_sliding_window"]
    if tc.get("sliding_window") is None:
        tc["sliding_window"] = tc["max_position_embeddings"]  # 4.x always wrote an int; unused without use_sliding_window
    for k, v in tc.items():
        hub[k] = v
    hub["rope_theta"] = rp["rope_theta"]
    hub["rope_scaling"] = {"type": "mrope", "mrope_section": rp["mrope_section"]}
    hub["tie_word_embeddings"] = v5["tie_word_embeddings"]
    hub["torch_dtype"] = v5.get("torch_dtype", "float32")
    vrp = vc.pop("rope_parameters", None)
    assert vrp is None or vrp.get("rope_theta", 10000.0) == 10000.0, vrp  # 4.x hard-codes 10000 in the vision rotary
    vc.pop("model_type", None)
    vc.pop("initializer_range", None)
    vc["in_chans"] = vc.pop("in_channels")
    vc["spatial_patch_size"] = vc["patch_size"]
    hub["vision_config"] = vc
    hub["transformers_version"] = "4.49.0.dev0"
    return hub


HUB_CONFIG = {"smolvlm2_tiny": hub_config_smolvlm, "gemma3_tiny": hub_config_gemma3, "qwen2_5_vl_tiny": hub_config_qwen}


# ------------------------------------------------------------------------------ hub preprocessor configs
def hub_preprocessor(name, proc_cfg):
    ip = dict(proc_cfg["image_processor"])
    out = {}
    if name == "qwen2_5_vl_tiny":
        size = ip.pop("size")
        out["min_pixels"] = size["shortest_edge"]
        out["max_pixels"] = size["longest_edge"]
    out.update(ip)
    if name == "gemma3_tiny":
        out["image_seq_length"] = proc_cfg["image_seq_length"]
    out["processor_class"] = proc_cfg["processor_class"]
    return out


def golden_tensors(d, prefix=""):
    f = safe_open(os.path.join(d, "golden.safetensors"), "pt")
    return {k: f.get_tensor(k) for k in f.keys()}


def model_inputs(name, g, gjson, prefix=""):
    keys = gjson["input_keys"]
    inp = {}
    for k in keys:
        t = g[prefix + k]
        if k in ("input_ids", "attention_mask", "token_type_ids", "mm_token_type_ids"):
            t = t.unsqueeze(0)
        elif k in ("pixel_values", "pixel_attention_mask") and name == "smolvlm2_tiny":
            t = t.unsqueeze(0)  # (1, tiles, ...)
        inp[k] = t
    if "pixel_attention_mask" in inp:
        inp["pixel_attention_mask"] = inp["pixel_attention_mask"].bool()
    return inp


def load_model(arch, cfg_dir, state_dict=None, weights_dir=None):
    import transformers

    cls = getattr(transformers, arch)
    if state_dict is None:
        return cls.from_pretrained(cfg_dir, dtype=torch.float32, attn_implementation="eager").eval()
    cfg = transformers.AutoConfig.from_pretrained(cfg_dir)
    tmp = tempfile.mkdtemp()
    try:
        cfg.save_pretrained(tmp)
        save_file(state_dict, os.path.join(tmp, "model.safetensors"), metadata={"format": "pt"})
        return cls.from_pretrained(tmp, dtype=torch.float32, attn_implementation="eager").eval()
    finally:
        shutil.rmtree(tmp)


def check_hub_config(name, arch, d, hub_cfg, g, gjson):
    tmp = tempfile.mkdtemp()
    try:
        jdump(hub_cfg, os.path.join(tmp, "config.json"))
        shutil.copy(os.path.join(d, "model.safetensors"), tmp)
        m = load_model(arch, tmp)
        with torch.no_grad():
            logits = m(**model_inputs(name, g, gjson)).logits[0]
            t_ids = g["text_only.input_ids"].unsqueeze(0)
            t_logits = m(input_ids=t_ids, attention_mask=torch.ones_like(t_ids)).logits[0]
        diff = (logits - g["logits"]).abs().max().item()
        tdiff = (t_logits - g["text_only.logits"]).abs().max().item()
        tc = m.config.get_text_config()
        return {"max_abs_logit_diff": diff, "text_only_max_abs_logit_diff": tdiff,
                "loaded_rope_parameters": tc.rope_parameters,
                "loaded_layer_types": getattr(tc, "layer_types", None)}
    finally:
        shutil.rmtree(tmp)


def check_preprocessor(name, d, pre, g, gjson, images):
    from transformers import AutoImageProcessor, AutoProcessor

    res = {}
    tmp = tempfile.mkdtemp()
    try:
        jdump(pre, os.path.join(tmp, "preprocessor_config.json"))
        ip = AutoImageProcessor.from_pretrained(tmp)
        res["image_processor_class"] = type(ip).__name__
        for tag, img in images.items():
            out = ip(images=[img] if name != "smolvlm2_tiny" else [[img]], return_tensors="pt")
            pv = out["pixel_values"]
            key = {"smolvlm2_tiny": f"{tag}.torchvision.pixel_values", "gemma3_tiny": f"{tag}.torchvision.pixel_values",
                   "qwen2_5_vl_tiny": "pixel_values" if tag == "square" else "wide.pixel_values"}[name]
            ref = g[key]
            pv = pv.reshape(ref.shape)
            res[f"{tag}.max_abs_pixel_diff"] = (pv - ref).abs().max().item()
            if name == "qwen2_5_vl_tiny":
                gk = "image_grid_thw" if tag == "square" else "wide.image_grid_thw"
                res[f"{tag}.grid_equal"] = bool(torch.equal(out["image_grid_thw"], g[gk]))
    finally:
        shutil.rmtree(tmp)
    return res


def check_dir_processor(name, d, g, gjson, images):
    """With preprocessor_config.json beside processor_config.json, AutoProcessor(dir) must be unchanged."""
    from transformers import AutoProcessor

    proc = AutoProcessor.from_pretrained(d)
    img = images["square"]
    imgs = [[img]] if name == "smolvlm2_tiny" else [img]
    # prompt_text is the rendered chat template (it already holds <bos> for Gemma), so no special tokens are added,
    # as apply_chat_template(tokenize=True) does when the goldens are made
    out = proc(text=[gjson["prompt_text"]], images=imgs, return_tensors="pt", add_special_tokens=False)
    pv_ref = g["pixel_values"]
    return {"input_ids_equal": bool(torch.equal(out["input_ids"][0], g["input_ids"])),
            "max_abs_pixel_diff": (out["pixel_values"].reshape(pv_ref.shape) - pv_ref).abs().max().item()}


# ------------------------------------------------------------------------------ bf16
def bf16_golden(name, arch, d, g, gjson):
    sd = load_file(os.path.join(d, "model.safetensors"))
    bf = {k: (v.to(torch.bfloat16) if v.is_floating_point() else v).contiguous() for k, v in sd.items()}
    save_file(bf, os.path.join(d, "model_bf16.safetensors"), metadata={"format": "pt"})
    bf = load_file(os.path.join(d, "model_bf16.safetensors"))
    up = {k: (v.to(torch.float32) if v.is_floating_point() else v) for k, v in bf.items()}
    m = load_model(arch, d, state_dict=up)
    # the loaded float32 parameters must be exactly the bf16 values
    msd = m.state_dict()
    for k, v in up.items():
        assert torch.equal(msd[k], v), k
    out = {}
    with torch.no_grad():
        inp = model_inputs(name, g, gjson)
        out["logits"] = m(**inp).logits[0].contiguous()
        t_ids = g["text_only.input_ids"].unsqueeze(0)
        out["text_only.logits"] = m(input_ids=t_ids, attention_mask=torch.ones_like(t_ids)).logits[0].contiguous()
        gen = m.generate(**inp, max_new_tokens=8, do_sample=False, eos_token_id=None, pad_token_id=0,
                         output_scores=True, return_dict_in_generate=True)
    ids = gen.sequences[0, inp["input_ids"].shape[1]:]
    gaps = [float(torch.topk(s[0], 2).values.diff().abs()) for s in gen.scores]
    out["input_ids"] = g["input_ids"].clone()
    out["text_only.input_ids"] = g["text_only.input_ids"].clone()
    out["generated_ids"] = ids.to(torch.int64).contiguous()
    save_file(out, os.path.join(d, "golden_bf16.safetensors"), metadata={"format": "pt"})
    max_w_err = max((sd[k] - up[k]).abs().max().item() for k in sd if sd[k].is_floating_point())
    manifest = {
        "source": "model_bf16.safetensors = every float tensor of model.safetensors cast with torch .to(bfloat16) "
                  "(round-to-nearest-even); golden_bf16.safetensors = transformers forward of that checkpoint "
                  "upcast to float32 (exact), float32 compute, eager attention, same inputs as golden.safetensors "
                  "(pixel_values / masks: take them from golden.safetensors)",
        "tensors": {k: {"dtype": str(v.dtype).replace("torch.", ""), "shape": list(v.shape)} for k, v in out.items()},
        "generated_ids": ids.tolist(),
        "greedy_min_top2_gap": min(gaps),
        "generated_ids_equal_f32_golden": ids.tolist() == gjson["generated_ids"],
        "max_abs_weight_change_f32_to_bf16": max_w_err,
        "max_abs_logit_diff_vs_f32_golden": (out["logits"] - g["logits"]).abs().max().item(),
        "text_only_max_abs_logit_diff_vs_f32_golden": (out["text_only.logits"] - g["text_only.logits"]).abs().max().item(),
    }
    jdump(manifest, os.path.join(d, "golden_bf16.json"))
    return manifest


def main():
    images = {"square": Image.open(os.path.join(TINY, "images", "gradient_64x64.png")).convert("RGB"),
              "wide": Image.open(os.path.join(TINY, "images", "pattern_80x48.png")).convert("RGB")}
    report = {}
    for name, arch in MODELS.items():
        d = os.path.join(TINY, name)
        g = golden_tensors(d)
        gjson = jload(os.path.join(d, "golden.json"))
        v5 = jload(os.path.join(d, "config.json"))
        rep = {}
        hub = HUB_CONFIG[name](copy.deepcopy(v5))
        rep["config_hub"] = check_hub_config(name, arch, d, hub, g, gjson)
        assert rep["config_hub"]["max_abs_logit_diff"] == 0.0, rep
        assert rep["config_hub"]["text_only_max_abs_logit_diff"] == 0.0, rep
        jdump(hub, os.path.join(d, "config_hub.json"))

        pre = hub_preprocessor(name, jload(os.path.join(d, "processor_config.json")))
        rep["preprocessor_config"] = check_preprocessor(name, d, pre, g, gjson, images)
        for k, v in rep["preprocessor_config"].items():
            if k.endswith("pixel_diff"):
                assert v == 0.0, (name, rep)
            if k.endswith("grid_equal"):
                assert v, (name, rep)
        jdump(pre, os.path.join(d, "preprocessor_config.json"))
        rep["dir_processor_after_adding"] = check_dir_processor(name, d, g, gjson, images)
        assert rep["dir_processor_after_adding"]["input_ids_equal"], rep
        assert rep["dir_processor_after_adding"]["max_abs_pixel_diff"] == 0.0, rep

        if name == "smolvlm2_tiny":
            rep["bf16"] = bf16_golden(name, arch, d, g, gjson)
        report[name] = rep
        print(name, json.dumps(rep, default=str)[:600], flush=True)
    import transformers

    report["_versions"] = {"torch": torch.__version__, "transformers": transformers.__version__}
    jdump(report, os.path.join(TINY, "extra_goldens.json"))


if __name__ == "__main__":
    main()
