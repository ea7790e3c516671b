#!/usr/bin/env python3
"""Prints the dependencies whose features differ between the workspace build and the same build with
vlm-burn's `wgpu` feature: each such crate (and all that depends on it) is compiled twice in CI.
crates/workspace-hack turns those features on in both builds; after a dependency update, run this
and add what it prints (outside burn and CubeCL, whose features must differ) to that crate.

Usage: scripts/feature-diff.py   (from the repository; needs only cargo)
"""
import subprocess
import sys

GPU_SIDE = ("burn", "cubecl", "cubek", "vlm-burn", "wgpu", "naga")


def features(*extra):
    """{"name version": set of features} over the workspace's normal and build dependencies."""
    out = subprocess.run(
        ["cargo", "tree", "--workspace", "--locked", "-e", "normal,build", "-f", "{p}|{f}", "--prefix", "none", *extra],
        check=True, capture_output=True, text=True).stdout
    found = {}
    for line in out.splitlines():
        line = line.replace(" (*)", "").strip()
        if "|" not in line:
            continue
        package, names = line.split("|", 1)
        key = " ".join(package.split()[:2])
        found.setdefault(key, set()).update(f.strip() for f in names.split(",") if f.strip())
    return found


def main():
    base, gpu = features(), features("--features", "vlm-burn/wgpu")
    differ = [(k, sorted(gpu[k] - base[k])) for k in sorted(base.keys() & gpu.keys())
              if gpu[k] - base[k] and not k.split()[0].startswith(GPU_SIDE)]
    for key, extra in differ:
        print(f"{key}: {', '.join(extra)}")
    if not differ:
        print("the two builds agree outside burn and CubeCL", file=sys.stderr)
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
