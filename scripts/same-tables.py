#!/usr/bin/env python3
"""Whether two run folders hold the same results: their tables (iterations, trials, summary,
comparison) equal cell for cell, timing columns (`t_*`) aside.

    python3 scripts/same-tables.py RUN_A RUN_B     # exit 0 when equal, 1 when not

A refactoring must leave paper-table1's tables equal: run it before and after and compare.
"""
import csv
import sys

TABLES = ["iterations", "trials", "summary", "comparison"]


def rows(run, name):
    with open(f"{run}/tables/{name}.csv", newline="") as f:
        return list(csv.reader(f))


def main(a, b):
    same = True
    for name in TABLES:
        ra, rb = rows(a, name), rows(b, name)
        if ra[0] != rb[0]:
            print(f"{name}: columns differ\n  {ra[0]}\n  {rb[0]}")
            same = False
            continue
        kept = [i for i, column in enumerate(ra[0]) if not column.startswith("t_")]
        cells = lambda r: [[row[i] for i in kept] for row in r[1:]]
        equal = cells(ra) == cells(rb)
        print(f"{name}: {'equal' if equal else 'DIFFERENT'} ({len(ra) - 1} vs {len(rb) - 1} rows)")
        same &= equal
    print("same results" if same else "results differ")
    return 0 if same else 1


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))
