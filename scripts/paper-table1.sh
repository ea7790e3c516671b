#!/usr/bin/env bash
# The paper's offline table (Table I: the 228 test records) for SmolLM2-135M-Instruct, base and
# with an adapter, under the paper's protocol (unconstrained, greedy, up to 2,048 new tokens) and
# mmbt's (grammar-constrained). Resumable: rerun the same command after an interruption.
#
# Usage: scripts/paper-table1.sh OUT_DIR [ADAPTER_DIR]   (default adapter: data/models/smollm2-135m-mmbt)
# Writes OUT_DIR/data (bt-data paper-splits), OUT_DIR/<model>-<protocol>.jsonl (bt-gen --jsonl
# answers) and OUT_DIR/<model>-<protocol>.md (bt-eval offline tables, with the gold ceiling row).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:?usage: scripts/paper-table1.sh OUT_DIR [ADAPTER_DIR]}
adapter=${2:-$root/data/models/smollm2-135m-mmbt}
mkdir -p "$out"
(cd "$root" && cargo build --release --quiet -p bt-gen -p bt-eval -p bt-data)
bin="${CARGO_TARGET_DIR:-$root/target}/release"
gguf=$("$root/scripts/fetch-smollm2.sh")
"$bin/bt-data" paper-splits "$root/data/reference/paper_splits.jsonl" --out "$out/data" >&2
for model in base tuned; do
    weights=(--model "$gguf")
    [ "$model" = tuned ] && weights+=(--adapter "$adapter")
    for protocol in paper mmbt; do
        case $protocol in
            paper) decoding=(--no-constrain --max-new-tokens 2048) ;;
            mmbt) decoding=(--max-new-tokens 768) ;;
        esac
        answers="$out/$model-$protocol.jsonl"
        "$bin/bt-gen" "${weights[@]}" "${decoding[@]}" --jsonl "$out/data/test_prompts.jsonl" --out "$answers"
        "$bin/bt-eval" offline --gold "$out/data/test_gold.jsonl" --pred "$answers" > "$out/$model-$protocol.md"
        echo "== $model, $protocol protocol: $out/$model-$protocol.md" >&2
    done
done
