#!/usr/bin/env python3
"""How a grid's results depend on the IK branch of each run's ready pose.

    cargo run --example ready_poses ur10,crx10ia,crx10ia_l > ready.csv
    python3 scripts/ready_pose_branches.py ready.csv docs/results/chapter1/full/runs.csv

The ready pose (plan::depal) is the IK solution nearest the model's home at the first of 8
tool-down TCP positions with a free one, so cells of one environment can start in different IK
branches, and the grasp candidates tried follow it. For each (robot, mount, pallet) and branch
(the signs of q3 and q5, the elbow and the wrist), this prints the cells started in it and the
share of their boxes extracted, in Markdown. Runs that did not start are left out. Pure Python.
"""

import csv
import os
import sys
from collections import defaultdict

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import study_rows  # noqa: E402


def main(argv):
    if len(argv) < 3:
        sys.exit(__doc__)
    ready_path, run_paths = argv[1], argv[2:]
    runs = study_rows.read(run_paths)
    groups = defaultdict(lambda: [0, 0, 0])  # cells, boxes extracted, boxes total
    poses = defaultdict(set)
    missing = 0
    try:
        with open(ready_path, newline="") as f:
            for line, r in enumerate(csv.DictReader(f), start=2):
                try:
                    key = tuple(r[k] for k in study_rows.KEY)
                    q = [float(r[f"q{i}"]) for i in range(1, 7)] if r["q1"] else None
                except (KeyError, ValueError) as e:
                    sys.exit(f"{ready_path}:{line}: {e}; is it the `ready_poses` example's CSV?")
                run = runs.get(key)
                if run is None:
                    missing += 1
                    continue
                if q is None or run.get("not_started"):
                    continue
                branch = ("q3+" if q[2] > 0 else "q3-") + " " + ("q5+" if q[4] > 0 else "q5-")
                g = groups[(key[0], key[1], key[3], branch)]
                g[0] += 1
                g[1] += int(run["boxes_extracted"])
                g[2] += int(run["boxes_total"])
                poses[(key[0], key[1])].add(tuple(round(v) for v in q))
    except OSError as e:
        sys.exit(f"{ready_path}: {e}")
    print("| cobot | mount | pallet | branch | cells | boxes extracted |")
    print("|---|---|---|---|---|---|")
    for (robot, mount, pallet, branch), (n, got, total) in sorted(groups.items()):
        print(f"| {robot} | {mount} | {pallet} | {branch} | {n} | {got / total:.2f} |")
    print()
    print("Distinct ready poses (rounded to 1 deg) per cobot and mount:")
    for (robot, mount), s in sorted(poses.items()):
        print(f"- {robot} {mount}: {len(s)}")
    if missing:
        print(f"\n({missing} ready poses had no run in the CSVs given.)")


if __name__ == "__main__":
    main(sys.argv)
