#!/usr/bin/env python3
"""Planning speed of palletwin binaries side by side on one chapter 1 cell (issue 20).

    python3 scripts/plan_speed.py BINARY [BINARY ...] [--rounds 3] [--cell "ur10 HC cp-centered medium 0.5 0.3"]

Runs `BINARY study depal ... --threads 1 --json` for each binary in turn, `--rounds` times
(interleaved, so a change in the machine's load hits every binary alike), and prints per
binary the median over rounds of: the per-box planning time median and p90, the total
planning time, the run's wall time, and the collision checks; plus whether every binary
extracted the same boxes with the same motion times as the first.
"""

import argparse
import json
import statistics
import subprocess


def run(binary, cell):
    robot, mount, policy, pallet, h, d = cell.split()
    out = subprocess.run(
        [binary, "study", "depal", "--robots", robot, "--mounts", mount, "--policies", policy,
         "--pallets", pallet, "--h", h, "--d", d, "--threads", "1", "--json"],
        check=True, capture_output=True, text=True,
    ).stdout
    return json.loads(out)


def summary(doc):
    times = sorted(b["planning_time_s"] for b in doc["boxes"])
    return {
        "boxes": doc["boxes_extracted"],
        "median_ms": 1e3 * statistics.median(times) if times else float("nan"),
        "p90_ms": 1e3 * times[int(0.9 * len(times))] if times else float("nan"),
        "planning_s": sum(times),
        "wall_s": doc["wall_time_s"],
        "checks": doc["collision_checks"],
    }


def main():
    p = argparse.ArgumentParser()
    p.add_argument("binaries", nargs="+")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--cell", default="ur10 HC cp-centered medium 0.5 0.3")
    a = p.parse_args()
    rows = {b: [] for b in a.binaries}
    motions = {}
    for _ in range(a.rounds):
        for b in a.binaries:
            doc = run(b, a.cell)
            rows[b].append(summary(doc))
            motions[b] = [(x["name"], x["motion_time_s"]) for x in doc["boxes"]]
    first = a.binaries[0]
    print(f"cell: {a.cell}, {a.rounds} rounds, medians over rounds")
    print("| binary | boxes | per-box median (ms) | p90 (ms) | planning (s) | wall (s) | checks | same motions as first |")
    print("|---|---|---|---|---|---|---|---|")
    for b in a.binaries:
        m = {k: statistics.median(r[k] for r in rows[b]) for k in rows[b][0]}
        print(f"| {b} | {m['boxes']:.0f} | {m['median_ms']:.2f} | {m['p90_ms']:.1f} | {m['planning_s']:.2f} | "
              f"{m['wall_s']:.2f} | {m['checks']:.0f} | {motions[b] == motions[first]} |")


if __name__ == "__main__":
    main()
