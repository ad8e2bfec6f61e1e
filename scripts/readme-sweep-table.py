#!/usr/bin/env python3
"""Writes a sweep's pooled table into a markdown file, between the markers
<!-- sweep:NAME:begin --> and <!-- sweep:NAME:end --> (NAME = the sweep's experiment), so the
README's figures come from the sweep folder instead of being typed.

Usage: scripts/readme-sweep-table.py SWEEP_DIR [FILE.md]   (default README.md)

The table is the sweep report's `tables/pooled.csv` (points that differ only by seed, pooled:
van Elteren p, stratified bootstrap CI), one row per group and (method, baseline) pair, with
how many of the sweep's points it covers, so a table from a sweep still running says so.
"""
import csv
import json
import pathlib
import sys


def num(text, digits=3):
    return "–" if text == "" else f"{float(text):.{digits}f}"


def pvalue(text):
    if text in ("", "-"):
        return "–"
    p = float(text)
    return f"{p:.1e}" if p < 1e-3 else f"{p:.3f}"


def main():
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    sweep = pathlib.Path(sys.argv[1])
    target = pathlib.Path(sys.argv[2] if len(sys.argv) == 3 else "README.md")
    try:
        definition = json.loads((sweep / "sweep.json").read_text())
        rows = list(csv.DictReader((sweep / "tables" / "pooled.csv").open()))
    except OSError as e:
        sys.exit(f"error: {sweep} is no sweep folder with a report ({e}); run `hairloop report {sweep}`")
    name = definition["experiment"]
    statuses = [sweep / "status" / f"{p['name']}.json" for p in definition["points"]]
    finished = sum(
        1 for s in statuses if s.exists() and json.loads(s.read_text())["state"] == "finished"
    )
    lines = [
        f"From `hairloop sweep` of `{definition['source']}`: {finished} of "
        f"{len(definition['points'])} points finished (`scripts/readme-sweep-table.py` wrote this "
        "table from the sweep folder's `tables/pooled.csv`). Final difference in radians, pooled "
        "over the row's seeds; reduction of the method's mean against the baseline's; "
        "95 % CI of the difference (stratified bootstrap); p: van Elteren's stratified test.",
        "",
        "| setting | seeds | method vs baseline | perceived | reduction; 95 % CI of the difference (rad); p | per-seed p | ground truth | reduction; 95 % CI (rad); p |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        setting = r["group"] if r["group"] != "(the file's settings)" else "—"
        ci = f"[{num(r['ci_low'])}, {num(r['ci_high'])}]"
        gt_ci = f"[{num(r['gt_ci_low'])}, {num(r['gt_ci_high'])}]"
        per_seed = ", ".join(pvalue(p) for p in r["per_seed_p"].split())
        lines.append(
            f"| {setting} | {r['seeds']} | {r['method']} vs {r['baseline']} "
            f"| {num(r['final_mean'])} vs {num(r['baseline_final_mean'])} "
            f"| {float(r['reduction_pct']):.1f} %; {ci}; p = {pvalue(r['p_van_elteren'])} "
            f"| {per_seed} "
            f"| {num(r['gt_final_mean'])} vs {num(r['gt_baseline_final_mean'])} "
            f"| {num(r['gt_reduction_pct'], 1)} %; {gt_ci}; p = {pvalue(r['gt_p_van_elteren'])} |"
        )
    begin, end = f"<!-- sweep:{name}:begin -->", f"<!-- sweep:{name}:end -->"
    text = target.read_text()
    if begin not in text or end not in text:
        sys.exit(f"error: {target} has no {begin} … {end} block to fill")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    target.write_text(head + begin + "\n" + "\n".join(lines) + "\n" + end + tail)
    print(f"{target}: {len(rows)} rows from {sweep}")


if __name__ == "__main__":
    main()
