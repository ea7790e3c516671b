#!/usr/bin/env bash
# Regenerates the seed corpora (fuzz/corpus/ is git-ignored). extract_parse_validate: the XML of
# the first case of each family (xml-, port-, script-, …) in
# crates/bt-validate/tests/fixtures/cases.jsonl, files of at most 1 KiB, plus one model answer
# with prose, a scene analysis and fences around the tree. scene_analysis and teacher_parse: that
# model answer. bddl_parse: the benchmark's BDDL problems (data/benchmarks/behavior1k/*/problem.bddl).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="$here/corpus/extract_parse_validate"
mkdir -p "$out"
python3 - "$here/../crates/bt-validate/tests/fixtures/cases.jsonl" "$out" <<'PY'
import json, sys, pathlib
cases, out = sys.argv[1], pathlib.Path(sys.argv[2])
seen = set()
written = 0
for line in open(cases, encoding="utf-8"):
    case = json.loads(line)
    family = case["id"].rsplit("-", 1)[0]
    data = case["xml"].encode("utf-8", "surrogatepass")
    if family in seen or not data or len(data) > 1024:
        continue
    seen.add(family)
    (out / f"case-{case['id']}.xml").write_bytes(data)
    written += 1
answer = (
    "Sure! Here is the plan.\n```yaml\nscene_analysis:\n  target: \"cup\"\n  destination: \"table\"\n"
    "  expanded_instruction: \"Put the cup on the table\"\n  scene_context: a cup\n"
    "  expected_sequence: 'grasp, place'\n```\nPlan:\n```xml\n<root main_tree_to_execute=\"MainTree\">\n"
    "  <BehaviorTree ID=\"MainTree\">\n    <Sequence>\n      <!-- Grasp cup -->\n"
    "      <Action ID=\"GRASP\" obj=\"cup\"/>\n      <Action ID=\"PLACE_ON_TOP\" obj=\"table\"/>\n"
    "    </Sequence>\n  </BehaviorTree>\n</root>\n```\nDone."
)
(out / "model-answer.txt").write_text(answer, encoding="utf-8")
print(f"{written + 1} seeds in {out}")
for target in ("scene_analysis", "teacher_parse"):
    other = out.parent / target
    other.mkdir(parents=True, exist_ok=True)
    (other / "model-answer.txt").write_text(answer, encoding="utf-8")
PY
mkdir -p "$here/corpus/bddl_parse"
for problem in "$here"/../data/benchmarks/behavior1k/*/problem.bddl; do
    cp "$problem" "$here/corpus/bddl_parse/$(basename "$(dirname "$problem")").bddl"
done
