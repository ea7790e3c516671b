#!/usr/bin/env python3
"""Writes crates/bt-core/tests/fixtures/remap_values.jsonl: what a SubTree's port holds in BT.CPP 4.8.2.

Usage: python3 python/make_remap_values.py [--oracle-python PY] [--out PATH]

Each case is a main tree whose SubTree "Mid" receives literals (target="cup", other="mug"), and a
SubTree "Sub" under it with the remapping under test. Sub's only node is a ScriptCondition that
compares one key with one value; the oracle ticks the tree. SUCCESS means the key holds the value,
"Variable not found" means the key has no entry in Sub's view. Each line:

    {"id", "xml", "key", "value", "holds": true | false, "tick", "note"}

holds is true on SUCCESS and false when the variable is not found; any other tick outcome is an
error (a case must be written so that it tells one of the two). PY defaults to $BT_ORACLE_PYTHON.
"""

import argparse
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ORACLE = os.path.join(ROOT, "python", "btcpp_oracle.py")
DEFAULT_OUT = os.path.join(ROOT, "crates", "bt-core", "tests", "fixtures", "remap_values.jsonl")

CASES = []


def case(name, sub_attrs, key, value, note):
    xml = ('<root BTCPP_format="4" main_tree_to_execute="Main">\n'
           '  <BehaviorTree ID="Main">\n    <SubTree ID="Mid" target="cup" other="mug"/>\n  </BehaviorTree>\n'
           '  <BehaviorTree ID="Mid">\n    <SubTree ID="Sub"%s/>\n  </BehaviorTree>\n'
           '  <BehaviorTree ID="Sub">\n    <ScriptCondition code="%s==\'%s\'"/>\n  </BehaviorTree>\n'
           '</root>') % (sub_attrs, key, value)
    CASES.append((name, xml, key, value, note))


case("literal", ' target="mug"', "target", "mug", "a literal is an entry of the SubTree's own blackboard")
case("not-shared", '', "target", "cup", "no remapping, no autoremap: the parent's entries are not visible")
case("key", ' thing="{target}"', "thing", "cup", "{key} reads the parent's entry")
case("self-curly", ' target="{=}"', "target", "cup", "{=} reads the parent's entry of the port's own name")
case("self-bare", ' target="="', "target", "=", "a bare = is the literal \"=\" on a SubTree")
case("self-spaced", ' target=" {=} "', "target", "cup", "\" {=} \" reads the parent's key \"=\", which has no entry")
case("outer-spaces", ' target=" {target} "', "target", "cup", "spaces around the braces are dropped")
case("inner-spaces", ' thing="{ target }"', "thing", "cup", "spaces inside the braces are part of the key \" target \"")
for spelling in ["true", "True", "TRUE", "1"]:
    case("autoremap-" + spelling, ' _autoremap="%s"' % spelling, "target", "cup", "_autoremap=\"%s\" is on" % spelling)
for spelling in ["false", "False", "FALSE", "0"]:
    case("autoremap-" + spelling, ' _autoremap="%s"' % spelling, "target", "cup", "_autoremap=\"%s\" is off" % spelling)
case("autoremap-with-key", ' thing="{other}" _autoremap="true"', "thing", "mug", "an explicit remapping next to _autoremap")
case("autoremap-literal-wins", ' target="pan" _autoremap="true"', "target", "pan", "the SubTree's literal hides the parent's entry")


def find_oracle_python(arg):
    for cand in (arg, os.environ.get("BT_ORACLE_PYTHON")):
        if cand and os.path.exists(cand):
            return cand
    sys.exit("no oracle python: pass --oracle-python or set BT_ORACLE_PYTHON")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--oracle-python")
    ap.add_argument("--out", default=DEFAULT_OUT)
    a = ap.parse_args()
    py = find_oracle_python(a.oracle_python)
    inp = "".join(json.dumps({"id": c[0], "xml": c[1]}) + "\n" for c in CASES)
    out = subprocess.run([py, ORACLE, "--tick"], input=inp.encode(), stdout=subprocess.PIPE, check=True, cwd=ROOT).stdout
    results = [json.loads(line) for line in out.decode().splitlines() if line.strip()]
    if [r["id"] for r in results] != [c[0] for c in CASES]:
        sys.exit("oracle output does not match its input")
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, "w", encoding="utf-8") as f:
        for (name, xml, key, value, note), r in zip(CASES, results):
            if not r["loads"]:
                sys.exit("%s does not load: %s" % (name, r["error"]))
            if r["tick"] == "SUCCESS":
                holds = True
            elif r["tick"] == "EXCEPTION" and "Variable not found" in (r["tick_error"] or ""):
                holds = False
            else:
                sys.exit("%s tells nothing: tick %s %s" % (name, r["tick"], r["tick_error"]))
            rec = {"id": name, "xml": xml, "key": key, "value": value, "holds": holds, "tick": r["tick"], "note": note}
            f.write(json.dumps(rec, ensure_ascii=False) + "\n")
    print("wrote %d cases to %s" % (len(CASES), a.out))


if __name__ == "__main__":
    main()
