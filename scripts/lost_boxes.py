#!/usr/bin/env python3
"""Which boxes the chapter 1 runs lose, and why: a summary of a `study depal` boxes.csv.

    python3 scripts/lost_boxes.py docs/results/chapter1/lost-boxes/boxes.csv > summary.md

A box is lost when the run ends without extracting it. Its stage is the failure stage it met
most often, over all its attempts and grasp candidates (`fail_*` columns). The script counts
lost boxes by stage and by row, where row 0 is the load's front. It then checks the pattern of
issue 22: how many runs lose a multiple of 7 boxes, and how many of those lose whole rows of
one layer.
"""

import csv
import sys
from collections import Counter, defaultdict

STAGES = [
    "fail_no_grasp_ik",
    "fail_grasp_in_collision",
    "fail_approach",
    "fail_retreat",
    "fail_deposit",
    "fail_pick",
    "fail_transport",
]
RUN = ("robot", "mount", "policy", "pallet", "h", "d")


def stage_of(box):
    counts = {s: int(box[s]) for s in STAGES}
    best = max(STAGES, key=lambda s: counts[s])
    return best[len("fail_"):] if counts[best] > 0 else "never attempted"


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: lost_boxes.py BOXES.csv")
    with open(sys.argv[1]) as f:
        rows = list(csv.DictReader(f))
    missing = [c for c in RUN + ("box", "layer", "row", "outcome", *STAGES) if c not in rows[0]]
    if missing:
        sys.exit(f"{sys.argv[1]}: not a study depal boxes.csv (no column {missing[0]})")
    runs = defaultdict(list)
    for r in rows:
        runs[tuple(r[k] for k in RUN)].append(r)
    lost = [r for r in rows if r["outcome"] != "extracted"]
    print(f"# Lost boxes in {len(runs)} runs ({len(rows)} boxes, {len(lost)} not extracted)\n")
    print("## By the stage each lost box failed at most often\n")
    print("| stage | lost boxes | share |")
    print("|---|---|---|")
    for stage, n in Counter(stage_of(r) for r in lost).most_common():
        print(f"| {stage} | {n} | {100 * n / len(lost):.1f} % |")
    print("\n## By row (0 = the load's front; the deepest row holds 7 boxes across)\n")
    print("| row | boxes | lost | lost share | lost to no_grasp_ik |")
    print("|---|---|---|---|---|")
    for row in sorted({int(r["row"]) for r in rows}):
        here = [r for r in rows if int(r["row"]) == row]
        gone = [r for r in here if r["outcome"] != "extracted"]
        ik = sum(1 for r in gone if stage_of(r) == "no_grasp_ik")
        print(f"| {row} | {len(here)} | {len(gone)} | {100 * len(gone) / len(here):.0f} % | {ik} |")
    print("\n## Runs that lose a multiple of 7 boxes\n")
    sevens = whole = 0
    lines = []
    for key, boxes in runs.items():
        gone = [b for b in boxes if b["outcome"] != "extracted"]
        if not gone or len(gone) == len(boxes) or len(gone) % 7:
            continue
        sevens += 1
        groups = Counter((b["layer"], b["row"]) for b in gone)
        sizes = Counter((b["layer"], b["row"]) for b in boxes)
        whole_groups = sorted(g for g, n in groups.items() if n == sizes[g])
        if sum(groups[g] for g in whole_groups) == len(gone):
            whole += 1
        stages = Counter(stage_of(b) for b in gone)
        lines.append(
            f"| {' '.join(key)} | {len(gone)} | "
            f"{', '.join(f'L{layer} R{row}' for layer, row in whole_groups) or '-'} | "
            f"{', '.join(f'{s} {n}' for s, n in stages.most_common())} |"
        )
    partial = [k for k, b in runs.items() if 0 < sum(x["outcome"] != "extracted" for x in b) < len(b)]
    print(f"{sevens} of the {len(partial)} runs that lose some but not all boxes lose a multiple "
          f"of 7. In {whole} of them, every lost box belongs to a (layer, row) that is lost whole.\n")
    print("| run | lost | whole (layer, row) groups lost | stages |")
    print("|---|---|---|---|")
    for line in lines:
        print(line)


if __name__ == "__main__":
    main()
