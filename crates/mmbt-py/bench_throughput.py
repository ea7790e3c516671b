#!/usr/bin/env python3
"""Trees/s from Python: mmbt.Linter.lint beside BehaviorTree.CPP 4.8.2's createTreeFromText
(behaviortreepy 0.1.4), in the same process, on the teacher corpus.

BT.CPP gets the library's primitives registered and the `obj` shim applied beforehand, outside
the timed loop, as python/btcpp_throughput.py does; mmbt judges the trees as given. Prints the
median and best of --repeat passes for both.

    python crates/mmbt-py/bench_throughput.py [--corpus FILE] [--repeat N]
"""
import argparse
import json
import os
import sys
import time

import mmbt

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(REPO, "python"))


def passes(trees, load, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        for xml in trees:
            load(xml)
        times.append(time.perf_counter() - start)
    times.sort()
    return {
        "median_trees_per_second": round(len(trees) / times[len(times) // 2], 1),
        "best_trees_per_second": round(len(trees) / times[0], 1),
    }


def btcpp_loader(library, trees):
    """createTreeFromText with the primitives registered; the trees shimmed beforehand."""
    import btcpp_oracle
    import behaviortreepy as bt

    actions, conditions, obj_nodes = btcpp_oracle.load_library(library)
    shimmed = [btcpp_oracle.apply_obj_shim(xml.encode("utf-8"), obj_nodes)[0] for xml in trees]
    factory = bt.BehaviorTreeFactory()
    ok = lambda _node: bt.NodeStatus.SUCCESS  # noqa: E731
    for name in actions:
        factory.register_simple_action(name, ok)
    for name in conditions:
        factory.register_simple_condition(name, ok)
    return shimmed, factory.create_tree_from_text


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--corpus", default=os.path.join(REPO, "..", "shared", "data", "teacher_corpus.jsonl"))
    parser.add_argument("--library", default=os.path.join(REPO, "data", "primitives", "pal_v1.json"))
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args()
    with open(args.corpus, encoding="utf-8") as f:
        trees = [json.loads(line)["conformance_xml"] for line in f if line.strip()]
    linter = mmbt.Linter()
    result = {"trees": len(trees), "passes": args.repeat}
    result["mmbt_lint"] = passes(trees, lambda xml: linter.lint(xml, extract="never"), args.repeat)
    try:
        shimmed, load = btcpp_loader(args.library, trees)
    except ImportError as e:
        result["btcpp"] = f"skipped: {e}"
    else:
        devnull, saved = os.open(os.devnull, os.O_WRONLY), os.dup(1)
        try:
            os.dup2(devnull, 1)  # BT.CPP prints a BTCPP_format warning per tree
            result["btcpp"] = passes(shimmed, load, args.repeat)
        finally:
            os.dup2(saved, 1)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
