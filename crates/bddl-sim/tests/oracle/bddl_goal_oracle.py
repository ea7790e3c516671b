"""Random-state cross-check data for bddl-sim's goal evaluator (tests/goal_oracle.rs).

For every bddl 3.6.0 problem file it writes problems whose `:init` is replaced by random facts over
the goal's atoms, and records which goal conditions bddl's own `condition_evaluation.py` finds
satisfied. The atoms are decided by a small backend with bddl-sim's state model (one ontop/inside/under
target per object, last one wins; inside transitive; nextto symmetric; `future` objects missing, so
their atoms are false; `real` = not future); what is cross-checked is bddl's connectives and
quantifiers (forall/exists/forn/forpairs, variable binding) against the Rust ones.

Needs bddl==3.6.0 and numpy (bddl's `future` import is stubbed). Usage:
    python bddl_goal_oracle.py OUT_DIR [SEED]
then  BDDL_GOAL_ORACLE_DIR=OUT_DIR cargo test -p bddl-sim --test goal_oracle
"""
import collections
import glob
import itertools
import os
import random
import re
import sys
import types

# bddl's __init__ imports `future.utils.with_metaclass`; a stub keeps the dependency out.
_future, _utils = types.ModuleType("future"), types.ModuleType("future.utils")
_utils.with_metaclass = lambda meta, *bases: meta("WithMetaclass", bases or (object,), {})
sys.modules.update({"future": _future, "future.utils": _utils})

import bddl  # noqa: E402
from bddl.backend_abc import BDDLBackend  # noqa: E402
from bddl.condition_evaluation import compile_state, evaluate_state  # noqa: E402
from bddl.logic_base import BinaryAtomicFormula, UnaryAtomicFormula  # noqa: E402
from bddl.parsing import parse_problem  # noqa: E402

UNARY = ["cooked", "frozen", "open", "folded", "unfolded", "toggled_on", "hot", "on_fire", "future", "real", "broken"]
BINARY = ["saturated", "covered", "filled", "contains", "ontop", "nextto", "under", "touching", "inside",
          "overlaid", "attached", "draped", "insource", "grasped"]
SINGLE_TARGET = ("ontop", "inside", "under")
MISSING = object()  # the scope value of a `future` object: its atoms are false
STATE = {"unary": set(), "binary": set()}  # the facts that hold, closure included


def unary_class(pred):
    class Unary(UnaryAtomicFormula):
        STATE_NAME = pred

        def _evaluate(self, obj):
            return obj is not MISSING and (pred, obj) in STATE["unary"]

        def _sample(self, *args):
            pass

    return Unary


def binary_class(pred):
    class Binary(BinaryAtomicFormula):
        STATE_NAME = pred

        def _evaluate(self, a, b):
            return a is not MISSING and b is not MISSING and (pred, a, b) in STATE["binary"]

        def _sample(self, *args):
            pass

    return Binary


CLASSES = {p: unary_class(p) for p in UNARY} | {p: binary_class(p) for p in BINARY}


class Backend(BDDLBackend):
    def get_predicate_class(self, name):
        return CLASSES[name]


def strip_comments(text):
    return "\n".join(line.split(";")[0] for line in text.lower().split("\n"))


def section_span(text, key):
    """(start, end) of the balanced list that starts with `(key`."""
    start, depth = text.index("(" + key), 0
    for j in range(start, len(text)):
        depth += {"(": 1, ")": -1}.get(text[j], 0)
        if depth == 0:
            return start, j + 1
    raise ValueError("unbalanced " + key)


def goal_atoms(expr, binders, out):
    """Collects the goal's atoms (arguments without `?`) and each variable's category."""
    if not isinstance(expr, list) or not expr:
        return
    head = expr[0]
    if head in ("and", "or", "not", "imply"):
        for child in expr[1:]:
            goal_atoms(child, binders, out)
        return
    arity = {"forall": (0, 1), "exists": (0, 1), "forn": (1, 1), "forpairs": (0, 2), "fornpairs": (1, 2)}
    if head in arity:
        skip, count = arity[head]
        for binder in expr[1 + skip:1 + skip + count]:
            binders[binder[0].strip("?")] = binder[2]
        goal_atoms(expr[-1], binders, out)
        return
    out.append([head] + [a.strip("?") for a in expr[1:]])


def closure(literals, instances):
    """The facts that hold in bddl-sim's state model after applying `literals` in order."""
    unary, binary, slot = set(), set(), {}
    for lit in literals:
        pred = lit[0]
        if pred in UNARY:
            unary.add((pred, lit[1]))
        elif pred in SINGLE_TARGET:
            slot[(pred, lit[1])] = lit[2]  # one target per object, the last one wins
        elif pred == "nextto":
            binary.update({("nextto", lit[1], lit[2]), ("nextto", lit[2], lit[1])})
        else:
            binary.add((pred, lit[1], lit[2]))
    for (pred, a), b in slot.items():
        if pred != "inside":
            binary.add((pred, a, b))
            continue
        current = a
        for _ in range(len(instances)):  # inside is transitive through nested containers
            if ("inside", current) not in slot:
                break
            current = slot[("inside", current)]
            binary.add(("inside", a, current))
    future = {lit[1] for lit in literals if lit[0] == "future"}
    unary.update(("real", i) for i in instances if i not in future)
    return unary, binary, future


def random_literals(rng, atoms, binders, instances, by_category):
    facts = []
    for atom in atoms:
        if atom[0] == "real":
            continue  # `real` is derived from `future`
        choices = []
        for arg in atom[1:]:
            if arg in binders:
                choices.append(by_category.get(binders[arg], []))
            else:
                choices.append([arg] if arg in instances else [])
        p = rng.choice([0.2, 0.5, 0.8])
        for combo in itertools.islice(itertools.product(*choices), 400):
            if rng.random() < p:
                facts.append([atom[0], *combo])
    rng.shuffle(facts)
    return [["future", i] for i in instances if rng.random() < 0.05] + facts


def main():
    out_dir = sys.argv[1]
    rng = random.Random(int(sys.argv[2]) if len(sys.argv) > 2 else 7)
    os.makedirs(out_dir, exist_ok=True)
    activities = os.path.join(os.path.dirname(bddl.__file__), "activity_definitions")
    cases, crashes = 0, collections.Counter()
    with open(os.path.join(out_dir, "expected.tsv"), "w") as expected:
        for path in sorted(glob.glob(activities + "/*/problem*.bddl")):
            activity = path.split("/")[-2]
            text = strip_comments(open(path).read())
            try:
                _, objects, _, goal = parse_problem(activity, 0, "omnigibson", predefined_problem=text)
            except Exception:
                continue
            instances = {i: c for c, names in objects.items() for i in names if not i.endswith("_*")}
            by_category = collections.defaultdict(list)
            for i, c in instances.items():
                by_category[c].append(i)
            binders, atoms = {}, []
            for condition in goal:
                goal_atoms(condition, binders, atoms)
            rounds = 60 if re.search(r"\((forpairs|forn|fornpairs) ", text) else 4
            for _ in range(rounds):
                literals = random_literals(rng, atoms, binders, instances, by_category)
                STATE["unary"], STATE["binary"], future = closure(literals, instances)
                scope = {i: (MISSING if i in future else i) for i in instances}
                object_map = collections.defaultdict(list, {c: list(v) for c, v in objects.items()})
                try:
                    compiled = compile_state(goal, Backend(), scope=scope, object_map=object_map,
                                             generate_ground_options=False)
                    _, result = evaluate_state(compiled)
                except Exception as e:  # bddl crashes on some edge cases (e.g. forpairs over nothing)
                    crashes[type(e).__name__] += 1
                    continue
                start, end = section_span(text, ":init")
                # One fact that holds anyway keeps `:init` non-empty.
                init = " ".join("(" + " ".join(lit) + ")" for lit in literals)
                init += " (inroom " + next(iter(instances)) + " kitchen)"
                name = "%04d.bddl" % cases
                with open(os.path.join(out_dir, name), "w") as f:
                    f.write(text[:start] + "(:init " + init + ")" + text[end:])
                expected.write("\t".join([name, ",".join(map(str, result["satisfied"])), activity]) + "\n")
                cases += 1
    print(cases, "cases; bddl crashes:", dict(crashes))


if __name__ == "__main__":
    main()
