#!/usr/bin/env python3
"""A/B of two builds of the allocator benchmark in one session, alternating runs.

Usage (from the repository root, after building each bench binary and copying it aside):
    python3 tests/benches/ab.py BASE_BIN HEAD_BIN [ROUNDS] [CRITERION_FILTER]

Runs base, head, head, base, ... (ROUNDS pairs, default 2), reads Criterion's median of each
benchmark from target/criterion/**/new/estimates.json after each run, and prints per
benchmark the median over the runs of each build, the ratio head / base, and every run's
median. The peer (wls-alloc) is the same code in both builds: its ratio shows how much the
machine's load differed between the two builds' runs.
"""
import glob
import json
import os
import statistics
import subprocess
import sys
import time

base, head = sys.argv[1], sys.argv[2]
rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 2
filt = sys.argv[4:5]
root = os.path.join("target", "criterion")
res = {}
for r in range(rounds):
    for name, binary in ([("base", base), ("head", head)] if r % 2 == 0 else [("head", head), ("base", base)]):
        t0 = time.time()
        subprocess.run([binary, "--bench"] + filt, capture_output=True, text=True, check=True)
        for p in glob.glob(os.path.join(root, "**", "new", "estimates.json"), recursive=True):
            if os.path.getmtime(p) < t0:
                continue
            key = os.path.relpath(os.path.dirname(os.path.dirname(p)), root)
            median = json.load(open(p))["median"]["point_estimate"]
            res.setdefault(key, {}).setdefault(name, []).append(median)


def fmt(ns):
    return f"{ns / 1000:.2f} µs" if ns >= 1000 else f"{ns:.1f} ns"


print("| benchmark | base median | head median | head / base | runs base | runs head |")
print("|---|---|---|---|---|---|")
for k in sorted(res):
    b, h = res[k].get("base", []), res[k].get("head", [])
    bm = statistics.median(b) if b else None
    hm = statistics.median(h) if h else None
    ratio = f"{hm / bm:.2f}" if bm and hm else "-"
    runs = lambda xs: ", ".join(f"{x:.0f}" for x in xs)
    print(f"| {k} | {fmt(bm) if bm else 'n/a'} | {fmt(hm) if hm else 'n/a'} | {ratio} | {runs(b)} | {runs(h)} |")
