#!/usr/bin/env python3
"""BehaviorTree.CPP 4.8.2's load throughput on the teacher corpus, for comparison with
`cargo bench -p mmbt-benches` (bt-validate on the same trees).

Loads every tree with `createTreeFromText` in one process (no fork, unlike the oracle), with the
library's primitives registered and the `obj` shim applied beforehand (outside the timed loop).
Prints trees/s for the median and the best of --repeat passes over the corpus.

    BT_ORACLE_PYTHON=/path/to/venv/bin/python; $BT_ORACLE_PYTHON python/btcpp_throughput.py
"""
import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import btcpp_oracle  # noqa: E402  (the shim and registration live there)
import behaviortreepy as bt  # noqa: E402


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    reference = os.environ.get("MMBT_REFERENCE_DATA", os.path.join(here, "../data/reference"))
    parser.add_argument("--corpus", default=os.path.join(reference, "teacher_corpus.jsonl"))
    parser.add_argument("--library", default=os.path.join(here, "../data/primitives/pal_v1.json"))
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args()
    actions, conditions, obj_nodes = btcpp_oracle.load_library(args.library)
    trees = [json.loads(line)["conformance_xml"] for line in open(args.corpus, encoding="utf-8")]
    shimmed = [btcpp_oracle.apply_obj_shim(xml.encode("utf-8"), obj_nodes)[0] for xml in trees]
    ok = lambda _node: bt.NodeStatus.SUCCESS  # noqa: E731
    factory = bt.BehaviorTreeFactory()
    for name in actions:
        factory.register_simple_action(name, ok)
    for name in conditions:
        factory.register_simple_condition(name, ok)
    devnull = os.open(os.devnull, os.O_WRONLY)
    saved = os.dup(1)
    passes = []
    try:
        os.dup2(devnull, 1)  # BT.CPP prints a BTCPP_format warning per tree
        for _ in range(args.repeat):
            start = time.perf_counter()
            for xml in shimmed:
                factory.create_tree_from_text(xml)
            passes.append(time.perf_counter() - start)
    finally:
        os.dup2(saved, 1)
    passes.sort()
    median = passes[len(passes) // 2]
    print(json.dumps({
        "trees": len(trees),
        "passes": len(passes),
        "median_trees_per_second": round(len(trees) / median, 1),
        "best_trees_per_second": round(len(trees) / passes[0], 1),
    }))


if __name__ == "__main__":
    main()
