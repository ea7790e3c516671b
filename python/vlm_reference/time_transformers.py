#!/usr/bin/env python3
"""CPU speed of the transformers reference on SmolLM2-135M-Instruct (GGUF, dequantised to float32).

Usage:
    python time_transformers.py PATH/TO/SmolLM2-135M-Instruct.Q4_1.gguf [--runs 3] [--threads 2] [--attn eager]
        [--prompt TEXT]

The user message is --prompt, by default prompt (a) of smollm2_reference.py (ChatML with the template's default
system prompt); scripts/bench_vs_llamacpp.py runs this script for its transformers rows. One warm-up, then per run:
  prefill  = one forward of the whole prompt with a fresh cache (torch.no_grad), wall time;
  decode   = model.generate(greedy, min_new_tokens = max_new_tokens = 64); tokens/s = 64 / wall time of that call
             (includes its own prefill, like the quiet-machine figures in python/vlm_reference/README.md), and
             decode_only_tokens_per_s = 63 / (generate time - prefill time of the same run).
Prints one JSON object: {prefill_tokens, prefill_s, decode_tokens_per_s: [..], decode_only_tokens_per_s: [..],
peak_rss_mb, ...}; decode_cpu_time_over_wall (process CPU time / wall time per generate
call) shows contention: about --threads on an idle machine, ~1 or less when other processes take the cores.
"""
import argparse
import json
import os
import platform
import resource
import time

import torch


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("gguf")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--attn", default="eager")
    ap.add_argument("--new-tokens", type=int, default=64)
    ap.add_argument("--prompt", default="What is the capital of France? Answer in one sentence.")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    import transformers
    from transformers import AutoModelForCausalLM, AutoTokenizer

    d, name = os.path.split(os.path.abspath(a.gguf))
    t0 = time.perf_counter()
    tok = AutoTokenizer.from_pretrained(d, gguf_file=name)
    t1 = time.perf_counter()
    major, minor = (int(x) for x in transformers.__version__.split(".")[:2])
    dtype_kw = "dtype" if (major, minor) >= (4, 56) else "torch_dtype"
    model = AutoModelForCausalLM.from_pretrained(d, gguf_file=name, attn_implementation=a.attn,
                                                 **{dtype_kw: torch.float32})
    model.eval()
    t2 = time.perf_counter()
    msgs = [{"role": "user", "content": a.prompt}]
    text = tok.apply_chat_template(msgs, add_generation_prompt=True, tokenize=False)
    ids = torch.tensor([tok.encode(text, add_special_tokens=False)])
    am = torch.ones_like(ids)
    n = a.new_tokens

    def gen():
        return model.generate(ids, attention_mask=am, do_sample=False, min_new_tokens=n, max_new_tokens=n,
                              temperature=None, top_p=None, top_k=None)

    with torch.no_grad():
        gen()  # warm-up
        prefill, tps, dtps, outs, cpu_ratio = [], [], [], [], []
        for _ in range(a.runs):
            s = time.perf_counter()
            model(input_ids=ids, attention_mask=am, use_cache=True)
            p = time.perf_counter() - s
            s, c = time.perf_counter(), time.process_time()
            out = gen()
            g = time.perf_counter() - s
            cpu_ratio.append((time.process_time() - c) / g)
            assert out.shape[1] - ids.shape[1] == n
            prefill.append(p)
            tps.append(n / g)
            dtps.append((n - 1) / (g - p))
            outs.append(out[0, ids.shape[1]:].tolist())
    res = {
        "prefill_tokens": ids.shape[1],
        "prefill_s": [round(x, 4) for x in prefill],
        "decode_tokens": n,
        "decode_tokens_per_s": [round(x, 3) for x in tps],
        "decode_only_tokens_per_s": [round(x, 3) for x in dtps],
        "decode_cpu_time_over_wall": [round(x, 2) for x in cpu_ratio],  # ~threads when the cores are free
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "tokenizer_load_s": round(t1 - t0, 2),
        "model_load_s": round(t2 - t1, 2),
        "same_ids_every_run": all(o == outs[0] for o in outs),
        "first_ids": outs[0][:10],
        "threads": torch.get_num_threads(),
        "attn_implementation": a.attn,
        "torch": torch.__version__,
        "transformers": transformers.__version__,
        "cpu": platform.processor() or platform.machine(),
        "loadavg_at_end": list(os.getloadavg()),
    }
    print(json.dumps(res))


if __name__ == "__main__":
    main()
