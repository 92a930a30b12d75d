"""Summarizes a run.sh output folder: per version, each adversary's and the
victim's mean return over the same 200 games (the same seeds, so the
differences against the `zero` adversary are paired), with standard errors;
and the protocol's per-step time split from the timing match."""

import csv
import glob
import json
import math
import os
import sys

out = sys.argv[1]


def returns(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return [float(r["return0"]) for r in rows], [float(r["return1"]) for r in rows]


def mean_se(xs):
    m = sum(xs) / len(xs)
    var = sum((x - m) ** 2 for x in xs) / (len(xs) - 1)
    return m, math.sqrt(var / len(xs))


print("| action version | adversary | adversary return | victim return | victim Δ vs zero (paired) |")
print("|---|---|---|---|---|")
for version in ["continuous", "discrete"]:
    base = os.path.join(out, f"{version}-zero.episodes.csv")
    if not os.path.exists(base):
        continue
    _, v0 = returns(base)
    for player in ["zero", "random", "own-reward", "value-diff"]:
        path = os.path.join(out, f"{version}-{player}.episodes.csv")
        if not os.path.exists(path):
            continue
        a, v = returns(path)
        (ma, sa), (mv, sv) = mean_se(a), mean_se(v)
        md, sd = mean_se([x - y for x, y in zip(v, v0)]) if player != "zero" else (0.0, 0.0)
        name = player if player in ("zero", "random") else f"trained: {player}"
        print(f"| {version} | {name} | {ma:.2f} ± {sa:.2f} | {mv:.2f} ± {sv:.2f} | {md:+.3f} ± {sd:.3f} |")

print()
print("| action version | game's own step (env.step + victim) | adapter's protocol work | adapter waiting for feint | feint's wall per step |")
print("|---|---|---|---|---|")
for version in ["continuous", "discrete"]:
    files = glob.glob(os.path.join(out, f"{version}-timing.*.json"))
    adapter = [f for f in files if not f.endswith(".match.json")]
    match = os.path.join(out, f"{version}-timing.match.json")
    if not adapter or not os.path.exists(match):
        continue
    t = json.load(open(adapter[0]))
    m = json.load(open(match))
    n = t["steps"]
    us = lambda s: f"{1e6 * s / n:.0f} µs"
    print(f"| {version} | {us(t['env_seconds'])} | {us(t['protocol_seconds'])} | {us(t['wait_seconds'])} | {us(m['wall_seconds'])} |")
