#!/usr/bin/env python3
"""Spearman rank correlation of Table 4.2 (docs/results/chapter4.md) against the thesis.

Reads the Table 4.2 rows `| Mk | twin / thesis | ... |` (r_xy and r_theta for E-DET, H-DET,
E-MAN, H-MAN), averages each configuration's four modes, twin and thesis apart, and prints
Spearman's rho over the configurations for r_xy and for r_theta (ties get mean ranks).

    python3 scripts/chapter4_spearman.py [docs/results/chapter4.md ...]
"""
import re
import sys

ROW = re.compile(r"\| (M\d+) \|(.*)\|\s*$")


def table_4_2(path):
    """{configuration: [(twin, thesis) x 8]} from the first Table 4.2 row of each name."""
    rows = {}
    for line in open(path):
        m = ROW.match(line)
        if not m or m.group(1) in rows:
            continue
        cells = [c.strip() for c in m.group(2).split("|")]
        if len(cells) != 9:
            continue
        try:
            pairs = [tuple(float(x) for x in c.split(" / ")) for c in cells[:8]]
        except ValueError:
            continue  # another table's row (Table 4.3)
        if all(len(p) == 2 for p in pairs):
            rows[m.group(1)] = pairs
    return rows


def ranks(values):
    order = sorted(range(len(values)), key=lambda i: values[i])
    r = [0.0] * len(values)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and values[order[j + 1]] == values[order[i]]:
            j += 1
        for k in range(i, j + 1):
            r[order[k]] = (i + j) / 2
        i = j + 1
    return r


def spearman(a, b):
    ra, rb = ranks(a), ranks(b)
    n = len(a)
    ma, mb = sum(ra) / n, sum(rb) / n
    num = sum((x - ma) * (y - mb) for x, y in zip(ra, rb))
    den = (sum((x - ma) ** 2 for x in ra) * sum((y - mb) ** 2 for y in rb)) ** 0.5
    return num / den


def main():
    for path in sys.argv[1:] or ["docs/results/chapter4.md"]:
        rows = table_4_2(path)
        names = sorted(rows, key=lambda n: int(n[1:]))
        if not names:
            sys.exit(f"{path}: no Table 4.2 rows")
        for column, label in [(0, "r_xy"), (1, "r_theta")]:
            twin = [sum(rows[n][2 * m + column][0] for m in range(4)) / 4 for n in names]
            thesis = [sum(rows[n][2 * m + column][1] for m in range(4)) / 4 for n in names]
            print(f"{path}: {label} Spearman {spearman(twin, thesis):.3f} over {len(names)} configurations")


if __name__ == "__main__":
    main()
