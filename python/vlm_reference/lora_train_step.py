#!/usr/bin/env python3
"""One LoRA training step on the tiny SmolVLM2 model: a golden for a Rust LoRA fine-tuning loop.

Usage:
    python lora_train_step.py [TINY_DIR]      (default: <repo>/data/fixtures/tiny_vlms)

Inputs: TINY_DIR/smolvlm2_tiny (base weights, processor) and TINY_DIR/smolvlm2_tiny/lora (PEFT adapter, r=4,
alpha=4, all-linear, lora_dropout 0, random non-zero A and B).

Batch: 2 records, each a user turn with one image + question and an assistant answer, rendered with the model's chat
template (add_generation_prompt=False) and processed together by the SmolVLM processor (right padding, pad id 2).

Labels (assistant tokens only): let P = the token ids of the same conversation without the assistant turn, rendered
with add_generation_prompt=True (ends in "Assistant:"); the full sequence's first len(P) ids equal P (checked).
labels[t] = input_ids[t] for len(P) <= t < len(P) + n_answer where the answer span is the assistant content
(" " + text, as the template writes it) followed by <end_of_utterance>; the template's final "\\n" after
<end_of_utterance>, every prompt/image token and all padding get -100.
Loss = mean over all labelled positions of the batch of cross_entropy(logits[:, t-1], labels[:, t]) (the usual
causal shift; token-level mean over both records together, not mean of per-record means). The model runs in eval()
mode (no dropout anywhere; LoRA dropout is 0 anyway), float32, eager attention; only lora_A / lora_B are trainable.
Optimiser: torch.optim.AdamW(lr=2e-4, betas=(0.9, 0.999), eps=1e-8, weight_decay=0.0, amsgrad=False,
foreach=False), one step from fresh state (step 1: m = 0.1 g, v = 0.001 g^2, bias-corrected update
lr * g / (|g| + eps)).

Writes TINY_DIR/smolvlm2_tiny/train_step_golden.safetensors + train_step_golden.json.
Tensor names: `grad.<peft name>` and `updated.<peft name>` where <peft name> is the key used in
lora/adapter_model.safetensors (e.g. base_model.model.model.text_model.layers.0.self_attn.q_proj.lora_A.weight);
`input_ids`, `attention_mask`, `labels` [2, L] int64, `pixel_values` [2, 5, 3, 32, 32] f32,
`pixel_attention_mask` [2, 5, 32, 32] u8, `loss` [1], `loss_after_step` [1], `per_record_loss_sum` [2],
`per_record_token_count` [2].
"""
import json
import os
import sys

import torch
from PIL import Image
from safetensors.torch import load_file, save_file

torch.set_num_threads(2)
torch.use_deterministic_algorithms(True, warn_only=True)
torch.manual_seed(0)

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
TINY = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(REPO, "data", "fixtures", "tiny_vlms"))

RECORDS = [
    ("gradient_64x64.png", "What is in the image?", "A red and green gradient."),
    ("pattern_80x48.png", "Describe the picture.", "A small pattern of stripes."),
]
LR, BETAS, EPS, WD = 2e-4, (0.9, 0.999), 1e-8, 0.0


def main():
    from peft import PeftModel
    from transformers import AutoProcessor, SmolVLMForConditionalGeneration

    d = os.path.join(TINY, "smolvlm2_tiny")
    proc = AutoProcessor.from_pretrained(d)
    proc.tokenizer.padding_side = "right"
    tok = proc.tokenizer
    eou = tok.convert_tokens_to_ids("<end_of_utterance>")

    texts, prompts, images, answers = [], [], [], []
    for img_name, q, a in RECORDS:
        img = Image.open(os.path.join(TINY, "images", img_name)).convert("RGB")
        user = {"role": "user", "content": [{"type": "image"}, {"type": "text", "text": q}]}
        asst = {"role": "assistant", "content": [{"type": "text", "text": a}]}
        texts.append(proc.apply_chat_template([user, asst], add_generation_prompt=False, tokenize=False))
        prompts.append(proc.apply_chat_template([user], add_generation_prompt=True, tokenize=False))
        images.append([img])
        answers.append(a)
    batch = proc(text=texts, images=images, return_tensors="pt", padding=True, add_special_tokens=False)
    labels = torch.full_like(batch["input_ids"], -100)
    spans = []
    for i in range(len(RECORDS)):
        p_ids = proc(text=[prompts[i]], images=[images[i]], return_tensors="pt", add_special_tokens=False)["input_ids"][0]
        ids = batch["input_ids"][i]
        n_real = int(batch["attention_mask"][i].sum())
        assert torch.equal(ids[: len(p_ids)], p_ids), "prompt is not a token prefix of the full conversation"
        # answer span: from the end of the prompt up to and including <end_of_utterance>
        rest = ids[len(p_ids):n_real].tolist()
        end = rest.index(eou) + 1
        start = len(p_ids)
        labels[i, start:start + end] = ids[start:start + end]
        assert tok.decode(ids[n_real - 1:n_real]) == "\n"  # the template's trailing newline stays unlabelled
        spans.append({"start": start, "end_exclusive": start + end, "n_real_tokens": n_real,
                      "labelled_text": tok.decode(ids[start:start + end]),
                      "unlabelled_tail": tok.decode(ids[start + end:n_real])})

    base = SmolVLMForConditionalGeneration.from_pretrained(d, dtype=torch.float32, attn_implementation="eager")
    model = PeftModel.from_pretrained(base, os.path.join(d, "lora"), is_trainable=True)
    model.eval()
    named = {n: p for n, p in model.named_parameters() if p.requires_grad}
    assert all(".lora_A." in n or ".lora_B." in n for n in named), [n for n in named if "lora" not in n]
    adapter_keys = set(load_file(os.path.join(d, "lora", "adapter_model.safetensors")).keys())

    def peft_name(n):
        return n.replace(".default.weight", ".weight")

    assert {peft_name(n) for n in named} == adapter_keys

    fwd = dict(input_ids=batch["input_ids"], attention_mask=batch["attention_mask"],
               pixel_values=batch["pixel_values"], pixel_attention_mask=batch["pixel_attention_mask"])
    out = model(**fwd)
    logits = out.logits.float()
    shift_logits = logits[:, :-1].reshape(-1, logits.shape[-1])
    shift_labels = labels[:, 1:].reshape(-1)
    loss = torch.nn.functional.cross_entropy(shift_logits, shift_labels, ignore_index=-100, reduction="mean")
    with torch.no_grad():
        per_tok = torch.nn.functional.cross_entropy(shift_logits, shift_labels, ignore_index=-100,
                                                    reduction="none").view(len(RECORDS), -1)
        per_rec_sum = per_tok.sum(1)
        per_rec_cnt = (labels[:, 1:] != -100).sum(1)
        hf_loss = model(**fwd, labels=labels).loss.item()
    opt = torch.optim.AdamW(list(named.values()), lr=LR, betas=BETAS, eps=EPS, weight_decay=WD, amsgrad=False,
                            foreach=False)
    opt.zero_grad()
    loss.backward()
    grads = {peft_name(n): p.grad.detach().clone() for n, p in named.items()}
    before = {peft_name(n): p.detach().clone() for n, p in named.items()}
    opt.step()
    updated = {peft_name(n): p.detach().clone() for n, p in named.items()}
    with torch.no_grad():
        logits2 = model(**fwd).logits.float()
        loss2 = torch.nn.functional.cross_entropy(logits2[:, :-1].reshape(-1, logits2.shape[-1]), shift_labels,
                                                  ignore_index=-100, reduction="mean").item()

    # independent AdamW step-1 formula check
    max_formula_err = 0.0
    for k in grads:
        g = grads[k].double()
        m_hat = (1 - BETAS[0]) * g / (1 - BETAS[0])
        v_hat = (1 - BETAS[1]) * g * g / (1 - BETAS[1])
        exp = before[k].double() - LR * m_hat / (v_hat.sqrt() + EPS)
        max_formula_err = max(max_formula_err, (exp - updated[k].double()).abs().max().item())

    t = {}
    for k in sorted(grads):
        t["grad." + k] = grads[k].contiguous()
        t["updated." + k] = updated[k].contiguous()
    t["input_ids"] = batch["input_ids"].to(torch.int64).contiguous()
    t["attention_mask"] = batch["attention_mask"].to(torch.int64).contiguous()
    t["labels"] = labels.to(torch.int64).contiguous()
    t["pixel_values"] = batch["pixel_values"].float().contiguous()
    t["pixel_attention_mask"] = batch["pixel_attention_mask"].to(torch.uint8).contiguous()
    t["loss"] = torch.tensor([loss.item()], dtype=torch.float32)
    t["loss_after_step"] = torch.tensor([loss2], dtype=torch.float32)
    t["per_record_loss_sum"] = per_rec_sum.float().contiguous()
    t["per_record_token_count"] = per_rec_cnt.to(torch.int64).contiguous()
    st = os.path.join(d, "train_step_golden.safetensors")
    save_file(t, st, metadata={"format": "pt"})

    import peft
    import transformers

    manifest = {
        "description": __doc__.split("Writes")[0].strip(),
        "versions": {"torch": torch.__version__, "transformers": transformers.__version__, "peft": peft.__version__},
        "records": [{"image": r[0], "question": r[1], "answer": r[2], "full_text": texts[i], "prompt_text": prompts[i],
                     **spans[i]} for i, r in enumerate(RECORDS)],
        "padding": {"side": "right", "pad_token_id": tok.pad_token_id},
        "optimizer": {"name": "AdamW (torch.optim.AdamW, decoupled weight decay)", "lr": LR, "betas": list(BETAS),
                      "eps": EPS, "weight_decay": WD, "amsgrad": False, "steps": 1},
        "loss": loss.item(),
        "loss_from_transformers_labels": hf_loss,
        "loss_after_step": loss2,
        "n_labelled_tokens": int(per_rec_cnt.sum()),
        "n_trainable_tensors": len(grads),
        "n_trainable_params": int(sum(v.numel() for v in grads.values())),
        "max_abs_grad": max(v.abs().max().item() for v in grads.values()),
        "min_abs_grad": min(v.abs().min().item() for v in grads.values()),
        "max_abs_update": max((updated[k] - before[k]).abs().max().item() for k in grads),
        "adamw_step1_formula_max_abs_err": max_formula_err,
        "tensors": {k: {"dtype": str(v.dtype).replace("torch.", ""), "shape": list(v.shape)} for k, v in t.items()},
        "bytes": os.path.getsize(st),
    }
    with open(os.path.join(d, "train_step_golden.json"), "w") as f:
        json.dump(manifest, f, indent=1)
        f.write("\n")
    print(json.dumps({k: manifest[k] for k in ("loss", "loss_from_transformers_labels", "loss_after_step",
                                               "n_labelled_tokens", "n_trainable_tensors", "max_abs_update",
                                               "min_abs_grad", "adamw_step1_formula_max_abs_err", "bytes")}))
    for s in spans:
        print(s)


if __name__ == "__main__":
    main()
