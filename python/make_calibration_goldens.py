#!/usr/bin/env python3
"""Generate crates/bt-validate/tests/fixtures/calibration_oracle.jsonl.

For every line i of data/reference/b1k_calibration.jsonl (or of that file in
$MMBT_REFERENCE_DATA), two cases:

  cal-<i>-bt_xml  xml = the record's `bt_xml` (skipped when null or empty)
  cal-<i>-vlm     xml = the tree extracted from `vlm_output`: markdown fence
                  lines (stripped text starts with ```) are removed, then the
                  text from the LAST `<root` (followed by whitespace, '>' or
                  '/') up to and including the FIRST `</root>` after it, or to
                  the end when there is none; skipped when there is no `<root`.

Each line: {"id", "xml", "loads", "family", "xml_valid", "note"}, with loads and
family from the BT.CPP oracle (python/btcpp_oracle.py), xml_valid from a fresh
xml.parsers.expat parser, note = "<model_dir>/<task>".

    python3 python/make_calibration_goldens.py [--oracle-python PY] [--data PATH] [--out PATH]
"""

import argparse
import json
import os
import re
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.dont_write_bytecode = True

from make_cases import find_oracle_python, run_oracle, xml_valid  # noqa: E402

REFERENCE_DATA = os.environ.get("MMBT_REFERENCE_DATA", os.path.join(ROOT, "data", "reference"))
DEFAULT_DATA = os.path.join(REFERENCE_DATA, "b1k_calibration.jsonl")
DEFAULT_OUT = os.path.join(ROOT, "crates", "bt-validate", "tests", "fixtures", "calibration_oracle.jsonl")

ROOT_OPEN = re.compile(r"<root(?=[\s>/])")


def extract_tree(text):
    """The extraction rule above; None when there is no <root."""
    if not text:
        return None
    lines = text.split("\n")
    text = "\n".join(l for l in lines if not l.strip().startswith("```"))
    starts = [m.start() for m in ROOT_OPEN.finditer(text)]
    if not starts:
        return None
    s = starts[-1]
    e = text.find("</root>", s)
    return text[s:] if e < 0 else text[s:e + len("</root>")]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--oracle-python")
    ap.add_argument("--data", default=DEFAULT_DATA)
    ap.add_argument("--out", default=DEFAULT_OUT)
    a = ap.parse_args()
    if not os.path.exists(a.data):
        sys.exit("calibration data not found: %s" % a.data)
    py = find_oracle_python(a.oracle_python)

    items = []  # (id, xml, note)
    with open(a.data, encoding="utf-8") as f:
        for i, line in enumerate(f):
            if not line.strip():
                continue
            rec = json.loads(line)
            note = "%s/%s" % (rec.get("model_dir"), rec.get("task"))
            bt = rec.get("bt_xml")
            if bt:
                items.append(("cal-%d-bt_xml" % i, bt, note))
            vx = extract_tree(rec.get("vlm_output"))
            if vx is not None:
                items.append(("cal-%d-vlm" % i, vx, note))

    res = run_oracle(py, [(cid, x) for cid, x, _ in items])
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, "w", encoding="utf-8") as f:
        for cid, x, note in items:
            r = res[cid]
            if r["loads"] is None:
                sys.exit("oracle gave no verdict for %s: %s" % (cid, r["error"]))
            f.write(json.dumps({"id": cid, "xml": x, "loads": r["loads"], "family": r["family"],
                                "xml_valid": xml_valid(x), "note": note}, ensure_ascii=False) + "\n")
    nl = sum(1 for cid, _, _ in items if res[cid]["loads"])
    print("wrote %d cases (%d load, %d fail) to %s" % (len(items), nl, len(items) - nl, a.out))


if __name__ == "__main__":
    main()
