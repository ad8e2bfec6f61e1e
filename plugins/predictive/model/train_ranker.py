#!/usr/bin/env python3
"""Fits selector `predictive`'s learned ranker (../src/rank.rs) and writes stroke_ranker.json.

Data: the CSVs of `fit_predictive ranker-data` (runner/examples/fit_predictive.rs: every
candidate of predictive's pool at every iteration of paper-table1's setting, with its features
and the ground truth before and after rehearsing it), in rounds (ROUNDS below): round 1 combs the
effect model's choice or a random candidate, each later round the choice of the ranker fitted
on the rounds before it, so the fit also sees the better-combed states its own choices lead to. In every round trials 0-15 fit and 16-23 are held out.

The label is the candidate's change of the ground-truth difference minus the mean change of
its iteration's candidates: a planner only ranks the candidates of one step, so what differs
between steps (how much any stroke can still gain) is left out. The model: gradient-boosted
regression trees (scikit-learn, squared error, from zero).

    E="cargo run --release -p hairloop --example fit_predictive -- ranker-data"
    $E r1.csv 24 1000 effect 0.5
    python3 plugins/predictive/model/train_ranker.py r1.csv                  # rebuild, then
    $E r2.csv 24 1001 ranker 0.5
    python3 plugins/predictive/model/train_ranker.py r1.csv r2.csv           # rebuild, then
    $E r3.csv 24 1002 ranker 0
    python3 plugins/predictive/model/train_ranker.py r1.csv r2.csv r3.csv    # the committed one

Needs numpy, scipy and scikit-learn (PyPI).
"""
import json
import os
import sys

import numpy as np
from scipy.stats import spearmanr
from sklearn.ensemble import GradientBoostingRegressor

FEATURES = ["turned", "vacated", "cover", "lack", "diff", "head_target", "head_current",
            "length_px", "off_hair", "repeat", "fix", "damage", "wrong", "high"]
FEATURES += [f"heading{a}_diff{d}" for a in range(4) for d in range(3)] + ["tail", "tail_wrong"]
FIT_TRIALS = 16
TREES, DEPTH, RATE = 200, 4, 0.05
ROUNDS = [
    "seed 1000: the effect model's choice or a random candidate, half the iterations each",
    "seed 1001: round 1's ranker's choice or a random candidate, half the iterations each",
    "seed 1002: round 2's ranker's choice in every iteration",
]


def main():
    rounds = [np.genfromtxt(path, delimiter=",", names=True) for path in sys.argv[1:]]
    x = np.vstack([np.column_stack([d[f] for f in FEATURES]) for d in rounds])
    change = np.concatenate([d["gt_after"] - d["gt_before"] for d in rounds])
    trial = np.concatenate([d["trial"] for d in rounds])
    # a step: one iteration of one trial of one round
    state = np.concatenate([(r * 1000 + d["trial"]) * 1000 + d["iteration"]
                            for r, d in enumerate(rounds)])
    centred = change.copy()
    for s in np.unique(state):
        m = state == s
        centred[m] -= change[m].mean()
    fit = trial < FIT_TRIALS
    held = ~fit
    model = GradientBoostingRegressor(n_estimators=TREES, max_depth=DEPTH, learning_rate=RATE,
                                      subsample=0.8, init="zero", random_state=0)
    model.fit(x[fit], centred[fit])
    ranker = model.predict(x)
    effect = x[:, 0] + x[:, 1]

    def figures(mask):
        """Per step (an iteration's candidates): the rank correlation with the true change, and
        the true change of the candidate each judge would choose, against the best (the
        oracle's) and the mean candidate's."""
        out = {"steps": 0, "candidates": int(mask.sum())}
        rho = {"ranker": [], "effect_model": []}
        pick = {"ranker": [], "effect_model": [], "oracle": [], "mean_candidate": []}
        for s in np.unique(state[mask]):
            m = state == s
            if m.sum() < 2:
                continue
            out["steps"] += 1
            for name, score in (("ranker", ranker), ("effect_model", effect)):
                r = spearmanr(score[m], change[m]).correlation
                if np.isfinite(r):
                    rho[name].append(r)
                pick[name].append(change[m][np.argmin(score[m])])
            pick["oracle"].append(change[m].min())
            pick["mean_candidate"].append(change[m].mean())
        mean = {k: float(np.mean(v)) for k, v in pick.items()}
        gain = mean["oracle"] - mean["mean_candidate"]
        for name in ("ranker", "effect_model"):
            out[name] = {
                "spearman_rho_per_step": round(float(np.mean(rho[name])), 4),
                "true_change_of_its_choice": round(mean[name], 5),
                "share_of_the_oracles_gain": round((mean[name] - mean["mean_candidate"]) / gain, 3),
            }
        out["oracle_true_change"] = round(mean["oracle"], 5)
        out["mean_candidate_true_change"] = round(mean["mean_candidate"], 5)
        return out

    trees = []
    for (tree,) in model.estimators_:
        t = tree.tree_
        leaf = t.children_left < 0
        trees.append({
            "feature": [-1 if l else int(f) for f, l in zip(t.feature, leaf)],
            "threshold": [0.0 if l else float(v) for v, l in zip(t.threshold, leaf)],
            "left": [0 if l else int(c) for c, l in zip(t.children_left, leaf)],
            "right": [0 if l else int(c) for c, l in zip(t.children_right, leaf)],
            "value": [float(RATE * v) for v in t.value[:, 0, 0]],
        })
    rows = np.flatnonzero(held)[:: max(1, held.sum() // 24)][:24]
    out = {
        "features": FEATURES,
        "base": 0.0,
        "fitted_by": "plugins/predictive/model/train_ranker.py",
        "data": "fit_predictive ranker-data (runner/examples/fit_predictive.rs), paper-table1's "
                f"setting, 24 trials a round; trials 0-{FIT_TRIALS - 1} of each fit, "
                f"{FIT_TRIALS}-23 held out; label: the rehearsed change of the ground-truth "
                "difference minus its step's mean",
        "rounds": ROUNDS[:len(rounds)],
        "model": f"{TREES} regression trees of depth {DEPTH}, learning rate {RATE}, "
                 "subsample 0.8 (scikit-learn GradientBoostingRegressor, random_state 0)",
        "fit": figures(fit),
        "held_out": figures(held),
        "held_out_per_round": [figures(held & (state // 1_000_000 == r)) for r in range(len(rounds))],
        "check": [{"x": [float(v) for v in x[i]], "y": float(ranker[i])} for i in rows],
        "trees": trees,
    }
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "stroke_ranker.json")
    with open(path, "w") as f:
        head = {k: v for k, v in out.items() if k not in ("check", "trees")}
        text = json.dumps(head, indent=2)[:-2]
        # the figures readable at the top; the rows and the trees one line each
        text += ',\n  "check": ' + json.dumps(out["check"]) + ',\n  "trees": [\n'
        text += ",\n".join("    " + json.dumps(t) for t in trees) + "\n  ]\n}\n"
        f.write(text)
    print(json.dumps({k: out[k] for k in ("fit", "held_out")}, indent=2))


if __name__ == "__main__":
    main()
