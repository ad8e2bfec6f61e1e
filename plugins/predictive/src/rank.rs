//! The learned ranker of selector `predictive`: a candidate stroke described by numbers a real
//! robot has (the effect model's two predicted terms; how much scored hair and hair the target
//! lacks the comb sweeps; the difference under it and the angles between the comb's heading and
//! the target's and the current hair's orientation there; the stroke's length; how much of it
//! runs off the hair; how much of its sweep the previous stroke swept already; how its sweep
//! falls by the heading's angle to the target and the difference there, and past its end), and
//! a small ensemble of trees fitted (LambdaRank) to the order of the *ground-truth* difference's
//! change that rehearsing each of a step's candidates on the simulator produced
//! (`model/train_ranker.py`, on data from `runner/examples/fit_predictive.rs ranker-data`;
//! model/README.md has the recipe and the held-out figures). The trees are read from
//! `model/stroke_ranker.json` at build time — never anything from the simulator at run time. They were fitted on features worked out with the
//! committed effect parameters: other `effect.*` options change what they read.

use crate::effect::{EffectParams, Touch};
use hairloop_api::orientation::angular_distance;
use hairloop_api::{polyline_length, Stroke};
use std::f32::consts::PI;
use std::sync::OnceLock;

/// The features, in the order the trees read them. After the stroke's own ten, how its
/// sweep's weight (over scored hair where the target has hair) falls: `fix`, the difference
/// where the comb heads within 22.5° of the target's orientation; `damage`, the share heading
/// more than 45° off it where the difference is small (< 0.35 rad); `wrong`, the share heading
/// more than 45° off; `high`, the share where the difference is large (≥ 1 rad); then the
/// shares by the heading's angle to the target (`heading0` < 22.5°, `1` < 45°, `2` < 90°, `3`
/// beyond) and the difference (`diff0` < 0.35 rad, `1` < 1 rad, `2` beyond); `tail`, the
/// share past the stroke's end, and `tail_wrong` of it heading more than 45° off.
pub const FEATURES: [&str; 28] = [
    "turned",
    "vacated",
    "cover",
    "lack",
    "diff",
    "head_target",
    "head_current",
    "length_px",
    "off_hair",
    "repeat",
    "fix",
    "damage",
    "wrong",
    "high",
    "heading0_diff0",
    "heading0_diff1",
    "heading0_diff2",
    "heading1_diff0",
    "heading1_diff1",
    "heading1_diff2",
    "heading2_diff0",
    "heading2_diff1",
    "heading2_diff2",
    "heading3_diff0",
    "heading3_diff1",
    "heading3_diff2",
    "tail",
    "tail_wrong",
];

/// The edges of the heading's bins (its angle to the target's orientation, rad) and of the
/// difference's.
const HEADING_BINS: [f32; 3] = [PI / 8.0, PI / 4.0, PI / 2.0];
const DIFF_BINS: [f32; 2] = [0.35, 1.0];

pub type Features = [f64; FEATURES.len()];

/// What the features are worked out from: the planner's predicted state of the frame.
pub struct Frame<'a> {
    pub params: &'a EffectParams,
    pub width: usize,
    pub height: usize,
    /// Predicted current orientation (as traced on) and the target's, per pixel.
    pub current: &'a [f32],
    pub target: &'a [f32],
    /// The predicted difference per pixel (NaN where not scored).
    pub difference: &'a [f32],
    /// Scored pixels comparing two orientations, and scored pixels the target lacks.
    pub scored: &'a [bool],
    pub mismatched: &'a [bool],
    /// The perceived current hair.
    pub hair: &'a [bool],
    /// Pixels the previous iteration's strokes swept.
    pub previous: &'a [bool],
    pub scored_px: f64,
    pub directed: bool,
}

/// A candidate's features: `turned` and `vacated` are the effect model's terms (its predicted
/// change of the score), `touches` the stroke's footprint over every scored pixel.
pub fn features(
    frame: &Frame<'_>,
    turned: f64,
    vacated: f64,
    touches: &[Touch],
    stroke: &Stroke,
) -> Features {
    let (mut cover, mut lack, mut diff, mut head_target, mut head_current, mut repeat) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut fix, mut tail, mut tail_wrong) = (0.0, 0.0, 0.0);
    let mut shares = [0.0; 12];
    for t in touches {
        let k = t.pixel as usize;
        let w = frame.params.weight(t) as f64;
        if frame.scored[k] {
            let d = frame.difference[k];
            let away = angular_distance(t.heading, frame.target[k], frame.directed);
            cover += w;
            diff += w * d as f64;
            head_target += w * away as f64;
            head_current +=
                w * angular_distance(t.heading, frame.current[k], frame.directed) as f64;
            if frame.previous[k] {
                repeat += w;
            }
            let heading = HEADING_BINS.iter().filter(|&&edge| away >= edge).count();
            let difference = DIFF_BINS.iter().filter(|&&edge| d >= edge).count();
            shares[heading * 3 + difference] += w;
            if heading == 0 {
                fix += w * d as f64;
            }
            if t.beyond > 0.0 {
                tail += w;
                if heading >= 2 {
                    tail_wrong += w;
                }
            }
        } else if frame.mismatched[k] {
            lack += w;
        }
    }
    let swept = cover.max(1e-9);
    let path = &stroke.path;
    let length_px = polyline_length(path);
    let off = path
        .iter()
        .filter(|q| {
            let (x, y) = (q.x.round(), q.y.round());
            let inside = x >= 0.0 && y >= 0.0 && x < frame.width as f64 && y < frame.height as f64;
            !(inside && frame.hair[y as usize * frame.width + x as usize])
        })
        .count();
    // the summaries of the twelve shares: off the target's way (headings 2 and 3), of it
    // where the hair already matches (difference 0), and where the difference is large (2)
    let share = |heading: usize, difference: usize| shares[heading * 3 + difference];
    let wrong: f64 = (0..3).map(|d| share(2, d) + share(3, d)).sum();
    let damage = share(2, 0) + share(3, 0);
    let high: f64 = (0..4).map(|a| share(a, 2)).sum();
    let stroke_own = [
        turned,
        vacated,
        cover / frame.scored_px.max(1.0),
        lack / frame.scored_px.max(1.0),
        diff / swept,
        head_target / swept,
        head_current / swept,
        length_px,
        off as f64 / path.len().max(1) as f64,
        repeat / swept,
        fix / swept,
        damage / swept,
        wrong / swept,
        high / swept,
    ];
    let by_bin = shares.iter().map(|s| s / swept);
    let x: Vec<f64> = (stroke_own.into_iter().chain(by_bin))
        .chain([tail / swept, tail_wrong / swept])
        .collect();
    x.try_into().expect("one value per feature")
}

/// Trees, summed: a score whose order is the predicted order of the candidates' change of the
/// ground-truth difference (lower is better). LambdaRank trees (the committed ranker's) score
/// the order alone; regression trees predict the change itself.
#[derive(Clone, Debug, serde::Deserialize)]
pub struct Ranker {
    pub features: Vec<String>,
    /// The prediction before any tree.
    pub base: f64,
    /// The thresholds compare the features as they are (LightGBM's trees); when false (absent,
    /// as in the earlier files), rounded to single precision as scikit-learn fitted its trees.
    #[serde(default)]
    pub full_precision: bool,
    pub trees: Vec<Tree>,
}

/// One tree, nodes by index from the root (0): an inner node sends a sample left when its
/// feature is at most the threshold; a leaf (`feature` < 0) holds its value.
#[derive(Clone, Debug, serde::Deserialize)]
pub struct Tree {
    pub feature: Vec<i32>,
    pub threshold: Vec<f64>,
    pub left: Vec<u32>,
    pub right: Vec<u32>,
    pub value: Vec<f64>,
}

impl Tree {
    fn value_at(&self, x: &Features, full_precision: bool) -> f64 {
        let mut n = 0usize;
        while self.feature[n] >= 0 {
            let v = x[self.feature[n] as usize];
            let v = if full_precision { v } else { v as f32 as f64 };
            n = if v <= self.threshold[n] {
                self.left[n]
            } else {
                self.right[n]
            } as usize;
        }
        self.value[n]
    }
}

/// How a candidate with `features` is judged (lower is better): by `ranker` when given, else by
/// the effect model's predicted change of the perceived score (the first two features).
pub fn judged(ranker: Option<&Ranker>, features: &Features) -> f64 {
    match ranker {
        Some(ranker) => ranker.predict(features),
        None => features[0] + features[1],
    }
}

impl Ranker {
    pub fn predict(&self, x: &Features) -> f64 {
        self.trees
            .iter()
            .fold(self.base, |sum, t| sum + t.value_at(x, self.full_precision))
    }

    /// The committed ranker, `model/stroke_ranker.json`.
    pub fn committed() -> &'static Ranker {
        static RANKER: OnceLock<Ranker> = OnceLock::new();
        RANKER.get_or_init(|| {
            let r: Ranker = serde_json::from_str(include_str!("../model/stroke_ranker.json"))
                .expect("model/stroke_ranker.json is checked by this crate's tests");
            r
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Deserialize)]
    struct Check {
        x: Vec<f64>,
        y: f64,
    }

    /// The committed trees give what the training library gave on the held-out rows the training
    /// script stored beside them, and read the features in this module's order.
    #[test]
    fn the_committed_ranker_predicts_what_it_was_fitted_to_predict() {
        let text = include_str!("../model/stroke_ranker.json");
        let json: serde_json::Value = serde_json::from_str(text).unwrap();
        let ranker = Ranker::committed();
        assert_eq!(ranker.features, FEATURES);
        let checks: Vec<Check> = serde_json::from_value(json["check"].clone()).unwrap();
        assert!(checks.len() >= 10);
        for c in &checks {
            let x: Features = c.x.clone().try_into().unwrap();
            let got = ranker.predict(&x);
            assert!(
                (got - c.y).abs() < 1e-9,
                "{got} vs the training library's {}",
                c.y
            );
        }
        // the trees are consistent: one entry per node in every list, and every inner node's
        // children come after it (so a walk from the root ends at a leaf)
        assert!(!ranker.trees.is_empty());
        for t in &ranker.trees {
            let n = t.feature.len();
            assert!(n > 0);
            assert_eq!(
                [
                    t.threshold.len(),
                    t.left.len(),
                    t.right.len(),
                    t.value.len()
                ],
                [n; 4]
            );
            for (i, &f) in t.feature.iter().enumerate() {
                if f >= 0 {
                    assert!((f as usize) < FEATURES.len());
                    let (l, r) = (t.left[i] as usize, t.right[i] as usize);
                    assert!(i < l && l < n && i < r && r < n);
                }
            }
        }
    }
}
