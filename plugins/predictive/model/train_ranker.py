#!/usr/bin/env python3
"""Fits selector `predictive`'s learned ranker (../src/rank.rs) and writes stroke_ranker.json.

Data: the CSVs of `fit_predictive ranker-data` (runner/examples/fit_predictive.rs: every
candidate of predictive's pool at every iteration of paper-table1's setting, with its features
and the ground truth before and after rehearsing it), in rounds (ROUNDS below): round 1 combs the
effect model's choice or a random candidate, round 2 the choice of the regression ranker this
one replaced, round 3 that of the ranker fitted on rounds 1-2, so the fit also sees the
better-combed states a ranker's choices lead to. In every round trials 0-15 fit and 16-23 are
held out. Each `ranker` round combs with the stroke_ranker.json the examples were built with, so
rebuild after writing it.

The label: the candidate's change of the ground-truth difference, as its rank among its
step's candidates (LambdaRank, LightGBM: it learns the top of each step's order, the part a
planner choosing one stroke uses); or, with STROKE_RANKER_OBJECTIVE=regression (the ranker
before), the change minus the mean change of its step's candidates under squared error
(scikit-learn). Either way a planner only ranks the candidates of one step, so what differs
between steps (how much any stroke can still gain) is left out.

    E="cargo run --release -p hairloop --example fit_predictive -- ranker-data"
    $E r1.csv 24 1000 effect 0.5
    git show 5e33435:plugins/predictive/model/stroke_ranker.json > plugins/predictive/model/stroke_ranker.json
    $E r2.csv 24 1002 ranker 0           # (rebuilt) the regression ranker before this one
    python3 plugins/predictive/model/train_ranker.py r1.csv r2.csv           # rebuild, then
    $E r3.csv 24 1003 ranker 0
    python3 plugins/predictive/model/train_ranker.py r1.csv r2.csv r3.csv    # the committed one

Needs numpy, scipy, scikit-learn and lightgbm (PyPI).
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
# STROKE_RANKER_OBJECTIVE: "lambdarank" (the committed ranker's) or "regression"
OBJECTIVE = os.environ.get("STROKE_RANKER_OBJECTIVE", "lambdarank")
assert OBJECTIVE in ("lambdarank", "regression"), f"STROKE_RANKER_OBJECTIVE={OBJECTIVE}"
RANK_TREES, GRADES = 400, 20
MODELS = {
    "regression": f"{TREES} regression trees of depth {DEPTH}, learning rate {RATE}, subsample "
                  "0.8, squared error (scikit-learn GradientBoostingRegressor, random_state 0)",
    "lambdarank": f"{RANK_TREES} trees of depth {DEPTH} (at most {2 ** DEPTH - 1} leaves), "
                  f"learning rate {RATE}, bagging 0.8, LambdaRank over each step's candidates in "
                  f"{GRADES} grades, truncation 20, NDCG at 3 (LightGBM, seed 0, one thread); "
                  "leaves negated: the lowest sum ranks first",
}
LABELS = {
    "regression": "the rehearsed change of the ground-truth difference minus its step's mean",
    "lambdarank": "the rehearsed change of the ground-truth difference, as its rank among its "
                  f"step's candidates in {GRADES} grades (the largest reduction highest)",
}
ROUNDS = [
    "seed 1000: the effect model's choice or a random candidate, half the iterations each",
    "seed 1002: the choice of the regression ranker committed before this one (commit 5e33435's "
    "stroke_ranker.json, fitted on three rounds of its own) in every iteration",
    "seed 1003: the choice of the LambdaRank ranker fitted on rounds 1-2, in every iteration",
]


def fit_regression(x, change, steps, fit):
    """Squared error on the change minus its step's mean (scikit-learn); the trees' sum
    predicts it."""
    centred = change.copy()
    for m in steps.values():
        centred[m] -= change[m].mean()
    model = GradientBoostingRegressor(n_estimators=TREES, max_depth=DEPTH, learning_rate=RATE,
                                      subsample=0.8, init="zero", random_state=0)
    model.fit(x[fit], centred[fit])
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
    return trees, model.predict(x)


def fit_lambdarank(x, change, steps, fit):
    """LightGBM's LambdaRank on each step's candidates, graded by their rank in the step's true
    change: it learns the top of each step's order, which is all a planner choosing one
    candidate uses, where squared error spends itself on the many strokes no planner would
    choose. The trees are written with their leaves negated, so that, as with the regression,
    the lowest sum is the best candidate."""
    import lightgbm

    grade = np.zeros(len(change), int)
    for m in steps.values():
        place = np.argsort(np.argsort(-change[m]))  # 0: the step's worst ... n - 1: its best
        grade[m] = place * GRADES // len(m)
    # a step's rows are all fitted or all held out (one trial's); LightGBM wants them together
    fitted = [m for m in steps.values() if fit[m[0]]]
    rows, group = np.concatenate(fitted), [len(m) for m in fitted]
    params = dict(objective="lambdarank", learning_rate=RATE, num_leaves=2 ** DEPTH - 1,
                  max_depth=DEPTH, min_data_in_leaf=20, bagging_fraction=0.8, bagging_freq=1,
                  seed=0, deterministic=True, num_threads=1, verbose=-1,
                  lambdarank_truncation_level=20, eval_at=[3], label_gain=list(range(GRADES)))
    booster = lightgbm.train(params, lightgbm.Dataset(x[rows], grade[rows], group=group),
                             num_boost_round=RANK_TREES)
    trees = [flatten(t["tree_structure"]) for t in booster.dump_model()["tree_info"]]
    return trees, -booster.predict(x)


def flatten(node):
    """A LightGBM tree (nested nodes) as rank.rs reads one: nodes in preorder, so every inner
    node's children come after it; `x <= threshold` goes left, as in LightGBM."""
    tree = {"feature": [], "threshold": [], "left": [], "right": [], "value": []}

    def visit(n):
        i = len(tree["feature"])
        for k in tree:
            tree[k].append(0)
        if "leaf_value" in n:
            tree["feature"][i], tree["value"][i] = -1, -float(n["leaf_value"])
            return i
        assert n["decision_type"] == "<=", n["decision_type"]
        tree["feature"][i], tree["threshold"][i] = int(n["split_feature"]), float(n["threshold"])
        tree["left"][i] = visit(n["left_child"])
        tree["right"][i] = visit(n["right_child"])
        return i

    visit(node)
    return tree


def main():
    rounds = [np.genfromtxt(path, delimiter=",", names=True) for path in sys.argv[1:]]
    x = np.vstack([np.column_stack([d[f] for f in FEATURES]) for d in rounds])
    change = np.concatenate([d["gt_after"] - d["gt_before"] for d in rounds])
    trial = np.concatenate([d["trial"] for d in rounds])
    # a step: one iteration of one trial of one round; `steps` holds each one's rows
    state = np.concatenate([(r * 1000 + d["trial"]) * 1000 + d["iteration"]
                            for r, d in enumerate(rounds)])
    steps = {s: np.flatnonzero(state == s) for s in np.unique(state)}
    fit = trial < FIT_TRIALS
    held = ~fit
    if OBJECTIVE == "lambdarank":
        trees, ranker = fit_lambdarank(x, change, steps, fit)
    else:
        trees, ranker = fit_regression(x, change, steps, fit)
    effect = x[:, 0] + x[:, 1]

    def figures(mask):
        """Per step (an iteration's candidates): the rank correlation with the true change, and
        the true change of the candidate each judge would choose, against the best (the
        oracle's) and the mean candidate's."""
        out = {"steps": 0, "candidates": int(mask.sum())}
        rho = {"ranker": [], "effect_model": []}
        pick = {"ranker": [], "effect_model": [], "oracle": [], "mean_candidate": []}
        for s in np.unique(state[mask]):
            m = steps[s]
            if len(m) < 2:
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

    rows = np.flatnonzero(held)[:: max(1, held.sum() // 24)][:24]
    out = {
        "features": FEATURES,
        "base": 0.0,
        # LightGBM's trees compare the features as they are, scikit-learn's rounded to single
        # precision (rank.rs rounds them when this is false)
        "full_precision": OBJECTIVE == "lambdarank",
        "fitted_by": "plugins/predictive/model/train_ranker.py",
        "data": "fit_predictive ranker-data (runner/examples/fit_predictive.rs), paper-table1's "
                f"setting, 24 trials a round; trials 0-{FIT_TRIALS - 1} of each fit, "
                f"{FIT_TRIALS}-23 held out; label: {LABELS[OBJECTIVE]}",
        "rounds": ROUNDS[:len(rounds)],
        "model": MODELS[OBJECTIVE],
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
