#!/usr/bin/env python3
"""The thesis' four chapter 1 findings, counted on a `palletwin study depal` grid.

    python3 scripts/chapter1_findings.py docs/results/chapter1/full/shard*/runs*.csv

Reads runs.csv files or runs.partial.csv journals (a run that appears twice counts once), and
prints Markdown: for each finding (thesis §1.4), the placements (h, d) that unload >= 75 % and
100 % of the boxes, side by side where the finding compares. The `runs` columns say how many
placements each count is out of (99 for a whole environment). Pure Python, no third-party
modules.
"""

import os
import sys
from collections import defaultdict

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import study_rows  # noqa: E402

SMALL = ("ur10", "crx10ia", "crx10ia_l")
PALLETS = ("low", "medium", "high")


def load(paths):
    """(robot, mount, policy, pallet) -> [placements run, >= 75 %, 100 %]."""
    cells = defaultdict(lambda: [0, 0, 0])
    for key, r in study_rows.read(paths).items():
        total, got = int(r["boxes_total"]), int(r["boxes_extracted"])
        c = cells[key[:4]]
        c[0] += 1
        c[1] += got >= 0.75 * total
        c[2] += got == total
    return cells


def fmt(c):
    return f"{c[1]} / {c[2]} of {c[0]}" if c[0] else "-"


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    cells = load(sys.argv[1:])
    print("Each cell: placements with >= 75 % / 100 % of the boxes, of the placements run.\n")

    print("**1. CP-centered >= CP-fixed for the small cobots** (HC and VC)\n")
    print("| cobot | mount | pallet | CP-fixed | CP-centered |")
    print("|---|---|---|---|---|")
    for robot in SMALL:
        for mount in ("HC", "VC"):
            for pallet in PALLETS:
                fixed = cells[(robot, mount, "cp-fixed", pallet)]
                centred = cells[(robot, mount, "cp-centered", pallet)]
                print(f"| {robot} | {mount} | {pallet} | {fmt(fixed)} | {fmt(centred)} |")

    print("\n**2. HC20DT best on medium and high pallets in HC, about 0 on low**\n")
    print("| cobot | policy | low | medium | high |")
    print("|---|---|---|---|---|")
    for robot in SMALL + ("h2515", "hc20dt"):
        for policy in ("cp-fixed", "cp-centered"):
            row = " | ".join(fmt(cells[(robot, "HC", policy, p)]) for p in PALLETS)
            print(f"| {robot} | {policy} | {row} |")

    print("\n**3. In VC the UR10 depalletizes all three pallet sizes** (from at least one placement)\n")
    print("| policy | low | medium | high |")
    print("|---|---|---|---|")
    for policy in ("cp-fixed", "cp-centered"):
        row = " | ".join(fmt(cells[("ur10", "VC", policy, p)]) for p in PALLETS)
        print(f"| {policy} | {row} |")

    print("\n**4. VRC helps the small cobots on low pallets** (VRC CP-shifted against HC)\n")
    print("| cobot | VRC CP-shifted | HC CP-fixed | HC CP-centered |")
    print("|---|---|---|---|")
    for robot in SMALL:
        vrc = cells[(robot, "VRC", "cp-shifted", "low")]
        hc = [cells[(robot, "HC", p, "low")] for p in ("cp-fixed", "cp-centered")]
        print(f"| {robot} | {fmt(vrc)} | {fmt(hc[0])} | {fmt(hc[1])} |")


if __name__ == "__main__":
    main()
