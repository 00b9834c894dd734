#!/usr/bin/env python3
"""Runs the allocator benchmark once and prints each row's Criterion median as a multiple of the
matvec floor and of the peer measured in the same run (and the same group).

Usage (from the repository root):
    cargo bench --no-default-features --bench allocators --no-run   # prints the binary's path
    python3 tests/benches/floor_table.py target/release/deps/allocators-<hash> [CRITERION_FILTER]

The floor is `floor:nalgebra-matvec`: the bare product f = P tau with nalgebra's fixed-size
SMatrix on the same wrenches. Reads target/criterion/**/new/estimates.json written by this run.
"""
import glob
import json
import os
import subprocess
import sys
import time

binary = sys.argv[1]
filt = sys.argv[2:3]
root = os.path.join("target", "criterion")
t0 = time.time()
subprocess.run([binary, "--bench"] + filt, check=True, stdout=subprocess.DEVNULL)
res = {}
for p in glob.glob(os.path.join(root, "**", "new", "estimates.json"), recursive=True):
    if os.path.getmtime(p) < t0:
        continue
    group, row = os.path.relpath(os.path.dirname(os.path.dirname(p)), root).rsplit(os.sep, 1)
    res.setdefault(group, {})[row] = json.load(open(p))["median"]["point_estimate"]


def fmt(ns):
    return f"{ns / 1000:.2f} µs" if ns >= 1000 else f"{ns:.1f} ns"


def ratio(x, base):
    return f"{x / base:.2f}" if base else "-"


print("| vehicle / wrenches | row | Criterion median | × floor | × peer |")
print("|---|---|---|---|---|")
for group in sorted(res):
    rows = res[group]
    floor = next((v for k, v in rows.items() if k.startswith("floor_nalgebra")), None)
    peer = next((v for k, v in rows.items() if k.startswith("peer_")), None)
    for row in sorted(rows, key=lambda r: (not r.startswith("floor"), r.startswith("peer"), rows[r])):
        x = rows[row]
        print(f"| {group.replace('_', ' ', 0)} | {row} | {fmt(x)} | {ratio(x, floor)} | {ratio(x, peer)} |")
