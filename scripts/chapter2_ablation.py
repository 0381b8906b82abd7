#!/usr/bin/env python3
"""The ablation table of docs/results/chapter2.md: each cell of the study without the straight
approach (docs/results/chapter2/ablation/runs.csv) beside the same seeds of the comparison with
it (docs/results/chapter2/compare/runs.csv). Standard library only.

    python3 scripts/chapter2_ablation.py [--ablation CSV] [--compare CSV]
"""
import argparse
import csv
import math

NAMES = {"transfer1": "Transfer 1", "transfer2": "Transfer 2", "transfer3": "Transfer 3",
         "extraction": "Extraction", "regrasping": "Regrasping", "culprit": "Culprit"}
PLANNERS = {"protamp": "PROTAMP-RRT", "tm-rrt": "TM-RRT", "planet": "Planet"}


def wilson(k, n, z=1.96):
    """Wilson score interval at 95 %, as fractions (the study's `wilson_interval`)."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def mean(rows, field):
    return sum(float(r[field]) for r in rows) / len(rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ablation", default="docs/results/chapter2/ablation/runs.csv")
    ap.add_argument("--compare", default="docs/results/chapter2/compare/runs.csv")
    a = ap.parse_args()
    abl = list(csv.DictReader(open(a.ablation)))
    comp = list(csv.DictReader(open(a.compare)))
    print("| task | planner | solved without the approach (Wilson 95 %) | mean time (s) "
          "| mean configurations | with it, the same seeds: solved, mean time (s), "
          "mean configurations |")
    print("|---|---|---|---|---|---|")
    for t, tname in NAMES.items():
        for i, (p, pname) in enumerate(PLANNERS.items()):
            without = [r for r in abl if r["task"] == t and r["planner"] == p]
            if not without:
                continue
            seeds = {r["seed"] for r in without}
            with_ = [r for r in comp if r["task"] == t and r["planner"] == p and r["seed"] in seeds]
            k = sum(r["solved"] == "true" for r in without)
            lo, hi = wilson(k, len(without))
            print("| %s | %s | %d/%d (%.0f-%.0f %%) | %.2f | %.0f | %d/%d, %.2f, %.0f |" % (
                tname if i == 0 else "", pname, k, len(without), 100 * lo, 100 * hi,
                mean(without, "planning_time_s"), mean(without, "configurations"),
                sum(r["solved"] == "true" for r in with_), len(with_),
                mean(with_, "planning_time_s"), mean(with_, "configurations")))


if __name__ == "__main__":
    main()
