"""Rows of `palletwin study depal` CSVs (runs.csv or runs.partial.csv journals), shared by
scripts/compare_studies.py and scripts/chapter1_findings.py."""

import csv
import sys

KEY = ("robot", "mount", "policy", "pallet", "h", "d")
NEEDED = KEY + ("boxes_total", "boxes_extracted", "wall_time_s")


def read(paths):
    """{(robot, mount, policy, pallet, h, d): row} over `paths`; a run in several files keeps its
    first row. Exits with the file and the missing column on a file that is not a study CSV."""
    out = {}
    for path in paths:
        try:
            with open(path, newline="") as f:
                for r in csv.DictReader(f):
                    missing = [k for k in NEEDED if k not in r]
                    if missing:
                        sys.exit(f"{path}: no column {missing[0]}; is it a `study depal` runs.csv?")
                    out.setdefault(tuple(r[k] for k in KEY), r)
        except OSError as e:
            sys.exit(f"{path}: {e}")
    return out
