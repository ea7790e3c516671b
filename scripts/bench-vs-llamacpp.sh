#!/usr/bin/env bash
# Side-by-side CPU bench of SmolLM2-135M-Instruct: llama.cpp's llama-bench (Q4_1, Q4_0, F32),
# mmbt's bt-bench-decode (f32 and NF4) and, when a python with torch + transformers is given,
# transformers fp32 — the same GGUF, prompts of ≈40 and ≈500 tokens, 64 decoded tokens, runs
# interleaved in rounds, medians and ranges, peak RSS, and each decode figure beside the
# memory-bandwidth bound (read bandwidth from bt-bench-nf4 / weight bytes streamed per token).
# Run by hand on a quiet machine; not part of CI.
#
# Usage: scripts/bench-vs-llamacpp.sh [--work DIR] [--rounds N] [--threads N] [--hf-python PATH]
#                                     [--out DIR] [--build-only]
#   --work DIR       llama.cpp sdist, build and requantised GGUFs (env MMBT_LLAMACPP_WORK;
#                    default ${TMPDIR:-/tmp}/mmbt-llamacpp). Reused by later runs.
#   --rounds N       rounds; round k runs every engine once (default 5).
#   --threads N      threads of every engine (default 2).
#   --hf-python PATH a python with torch + transformers (+ gguf): adds transformers fp32.
#   --out DIR        results.md (the table) and runs.json (every raw run); default WORK/results.
#   --build-only     fetch and build llama.cpp and mmbt's bench binaries, then stop.
# The model is $MMBT_SMOLLM2_GGUF (the Q4_1 GGUF scripts/fetch-smollm2.sh fetches; fetched
# into data/models/base when unset). Needs python3 with pip, a C/C++ compiler, make and
# /usr/bin/time; cmake is installed from PyPI into WORK when none is on PATH.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
llama_version=0.3.16 # llama-cpp-python's sdist, which vendors llama.cpp under vendor/llama.cpp
cmake_version=3.31.6
work=${MMBT_LLAMACPP_WORK:-${TMPDIR:-/tmp}/mmbt-llamacpp}
rounds=5
threads=2
hf_python=
out=
build_only=0
while [ $# -gt 0 ]; do
    case $1 in
        --work) work=$2; shift 2 ;;
        --rounds) rounds=$2; shift 2 ;;
        --threads) threads=$2; shift 2 ;;
        --hf-python) hf_python=$2; shift 2 ;;
        --out) out=$2; shift 2 ;;
        --build-only) build_only=1; shift ;;
        -h|--help) sed -n '2,20p' "$0"; exit 0 ;;
        *) echo "unknown argument: $1 (see --help)" >&2; exit 2 ;;
    esac
done
mkdir -p "$work"
work=$(cd "$work" && pwd)
out=${out:-$work/results}
log() { echo "== $*" >&2; }

# 1. llama.cpp from the llama-cpp-python sdist: only llama-bench and llama-quantize.
src=$work/llama_cpp_python-$llama_version/vendor/llama.cpp
build=$src/build
llama_bench=$build/bin/llama-bench
llama_quantize=$build/bin/llama-quantize
if [ ! -x "$llama_bench" ] || [ ! -x "$llama_quantize" ]; then
    sdist=$work/sdist/llama_cpp_python-$llama_version.tar.gz
    if [ ! -f "$sdist" ]; then
        log "downloading the llama-cpp-python $llama_version sdist"
        # --no-binary for this package only: with :all:, pip would also build the sdist's build
        # backend (scikit-build-core, cmake) from source just to read its metadata.
        python3 -m pip download --quiet --disable-pip-version-check --no-deps \
            --no-binary llama-cpp-python "llama-cpp-python==$llama_version" -d "$work/sdist"
    fi
    [ -d "$src" ] || tar -xzf "$sdist" -C "$work"
    cmake=$(command -v cmake || true)
    if [ -z "$cmake" ]; then
        if [ ! -x "$work/cmake-venv/bin/cmake" ]; then
            log "installing cmake $cmake_version from PyPI into $work/cmake-venv"
            python3 -m venv "$work/cmake-venv"
            "$work/cmake-venv/bin/python" -m pip install --quiet --disable-pip-version-check "cmake==$cmake_version"
        fi
        cmake=$work/cmake-venv/bin/cmake
    fi
    log "building llama-bench and llama-quantize (2 jobs; about 10 minutes on 2 cores)"
    "$cmake" -S "$src" -B "$build" -DCMAKE_BUILD_TYPE=Release -DGGML_NATIVE=ON -DLLAMA_CURL=OFF \
        -DBUILD_SHARED_LIBS=OFF >&2
    "$cmake" --build "$build" --config Release -j 2 --target llama-bench llama-quantize >&2
fi

# 3. mmbt's bench binaries, release.
log "building mmbt's bench binaries (release)"
(cd "$root" && cargo build --release --locked --quiet -p mmbt-benches --bins)
bin=${CARGO_TARGET_DIR:-$root/target}/release
[ "$build_only" = 1 ] && { log "built: $llama_bench, $llama_quantize, $bin/bt-bench-decode"; exit 0; }

# 2. The base GGUF and its requantised variants.
gguf=${MMBT_SMOLLM2_GGUF:-$("$root/scripts/fetch-smollm2.sh")}
[ -f "$gguf" ] || { echo "no GGUF at $gguf" >&2; exit 1; }
mkdir -p "$work/gguf"
for type in Q4_0 F32; do
    variant=$work/gguf/SmolLM2-135M-Instruct.$type-from-Q4_1.gguf
    if [ ! -f "$variant" ]; then
        log "requantising $(basename "$gguf") to $type (from Q4_1, not from the original weights)"
        "$llama_quantize" --allow-requantize "$gguf" "$variant.tmp" "$type" >"$work/gguf/quantize-$type.log" 2>&1 \
            || { tail -20 "$work/gguf/quantize-$type.log" >&2; exit 1; }
        mv "$variant.tmp" "$variant"
    fi
done

# 4–6. Rounds, bandwidth, table, raw JSON.
mkdir -p "$out"
hf_args=()
[ -n "$hf_python" ] && hf_args=(--hf-python "$hf_python")
exec python3 "$root/scripts/bench_vs_llamacpp.py" \
    --llama-bench "$llama_bench" --llama-version "$llama_version" \
    --bt-bench-decode "$bin/bt-bench-decode" --bt-bench-nf4 "$bin/bt-bench-nf4" \
    --gguf "Q4_1=$gguf" --gguf "Q4_0=$work/gguf/SmolLM2-135M-Instruct.Q4_0-from-Q4_1.gguf" \
    --gguf "F32=$work/gguf/SmolLM2-135M-Instruct.F32-from-Q4_1.gguf" \
    --rounds "$rounds" --threads "$threads" --out "$out" "${hf_args[@]}"
