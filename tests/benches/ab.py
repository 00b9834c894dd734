#!/usr/bin/env python3
"""A/B of two builds of the allocator benchmark in one session, alternating runs.

Usage (from the repository root, after building each bench binary and copying it aside):
    python3 tests/benches/ab.py BASE_BIN HEAD_BIN [ROUNDS] [CRITERION_FILTER]
    python3 tests/benches/ab.py --latency BASE_BIN HEAD_BIN [ROUNDS]

Runs base, head, head, base, ... (ROUNDS pairs, default 2). By default it reads Criterion's
median of each benchmark from target/criterion/**/new/estimates.json after each run, and
prints per benchmark the median over the runs of each build, the ratio head / base, and every
run's median. With --latency, Criterion is filtered out (no benchmark matches) and each run's
per-call latency table (p50 / p99 of individually timed calls, `qp`, `wls` and the peer) is
read instead: per row, the median over the runs of each build's p50 and p99, their range, and
the ratios head / base. The peer (wls-alloc) is the same code in both builds: its ratio shows
how much the machine's load differed between the two builds' runs.
"""
import glob
import json
import os
import re
import statistics
import subprocess
import sys
import time

latency = sys.argv[1:2] == ["--latency"]
args = sys.argv[2:] if latency else sys.argv[1:]
base, head = args[0], args[1]
rounds = int(args[2]) if len(args) > 2 else 2
if latency and len(args) > 3:
    sys.exit("ab.py: --latency takes no Criterion filter (it runs none)")
filt = ["no benchmark has this name"] if latency else args[3:4]
root = os.path.join("target", "criterion")
UNIT = {"ns": 1.0, "µs": 1e3, "ms": 1e6, "s": 1e9}
ROW = re.compile(r"^(\S+)\s+(feasible|saturating)\s+(\S+)\s+([\d.]+)(ns|µs|ms|s)\s+([\d.]+)(ns|µs|ms|s)\s")
res = {}
for r in range(rounds):
    for name, binary in ([("base", base), ("head", head)] if r % 2 == 0 else [("head", head), ("base", base)]):
        t0 = time.time()
        run = subprocess.run([binary, "--bench"] + filt, capture_output=True, text=True, check=True)
        if latency:
            found = 0
            for line in run.stdout.splitlines():
                m = ROW.match(line)
                if m:
                    found += 1
                    key = " ".join(m.group(1, 2, 3))
                    p50 = float(m.group(4)) * UNIT[m.group(5)]
                    p99 = float(m.group(6)) * UNIT[m.group(7)]
                    res.setdefault(key, {}).setdefault(name, []).append((p50, p99))
            if not found:
                sys.exit(f"ab.py: no per-call latency row in the output of {binary}")
            continue
        for p in glob.glob(os.path.join(root, "**", "new", "estimates.json"), recursive=True):
            if os.path.getmtime(p) < t0:
                continue
            key = os.path.relpath(os.path.dirname(os.path.dirname(p)), root)
            median = json.load(open(p))["median"]["point_estimate"]
            res.setdefault(key, {}).setdefault(name, []).append(median)


def fmt(ns):
    return f"{ns / 1000:.2f} µs" if ns >= 1000 else f"{ns:.1f} ns"


def spread(xs):
    return f"{fmt(statistics.median(xs))} ({fmt(min(xs))}–{fmt(max(xs))})"


if latency:
    print(f"{rounds} runs of each build; median over the runs (range)")
    print()
    print("| row | base p50 | head p50 | head / base | base p99 | head p99 | head / base |")
    print("|---|---|---|---|---|---|---|")
    for k in sorted(res):
        b, h = res[k].get("base", []), res[k].get("head", [])
        if len(b) != rounds or len(h) != rounds:
            print(f"| {k} | rows in {len(b)} base and {len(h)} head runs of {rounds}: not compared |")
            continue
        cols = []
        for q in (0, 1):
            bq, hq = [x[q] for x in b], [x[q] for x in h]
            ratio = statistics.median(hq) / statistics.median(bq)
            cols += [spread(bq), spread(hq), f"{ratio:.2f}"]
        print(f"| {k} | " + " | ".join(cols) + " |")
    sys.exit(0)

print("| benchmark | base median | head median | head / base | runs base | runs head |")
print("|---|---|---|---|---|---|")
for k in sorted(res):
    b, h = res[k].get("base", []), res[k].get("head", [])
    bm = statistics.median(b) if b else None
    hm = statistics.median(h) if h else None
    ratio = f"{hm / bm:.2f}" if bm and hm else "-"
    runs = lambda xs: ", ".join(f"{x:.0f}" for x in xs)
    print(f"| {k} | {fmt(bm) if bm else 'n/a'} | {fmt(hm) if hm else 'n/a'} | {ratio} | {runs(b)} | {runs(h)} |")
