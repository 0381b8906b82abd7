#!/usr/bin/env python3
"""Compare two chapter 1 studies run by run, on the runs both have.

    python3 scripts/compare_studies.py --old A/shard*/runs*.csv --new B/shard*/runs*.csv [--robot ur10]

Reads `palletwin study depal` rows (runs.csv or a runs.partial.csv journal), pairs them by
(robot, mount, policy, pallet, h, d), and prints a Markdown table by (robot, mount, pallet):
the runs paired, the boxes extracted, the runs with >= 75 % and 100 % of the boxes, and the
summed run wall time, old -> new. Pure Python, no third-party modules.
"""

import argparse
import os
import sys
from collections import defaultdict

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import study_rows  # noqa: E402

def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", nargs="+", required=True, help="the first study's CSVs")
    ap.add_argument("--new", nargs="+", required=True, help="the second study's CSVs")
    ap.add_argument("--robot", help="only this cobot (e.g. ur10)")
    args = ap.parse_args()
    old, new = study_rows.read(args.old), study_rows.read(args.new)
    groups = defaultdict(lambda: [0, 0, 0, 0, 0, 0, 0, 0.0, 0.0])
    for key in sorted(old.keys() & new.keys()):
        if args.robot and key[0] != args.robot:
            continue
        o, n = old[key], new[key]
        total = int(o["boxes_total"])
        g = groups[(key[0], key[1], key[3])]
        for i, r in ((0, o), (1, n)):
            got = int(r["boxes_extracted"])
            g[1 + i] += got
            g[3 + i] += got >= 0.75 * total
            g[5 + i] += got == total
            g[7 + i] += float(r["wall_time_s"])
        g[0] += 1
    if not groups:
        sys.exit("no run is in both studies")
    print("| cobot | mount | pallet | runs | boxes | >= 75 % | 100 % | wall (s) |")
    print("|---|---|---|---|---|---|---|---|")
    order = {"low": 0, "medium": 1, "high": 2}
    for (robot, mount, pallet), g in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1], order.get(kv[0][2], 9))):
        print(f"| {robot} | {mount} | {pallet} | {g[0]} | {g[1]} -> {g[2]} | {g[3]} -> {g[4]} | {g[5]} -> {g[6]} | {g[7]:.0f} -> {g[8]:.0f} |")


if __name__ == "__main__":
    main()
