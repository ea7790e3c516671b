#!/usr/bin/env python3
"""The measuring half of scripts/bench-vs-llamacpp.sh (which builds everything and calls this).

Engines, each run once per round, the order rotated every round:
  llama.cpp   llama-bench -p P -n 0 (prefill) and -p 0 -n 64 -d P (64 tokens decoded after a
              P-token context), one repetition after llama-bench's own warm-up, per GGUF;
  mmbt        bt-bench-decode --runs 1 (one warm-up generation, one timed), f32, --nf4 and
              --blocks (the file's Q4_1/Q8_0 blocks multiplied as stored);
  transformers (with --hf-python) a worker in that python: the GGUF dequantised to fp32 through
              transformers' gguf_file= loader, one warm-up generation, one timed.
P is the prompt's token count as bt-bench-decode reports it after the chat template, for the short
prompt (bt-bench-decode's default question) and the long one (LONG_PROMPT below).

Decode tok/s is tokens after the first over the time of the decode steps for mmbt and transformers
(the first token comes out of the prefill) and 64 single-token steps for llama-bench. Peak RSS is
/usr/bin/time's maximum resident set size of each process. The bound of a decode figure is the
read bandwidth (bt-bench-nf4's mem_bw_gbs and, on transparent huge pages as mmbt keeps its dense
weights, mem_bw_huge_gbs, measured before and after the rounds; the highest of them) over the weight bytes one token streams: every tensor's bytes in the GGUF for the llama.cpp
formats (the tied embedding counted once: it is the output head), 4 bytes a weight for f32, and
0.5 bytes a weight plus one f32 absmax per 64 weights for mmbt's NF4 (what its kernel reads). The
KV cache is not counted. The bound of a prefill figure is the f32 GEMM rate bt-bench-nf4 measures
in the same two runs (f32_gemm_gflops: flex's matmul of two 1024 x 1024 matrices on every thread;
the better of the two), against 2 FLOPs per layer weight per prompt token (the attention's own
FLOPs and the head, which runs for the last position only, are not counted). llama.cpp's 8-bit
integer kernels can go past that f32 rate.

Also usable alone: python3 scripts/bench_vs_llamacpp.py --help.
"""

import argparse
import datetime
import json
import os
import platform
import shlex
import statistics
import struct
import subprocess
import sys
import tempfile
import time

# The transformers rows: the reference's own timing script, one run per call.
TIME_TRANSFORMERS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python", "vlm_reference",
                                 "time_transformers.py")

SHORT_PROMPT = "What is the capital of France? Answer in one sentence."

# ≈410 words, ≈500 tokens with SmolLM2's chat template (the count is checked at run time).
LONG_PROMPT = (
    "You control a household robot in a simulated apartment. The robot can navigate to an object, "
    "grasp an object, release what it holds, open and close containers such as cabinets, drawers, "
    "fridges and dishwashers, place an object on top of another, place an object inside a container, "
    "and toggle appliances on or off. Every action either succeeds or fails, and a failed action "
    "leaves the world as it was. The apartment has a kitchen, a living room and a bedroom. In the "
    "kitchen there is a fridge, a dishwasher, two cabinets above the counter, a drawer under the "
    "sink, a stove and a small dining table. On the counter stand three dirty plates, two mugs, a "
    "bowl with leftover soup, a cutting board with half an onion and a knife, and a bottle of olive "
    "oil without its cap. In the living room there is a sofa, a coffee table with a remote control "
    "and an empty glass, a basket for toys and a television that is switched on. Several toys are "
    "scattered on the carpet: a red ball, a wooden train and a teddy bear. In the bedroom there is a "
    "bed and a laundry basket. Two shirts and a pair of socks lie on the floor. The owner comes home "
    "in an hour and asks for the following, in any order that works: the dirty dishes should go into "
    "the dishwasher, and the dishwasher should be switched on once it is closed; the soup bowl should "
    "be put into the fridge; the onion should go into the fridge and the knife into the drawer; the "
    "olive oil should be closed and placed inside a cabinet; the toys should be collected into the "
    "basket; the empty glass should be taken to the kitchen; the television should be switched off; "
    "and the clothes on the bedroom floor should go into the laundry basket. The robot can hold only "
    "one object at a time, cannot place anything inside a closed container, and must be next to an "
    "object before it can grasp it. Think about which tasks depend on each other, which rooms to "
    "visit in which order so that the robot walks as little as possible, and what the robot should do "
    "when an action fails. Then write the plan as a behavior tree in BehaviorTree.CPP XML, with one "
    "Sequence per task, a Fallback wherever an action may fail and a retry is sensible, and short "
    "comments that say what each part of the tree is for."
)

# ggml type id -> (name, bytes per block, weights per block)
GGML_TYPES = {
    0: ("F32", 4, 1), 1: ("F16", 2, 1), 2: ("Q4_0", 18, 32), 3: ("Q4_1", 20, 32), 6: ("Q5_0", 22, 32),
    7: ("Q5_1", 24, 32), 8: ("Q8_0", 34, 32), 9: ("Q8_1", 36, 32), 10: ("Q2_K", 84, 256),
    11: ("Q3_K", 110, 256), 12: ("Q4_K", 144, 256), 13: ("Q5_K", 176, 256), 14: ("Q6_K", 210, 256),
    15: ("Q8_K", 292, 256), 30: ("BF16", 2, 1),
}
NF4_BLOCK = 64


def gguf_tensors(path):
    """[(name, shape, type name, bytes)] of a GGUF file's tensors, from its header."""
    with open(path, "rb") as f:
        def read(fmt):
            return struct.unpack("<" + fmt, f.read(struct.calcsize("<" + fmt)))[0]

        def string():
            return f.read(read("Q")).decode("utf-8", "replace")

        scalar = {0: "B", 1: "b", 2: "H", 3: "h", 4: "I", 5: "i", 6: "f", 7: "?", 10: "Q", 11: "q", 12: "d"}

        def value(t):
            if t in scalar:
                return read(scalar[t])
            if t == 8:
                return string()
            if t == 9:
                inner, n = read("I"), read("Q")
                if inner in scalar:  # skip the big numeric arrays (token scores, types)
                    f.seek(n * struct.calcsize("<" + scalar[inner]), 1)
                    return None
                return [value(inner) for _ in range(n)]
            raise ValueError(f"{path}: unknown GGUF value type {t}")

        if f.read(4) != b"GGUF":
            raise ValueError(f"{path} is not a GGUF file")
        version = read("I")
        if version < 2:
            raise ValueError(f"{path}: GGUF version {version} is not supported")
        n_tensors, n_kv = read("Q"), read("Q")
        meta = {}
        for _ in range(n_kv):
            key = string()
            meta[key] = value(read("I"))
        infos = []
        for _ in range(n_tensors):
            name = string()
            dims = [read("Q") for _ in range(read("I"))]
            infos.append((name, dims, read("I"), read("Q")))
        align = meta.get("general.alignment") or 32
        data_start = (f.tell() + align - 1) // align * align
    file_size = os.path.getsize(path)
    offsets = sorted(o for *_, o in infos) + [file_size - data_start]
    out = []
    for name, dims, t, off in infos:
        n = 1
        for d in dims:
            n *= d
        if t in GGML_TYPES:
            tname, bs, per = GGML_TYPES[t]
            nbytes = n // per * bs
        else:  # an unknown type: the gap to the next tensor (includes alignment padding)
            tname, nbytes = f"type{t}", offsets[offsets.index(off) + 1] - off
        out.append((name, dims, tname, nbytes))
    return out


def weight_bytes(tensors):
    """Bytes per decoded token by format, and how each was counted."""
    file_bytes = sum(b for *_, b in tensors)
    params = sum(_numel(d) for _, d, _, _ in tensors)
    matrices = sum(_numel(d) for _, d, _, _ in tensors if len(d) == 2)
    vectors = params - matrices
    # What a prompt token multiplies by in every engine: the layers' matrices (the embedding is a
    # look-up, and the output head runs for the last position only).
    layer_matrices = sum(_numel(d) for n, d, _, _ in tensors if len(d) == 2 and n.startswith("blk."))
    by_type = {}
    for _, d, t, b in tensors:
        by_type.setdefault(t, [0, 0])
        by_type[t][0] += _numel(d)
        by_type[t][1] += b
    return {
        "file_bytes": file_bytes,
        "params": params,
        "matrix_params": matrices,
        "layer_matrix_params": layer_matrices,
        "by_type": {t: {"params": p, "bytes": b} for t, (p, b) in sorted(by_type.items())},
        "f32_bytes": 4 * params,
        # 0.5 B a weight + one f32 absmax per 64 weights; norms stay f32.
        "nf4_bytes": matrices // 2 + 4 * (matrices // NF4_BLOCK) + 4 * vectors,
    }


def _numel(dims):
    n = 1
    for d in dims:
        n *= d
    return n


def timed(cmd, env=None):
    """Runs cmd under /usr/bin/time; returns (stdout, peak RSS in MB, wall s, CPU s)."""
    with tempfile.NamedTemporaryFile("r", suffix=".time") as tf:
        full = ["/usr/bin/time", "-f", "%M %e %U %S", "-o", tf.name] + cmd
        p = subprocess.run(full, check=False, capture_output=True, text=True, env=env)
        if p.returncode != 0:
            raise RuntimeError(f"{shlex.join(cmd)} failed ({p.returncode}):\n{p.stderr[-3000:]}")
        rss_kb, wall, user, sys_ = tf.read().strip().splitlines()[-1].split()
    return p.stdout, int(rss_kb) / 1024, float(wall), float(user) + float(sys_)


def last_json(text):
    for line in reversed(text.strip().splitlines()):
        line = line.strip()
        if line.startswith(("{", "[")):
            return json.loads(line)
    return json.loads(text)


def loadavg():
    return list(os.getloadavg())


class Engines:
    def __init__(self, a, prompts):
        self.a = a
        self.prompts = prompts  # {"short": (text, tokens), "long": (text, tokens)}
        self.env = dict(os.environ, RAYON_NUM_THREADS=str(a.threads), OMP_NUM_THREADS=str(a.threads))

    def llama(self, fmt, path, which):
        n = self.prompts[which][1]
        base = [self.a.llama_bench, "-m", path, "-t", str(self.a.threads), "-r", "1", "-o", "json"]
        pp_out, pp_rss, pp_wall, pp_cpu = timed(base + ["-p", str(n), "-n", "0"], self.env)
        tg_out, tg_rss, tg_wall, tg_cpu = timed(base + ["-p", "0", "-n", str(self.a.tokens), "-d", str(n)], self.env)
        pp, tg = json.loads(pp_out)[0], json.loads(tg_out)[0]
        assert pp["n_prompt"] == n and tg["n_gen"] == self.a.tokens and tg["n_depth"] == n, (pp, tg)
        return {
            "prompt_tokens": n,
            "prefill_tokens_per_s": pp["avg_ts"],
            "decode_tokens_per_s": tg["avg_ts"],
            "peak_rss_mb": max(pp_rss, tg_rss),
            "wall_s": pp_wall + tg_wall,
            "cpu_s": pp_cpu + tg_cpu,
            "raw": {"prefill": pp, "decode": tg},
        }

    def mmbt(self, weights, which):
        text = self.prompts[which][0]
        cmd = [self.a.bt_bench_decode, "--model", self.a.gguf_paths["Q4_1"], "--tokens", str(self.a.tokens),
               "--runs", "1", "--prompt", text] + {"nf4": ["--nf4"], "blocks": ["--blocks"]}.get(weights, [])
        out, rss, wall, cpu = timed(cmd, self.env)
        j = last_json(out)
        return {
            "prompt_tokens": j["prefill_tokens"],
            "prefill_tokens_per_s": j["prefill_tokens_per_s"][0],
            "decode_tokens_per_s": j["decode_tokens_per_s"][0],
            "peak_rss_mb": rss,
            "wall_s": wall,
            "cpu_s": cpu,
            "raw": j,
        }

    def hf(self, which):
        text = self.prompts[which][0]
        cmd = [self.a.hf_python, TIME_TRANSFORMERS, self.a.gguf_paths["Q4_1"], "--runs", "1",
               "--threads", str(self.a.threads), "--new-tokens", str(self.a.tokens), "--prompt", text]
        out, rss, wall, cpu = timed(cmd, self.env)
        j = last_json(out)
        return {
            "prompt_tokens": j["prefill_tokens"],
            "prefill_tokens_per_s": j["prefill_tokens"] / j["prefill_s"][0],
            # as mmbt counts it: the tokens after the first over the generate time less its prefill
            "decode_tokens_per_s": j["decode_only_tokens_per_s"][0],
            "peak_rss_mb": rss,
            "wall_s": wall,
            "cpu_s": cpu,
            "raw": j,
        }


def machine():
    cpu = platform.processor() or platform.machine()
    flags = ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name") and cpu in ("", platform.machine()):
                    cpu = line.split(":", 1)[1].strip()
                if line.startswith("flags") and not flags:
                    flags = line
    except OSError:
        pass
    mem_gib = None
    try:
        with open("/proc/meminfo") as f:
            mem_gib = int(f.readline().split()[1]) / 2**20
    except (OSError, ValueError, IndexError):
        pass
    simd = [x for x in ("avx2", "fma", "avx512f", "avx512_vnni", "avx_vnni", "f16c") if f" {x}" in flags]
    return {"cpu": cpu, "cores": os.cpu_count(), "mem_gib": round(mem_gib, 1) if mem_gib else None,
            "simd": simd, "kernel": platform.release()}


def summary(values):
    return {"median": statistics.median(values), "min": min(values), "max": max(values), "n": len(values)}


def fmt_range(s, digits=1):
    f = f"{{:.{digits}f}}"
    return f"{f.format(s['median'])} ({f.format(s['min'])}–{f.format(s['max'])})"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--llama-bench")
    ap.add_argument("--llama-version", default="?")
    ap.add_argument("--bt-bench-decode")
    ap.add_argument("--bt-bench-nf4")
    ap.add_argument("--gguf", action="append", default=[], metavar="FORMAT=PATH",
                    help="a llama.cpp format and its GGUF; Q4_1 is the base every engine loads")
    ap.add_argument("--hf-python")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--tokens", type=int, default=64)
    ap.add_argument("--out", default=".")
    a = ap.parse_args()
    a.gguf_paths = dict(g.split("=", 1) for g in a.gguf)
    if "Q4_1" not in a.gguf_paths or not (a.llama_bench and a.bt_bench_decode and a.bt_bench_nf4):
        ap.error("--llama-bench, --bt-bench-decode, --bt-bench-nf4 and --gguf Q4_1=PATH are required")
    os.makedirs(a.out, exist_ok=True)
    env = dict(os.environ, RAYON_NUM_THREADS=str(a.threads))
    started = datetime.datetime.now().astimezone()
    load_before = loadavg()

    def say(msg):
        print(f"[{time.strftime('%H:%M:%S')} load {os.getloadavg()[0]:.2f}] {msg}", file=sys.stderr, flush=True)

    # Formats and the bytes each decoded token streams.
    formats = {fmt: weight_bytes(gguf_tensors(p)) for fmt, p in a.gguf_paths.items()}
    base = formats["Q4_1"]
    streamed = {f"llama.cpp {fmt}": w["file_bytes"] for fmt, w in formats.items()}
    # mmbt's block kernels stream the file's blocks as llama.cpp does.
    streamed.update({"mmbt f32": base["f32_bytes"], "mmbt NF4": base["nf4_bytes"], "mmbt Q4_1 blocks": base["file_bytes"]})
    if a.hf_python:
        streamed["transformers fp32"] = base["f32_bytes"]

    # Token counts of the two prompts, as bt-bench-decode sees them after the chat template.
    prompts = {}
    for which, text in (("short", SHORT_PROMPT), ("long", LONG_PROMPT)):
        out = subprocess.run([a.bt_bench_decode, "--model", a.gguf_paths["Q4_1"], "--tokens", "1", "--runs", "0",
                              "--prompt", text], capture_output=True, text=True, env=env, check=True).stdout
        prompts[which] = (text, last_json(out)["prefill_tokens"])
        say(f"{which} prompt: {prompts[which][1]} tokens")

    def bandwidth():
        out = subprocess.run([a.bt_bench_nf4, "--json", "--threads", str(a.threads)], capture_output=True,
                             text=True, env=env, check=True).stdout
        j = last_json(out)
        say(f"read bandwidth (bt-bench-nf4 --json): mem_bw_gbs {j['mem_bw_gbs']:.2f}, "
            f"on huge pages {j.get('mem_bw_huge_gbs') or 0.0:.2f}")
        return j

    nf4_runs = [bandwidth()]
    eng = Engines(a, prompts)
    jobs = []
    for fmt, path in a.gguf_paths.items():
        jobs.append((f"llama.cpp {fmt}", lambda which, fmt=fmt, path=path: eng.llama(fmt, path, which)))
    jobs.append(("mmbt f32", lambda which: eng.mmbt("f32", which)))
    jobs.append(("mmbt NF4", lambda which: eng.mmbt("nf4", which)))
    jobs.append(("mmbt Q4_1 blocks", lambda which: eng.mmbt("blocks", which)))
    hf_skipped = None
    if a.hf_python:
        check = subprocess.run([a.hf_python, "-c", "import torch, transformers, gguf"], check=False,
                               capture_output=True, text=True)
        if check.returncode != 0:
            why = (check.stderr.strip().splitlines() or ["?"])[-1]
            hf_skipped = f"{a.hf_python} cannot import torch, transformers and gguf ({why})"
            say(f"skipping transformers: {hf_skipped}")
            del streamed["transformers fp32"]
        else:
            jobs.append(("transformers fp32", lambda which: eng.hf(which)))
    runs = []
    dropped = set()
    cells = [(name, which, fn) for name, fn in jobs for which in ("short", "long")]
    for k in range(a.rounds):
        order = cells[k % len(cells):] + cells[:k % len(cells)]  # rotate so no engine always goes first
        for name, which, fn in order:
            if name in dropped:
                continue
            la = loadavg()
            try:
                r = fn(which)
            except Exception as e:  # transformers may not load this GGUF: skip it and say why
                if name != "transformers fp32":
                    raise
                hf_skipped = f"the transformers run failed: {str(e).strip()[-600:]}"
                say(f"skipping transformers: {hf_skipped}")
                dropped.add(name)
                streamed.pop(name, None)
                continue
            r.update(engine=name, prompt=which, round=k, loadavg_before=la, loadavg_after=loadavg())
            runs.append(r)
            say(f"round {k + 1}/{a.rounds} {name:18} {which:5} P={r['prompt_tokens']:4} "
                f"prefill {r['prefill_tokens_per_s']:8.1f} tok/s  decode {r['decode_tokens_per_s']:6.1f} tok/s  "
                f"RSS {r['peak_rss_mb']:6.0f} MB")
    runs = [r for r in runs if r["engine"] in streamed]
    nf4_runs.append(bandwidth())
    # The bound takes the best of the measurements: a busy machine reads low, never high; huge
    # pages read faster than small ones, and the faster is the machine's limit.
    bw_gbs = [max(j["mem_bw_gbs"], j.get("mem_bw_huge_gbs") or 0.0) for j in nf4_runs]
    bw = max(bw_gbs) * 1e9
    # The FLOP bound of a prefill: the best f32 GEMM rate bt-bench-nf4 measured (flex's matmul,
    # 1024^3, every thread), against 2 FLOPs per layer weight per prompt token.
    gemm_gflops = [j.get("f32_gemm_gflops") or 0.0 for j in nf4_runs]
    flops_per_token = 2 * base["layer_matrix_params"]
    load_after = loadavg()
    finished = datetime.datetime.now().astimezone()

    # Table.
    rows = []
    for name, _ in jobs:
        for which in ("short", "long"):
            rs = [r for r in runs if r["engine"] == name and r["prompt"] == which]
            if not rs or name not in streamed:
                continue
            bound = bw / streamed[name]
            dec = summary([r["decode_tokens_per_s"] for r in rs])
            rows.append({
                "engine": name, "prompt": which, "prompt_tokens": sorted({r["prompt_tokens"] for r in rs}),
                "prefill_tokens_per_s": summary([r["prefill_tokens_per_s"] for r in rs]),
                "prefill_gflops": summary([r["prefill_tokens_per_s"] * flops_per_token / 1e9 for r in rs]),
                "decode_tokens_per_s": dec,
                "bytes_per_token": streamed[name], "bound_tokens_per_s": bound,
                "pct_of_bound": {k2: 100 * dec[k2] / bound for k2 in ("median", "min", "max")},
                "peak_rss_mb": max(r["peak_rss_mb"] for r in rs),
            })
    mach = machine()
    llama_build = next((f"{r['raw']['prefill'].get('build_commit')} {r['raw']['prefill'].get('build_number')}"
                        for r in runs if r["engine"].startswith("llama.cpp")), "?")
    header = (
        f"SmolLM2-135M-Instruct on {mach['cpu']} ({mach['cores']} cores, {mach['mem_gib']} GiB, "
        f"{'+'.join(mach['simd'])}), {a.threads} threads per engine, {a.rounds} interleaved rounds, "
        f"{a.tokens} decoded tokens, {started:%Y-%m-%d %H:%M}–{finished:%H:%M}."
    )
    load = (
        f"Load average (1/5/15 min) before {'/'.join(f'{x:.2f}' for x in load_before)}, "
        f"after {'/'.join(f'{x:.2f}' for x in load_after)}."
    )
    bandwidth_line = (
        f"Read bandwidth (bt-bench-nf4 --json, {a.threads} threads; small pages / huge pages) "
        f"{nf4_runs[0]['mem_bw_gbs']:.2f} / {nf4_runs[0].get('mem_bw_huge_gbs') or 0.0:.2f} GB/s before the rounds, "
        f"{nf4_runs[1]['mem_bw_gbs']:.2f} / {nf4_runs[1].get('mem_bw_huge_gbs') or 0.0:.2f} GB/s after; "
        f"the bound uses {max(bw_gbs):.2f} GB/s. "
        f"Prefill GFLOP/s count 2 FLOPs per layer weight per prompt token ({flops_per_token / 1e6:.1f} MFLOP; "
        f"attention and the head not counted), against flex's best f32 GEMM rate in those two runs, "
        f"{max(gemm_gflops):.1f} GFLOP/s (1024 × 1024 × 1024)."
    )
    llama_line = (
        f"llama.cpp: llama-bench from llama-cpp-python {a.llama_version}'s vendored llama.cpp (build {llama_build}); "
        "Q4_0 and F32 are requantised from the Q4_1 file (llama-quantize --allow-requantize), "
        "not made from the original weights."
    )
    columns = (
        "| engine | prompt tokens | prefill tok/s, median (min–max) | prefill GFLOP/s, % of GEMM rate "
        "| decode tok/s, median (min–max) | weight MB per token | bound tok/s | % of bound, median (min–max) "
        "| peak RSS MB |"
    )
    lines = [header, load, bandwidth_line, llama_line, "", columns, "|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        p = row["pct_of_bound"]
        lines.append(
            f"| {row['engine']} | {'/'.join(map(str, row['prompt_tokens']))} | "
            f"{fmt_range(row['prefill_tokens_per_s'])} | {row['prefill_gflops']['median']:.1f}, "
            f"{100 * row['prefill_gflops']['median'] / max(max(gemm_gflops), 1e-9):.0f} % | "
            f"{fmt_range(row['decode_tokens_per_s'])} | "
            f"{row['bytes_per_token'] / 1e6:.1f} | {row['bound_tokens_per_s']:.1f} | "
            f"{p['median']:.0f} % ({p['min']:.0f}–{p['max']:.0f}) | {row['peak_rss_mb']:.0f} |")
    lines += ["", "Weight bytes per decoded token:"]
    for fmt, w in formats.items():
        types = ", ".join(f"{t} {v['params'] / 1e6:.2f} M weights / {v['bytes'] / 1e6:.1f} MB"
                          for t, v in w["by_type"].items())
        lines.append(f"- llama.cpp {fmt}: the GGUF's tensor bytes, {w['file_bytes'] / 1e6:.1f} MB ({types}).")
    lines.append(f"- mmbt f32 / transformers fp32: 4 B × {base['params'] / 1e6:.2f} M weights = "
                 f"{base['f32_bytes'] / 1e6:.1f} MB.")
    lines.append(f"- mmbt NF4: {base['matrix_params'] / 1e6:.2f} M matrix weights × (0.5 B + 4 B / {NF4_BLOCK}) "
                 f"+ 4 B × {(base['params'] - base['matrix_params']) / 1e3:.1f} k norm weights = "
                 f"{base['nf4_bytes'] / 1e6:.1f} MB.")
    lines.append("- The tied embedding is counted once (it is the output head); the KV cache is not counted.")
    if hf_skipped:
        lines += ["", f"transformers fp32 skipped: {hf_skipped}"]
    elif not a.hf_python:
        lines += ["", "transformers fp32 not run (no --hf-python)."]
    table = "\n".join(lines) + "\n"
    with open(os.path.join(a.out, "results.md"), "w") as f:
        f.write(table)
    with open(os.path.join(a.out, "runs.json"), "w") as f:
        json.dump({
            "started": started.isoformat(), "finished": finished.isoformat(), "machine": mach,
            "threads": a.threads, "rounds": a.rounds, "decode_tokens": a.tokens,
            "loadavg_before": load_before, "loadavg_after": load_after,
            "bandwidth": nf4_runs, "bound_bandwidth_gbs": max(bw_gbs), "gemm_gflops": max(gemm_gflops),
            "formats": formats, "bytes_per_token": streamed,
            "prompts": {k: {"text": t, "tokens": n} for k, (t, n) in prompts.items()},
            "llama_cpp_python": a.llama_version, "gguf": a.gguf_paths,
            "transformers_skipped": hf_skipped, "summary": rows, "runs": runs,
        }, f, indent=1)
    print(table)
    print(f"raw runs: {os.path.join(a.out, 'runs.json')}", file=sys.stderr)


if __name__ == "__main__":
    main()
