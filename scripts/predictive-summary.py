#!/usr/bin/env python3
"""The README's table of `predictive` and `oracle` against root-centric, from sweep folders of
experiments/predictive.toml (hairloop sweep experiments/predictive.toml --over experiment.seed=1..5).

Usage: scripts/predictive-summary.py SWEEP_DIR[:OLD=NEW,...] [SWEEP_DIR[:OLD=NEW,...] ...] [README.md]

Reads every point's runs/<point>/tables/{iterations,trials}.csv of every folder given; `:OLD=NEW`
renames a folder's method OLD to NEW (e.g. a sweep run with `--set
method[1].selector.learned=false` gives `predictive:predictive=predictive-effect`), `OLD=-`
leaves it out. A method
(e.g. the baseline) found in several folders must have the same rows in each, and is counted
once. Pooled over the points (seeds), for
each method against the baseline root-centric, perceived and by ground truth: the final
difference, the area under the convergence curve (the mean over iterations 0..N), and the
iterations a method needs to reach root-centric's final value of the same trial (N + 1 when it
never does). Trials of one (seed, trial) share their initial head and target, so differences are
paired: the mean paired difference with a 95 % bootstrap CI (10 000 resamples of the pairs, seed 0)
and Wilcoxon's signed-rank test. Where every run has it, the final ground truth over the hair regions (`gt_region_score`), pooled
and per seed. Also the median planning time per iteration. Writes the table
between <!-- predictive:begin --> and <!-- predictive:end --> in README.md (or the .md file given).
"""

import csv
import pathlib
import sys

import numpy as np
from scipy import stats

BASELINE = "root-centric"


def rows_of(sweep, rename, table):
    """Every point's rows of `table` in folder `sweep`, by (method, point), methods renamed."""
    out = {}
    for f in sorted(sweep.glob(f"runs/*/tables/{table}")):
        point = f.parent.parent.name
        with f.open() as fh:
            for r in csv.DictReader(fh):
                r["method"] = rename.get(r["method"], r["method"])
                if r["method"] != "-":
                    out.setdefault((r["method"], point), []).append(r)
    if not out:
        sys.exit(f"error: {sweep} holds no runs/*/tables/{table}")
    return out


def load(folders):
    """The iterations and trials tables of every folder, merged: a (method, point) in several
    folders must have the same rows (timing columns aside)."""
    merged = {"iterations.csv": {}, "trials.csv": {}}
    for sweep, rename in folders:
        for table, known in merged.items():
            for key, rs in rows_of(sweep, rename, table).items():
                if key in known:
                    untimed = lambda rows: [
                        {c: v for c, v in r.items() if not c.startswith("t_")} for r in rows
                    ]
                    if untimed(known[key]) != untimed(rs):
                        sys.exit(f"error: {key[0]} at {key[1]} differs between the folders ({sweep})")
                    continue
                known[key] = rs
    curves = {}
    for (method, point), rs in merged["iterations.csv"].items():
        by_trial = {}
        for r in rs:
            by_trial.setdefault(int(r["trial"]), []).append(r)
        for trial, rs in by_trial.items():
            rs.sort(key=lambda r: int(r["iteration"]))
            curves[(method, point, trial)] = {
                "score": np.array([float(r["score"]) for r in rs]),
                "gt": np.array([float(r["gt_score"]) for r in rs]),
                # runs written before the column existed have none
                "region": np.array([float(r.get("gt_region_score") or "nan") for r in rs]),
                "plan_ms": np.array([float(r["t_plan_ms"]) for r in rs[:-1]]),
            }
    trials = [r for rs in merged["trials.csv"].values() for r in rs]
    return curves, trials


def folder(arg):
    """SWEEP_DIR[:OLD=NEW,...] -> (path, renames)."""
    path, _, renames = arg.partition(":")
    rename = {}
    for pair in filter(None, renames.split(",")):
        old, eq, new = pair.partition("=")
        if not (old and eq and new):
            sys.exit(f"error: {arg}: a rename is OLD=NEW, got {pair!r}")
        rename[old] = new
    return pathlib.Path(path), rename


def reach(curve, goal):
    hit = np.nonzero(curve <= goal + 1e-12)[0]
    return int(hit[0]) if len(hit) else len(curve)


def paired(a, b):
    d = np.asarray(a) - np.asarray(b)
    rng = np.random.default_rng(0)
    boots = rng.choice(d, size=(10000, len(d)), replace=True).mean(axis=1)
    lo, hi = np.percentile(boots, [2.5, 97.5])
    p = stats.wilcoxon(a, b).pvalue if np.any(d != 0) else 1.0
    return d.mean(), lo, hi, p


def fmt_p(p):
    return f"{p:.3f}" if p >= 0.001 else f"{p:.1e}"


def main():
    args = sys.argv[1:]
    target = pathlib.Path(args.pop() if args and args[-1].endswith(".md") else "README.md")
    if not args:
        sys.exit(__doc__)
    curves, trials = load([folder(a) for a in args])
    pairs = sorted({(p, t) for (m, p, t) in curves if m == BASELINE})
    # the planner first, then the upper bound
    methods = sorted({m for (m, _, _) in curves if m != BASELINE}, key=lambda m: ("oracle" in m, m))
    points = sorted({p for p, _ in pairs})
    lines = [
        f"From `scripts/predictive-summary.py` on {'the sweep' if len(args) == 1 else 'sweeps'} of `experiments/predictive.toml`: "
        f"{len(points)} seeds × {len(pairs) // max(len(points), 1)} trials, paired by (seed, trial); "
        f"reduction of the method's mean against root-centric's; 95 % bootstrap CI of the mean "
        f"paired difference; p: Wilcoxon's signed-rank test.",
        "",
        "| method vs root-centric | measure | perceived | reduction; CI (rad or it.); p | ground truth | reduction; CI; p |",
        "|---|---|---|---|---|---|",
    ]
    for m in methods:
        keep = [k for k in pairs if (m, *k) in curves]
        base = [curves[(BASELINE, *k)] for k in keep]
        own = [curves[(m, *k)] for k in keep]
        for measure in ("final", "mean over iterations", "iterations to reach root-centric's final"):
            cells = []
            for side in ("score", "gt"):
                if measure == "final":
                    a = [c[side][-1] for c in own]
                    b = [c[side][-1] for c in base]
                elif measure == "mean over iterations":
                    a = [c[side].mean() for c in own]
                    b = [c[side].mean() for c in base]
                else:
                    a = [reach(o[side], bc[side][-1]) for o, bc in zip(own, base)]
                    b = [reach(bc[side], bc[side][-1]) for bc in base]
                d, lo, hi, p = paired(a, b)
                red = 100 * (1 - np.mean(a) / np.mean(b))
                cells.append(f"{np.mean(a):.3f} vs {np.mean(b):.3f}")
                cells.append(f"{red:.1f} %; [{lo:.3f}, {hi:.3f}]; p = {fmt_p(p)}")
            lines.append(f"| {m} | {measure} | " + " | ".join(cells) + " |")
    lines.append("")
    # the hair regions' ground truth only where every run has it (sweeps written before it have none)
    region = all(not np.isnan(c["region"][-1]) for c in curves.values())
    sides = [("score", "perceived"), ("gt", "ground truth")]
    sides += [("region", "ground truth over the hair regions")] if region else []
    for m in methods:
        if region:
            keep = [k for k in pairs if (m, *k) in curves]
            a = [curves[(m, *k)]["region"][-1] for k in keep]
            b = [curves[(BASELINE, *k)]["region"][-1] for k in keep]
            d, lo, hi, p = paired(a, b)
            lines.append(
                f"- {m}, final ground truth over the hair regions (`gt_region_score`), pooled: "
                f"{np.mean(a):.3f} vs {np.mean(b):.3f}, {100 * (1 - np.mean(a) / np.mean(b)):.1f} %; "
                f"[{lo:.3f}, {hi:.3f}]; p = {fmt_p(p)}"
            )
        for side, label in sides:
            per = []
            for point in points:
                keep = [k for k in pairs if k[0] == point and (m, *k) in curves]
                a = [curves[(m, *k)][side][-1] for k in keep]
                b = [curves[(BASELINE, *k)][side][-1] for k in keep]
                if keep:
                    _, _, _, p = paired(a, b)
                    per.append(f"{point} {100 * (1 - np.mean(a) / np.mean(b)):.1f} % (p = {fmt_p(p)})")
            lines.append(f"- {m}, final {label}, per seed: " + ", ".join(per))
    # where each method's lead lies: the perceived field, the true angles over the perceived
    # masks (gt_view), the world's own masks (ground truth), the hair masks' mismatch
    finals = {}
    cols = ["final_score", "final_gt_view_score", "final_gt_score"]
    cols += ["final_gt_region_score"] if region else []
    cols += ["final_gt_hair_mismatch"]
    for r in trials:
        finals.setdefault(r["method"], []).append([float(r[c]) for c in cols])
    header = ["final perceived", "final `gt_view`", "final ground truth"]
    header += ["final ground truth over the hair regions"] if region else []
    header += ["final hair mismatch (1 − IoU)"]
    lines.append("")
    lines.append("| method | " + " | ".join(header) + " |")
    lines.append("|---" * (len(header) + 1) + "|")
    for m in [BASELINE] + methods:
        means = np.mean(finals[m], axis=0)
        lines.append(f"| {m} | " + " | ".join(f"{v:.3f}" for v in means) + " |")
    times = {
        m: np.median(np.concatenate([c["plan_ms"] for (mm, _, _), c in curves.items() if mm == m]))
        for m in [BASELINE] + methods
    }
    lines.append("")
    lines.append(
        "Median planning time per iteration (the run's `t_plan_ms`, one 512² frame, 2 cores shared "
        "by the trials): " + ", ".join(f"{m} {t:.0f} ms" for m, t in times.items()) + "."
    )
    text = target.read_text()
    begin, end = "<!-- predictive:begin -->", "<!-- predictive:end -->"
    if begin not in text or end not in text:
        sys.exit(f"error: {target} has no {begin} … {end} block to fill")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    target.write_text(head + begin + "\n" + "\n".join(lines) + "\n" + end + tail)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
