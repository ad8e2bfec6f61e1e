//! Hair segmenters: `sim` (the simulator's ground truth) and `color` (for photos: colour-space
//! thresholds, morphology, optionally refined with OpenCV GrabCut when built with the `grabcut`
//! feature).
//!
//! The runner erodes whatever mask a segmenter returns (paper eq. 2, `Mask::erode`); segmenters
//! here return the mask before erosion.

mod color;
#[cfg(feature = "grabcut")]
mod grabcut;
mod morphology;

pub use color::{segment_color, ColorOptions, ColorSegmenter};
pub use morphology::{close, dilate, keep_largest_component, open};

use hairloop_api::{
    parse_options, Factory, Mask, Observation, OptionDoc, Plugin, PluginInfo, Segmenter,
    StageError, StageKind,
};
use serde::Deserialize;
use std::sync::Arc;

/// Segmenter `sim`'s options.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimOptions {
    /// Side of a square closing applied to the ground-truth mask; 1 = the raw mask. Default 9:
    /// the raw mask has gaps between strands that the paper's region segmenter would not, and
    /// the 15 × 15 erosion then leaves too little hair to score.
    pub close: u32,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions { close: 9 }
    }
}

impl SimOptions {
    pub fn check(&self) -> Result<(), StageError> {
        if self.close == 0 || self.close.is_multiple_of(2) || self.close > 63 {
            return Err(StageError::option(
                "close",
                format!("must be an odd size between 1 and 63 (got {})", self.close),
            ));
        }
        Ok(())
    }
}

/// Returns the simulator's ground-truth hair mask, optionally closed: the renderer leaves gaps
/// between strands that a region segmenter (the paper's) would not, and without the closing
/// the erosion of eq. 2 removes most of the fringe.
#[derive(Debug)]
pub struct SimSegmenter {
    pub close: usize,
}

impl Segmenter for SimSegmenter {
    fn segment(&mut self, observation: &Observation) -> Result<Mask, StageError> {
        let truth = observation.ground_truth.as_ref().ok_or_else(|| {
            StageError::input(
                "segmenter `sim` needs the simulator's ground truth, and this observation has \
                 none: use world `sim`, or segmenter `color` for photos and camera frames",
            )
        })?;
        if !truth.hair_mask.same_size(&observation.rgb) {
            return Err(StageError::input(format!(
                "segmenter `sim`: ground-truth mask is {}x{} but the image is {}x{}",
                truth.hair_mask.width(),
                truth.hair_mask.height(),
                observation.rgb.width(),
                observation.rgb.height()
            )));
        }
        Ok(if self.close > 1 {
            close(&truth.hair_mask, self.close)
        } else {
            truth.hair_mask.clone()
        })
    }
}

/// The plugins of this crate: segmenters `sim` and `color`.
pub fn plugins() -> Vec<Plugin> {
    let mut color = Plugin::new(
        PluginInfo {
            name: "color".into(),
            kind: StageKind::Segmenter,
            description: "HSV colour thresholds plus morphology, optional GrabCut refinement"
                .into(),
            version: env!("CARGO_PKG_VERSION").into(),
            options: color_option_docs(),
        },
        Factory::Segmenter,
        |o: ColorOptions, _| {
            o.check()?;
            Ok(Box::new(ColorSegmenter::new(o)) as Box<dyn Segmenter>)
        },
    );
    // validation (`hairloop check`) includes the range checks, not only parsing
    color.validate = Arc::new(|table| parse_options::<ColorOptions>(table)?.check());
    let mut plugins = vec![
        Plugin::new(
            PluginInfo {
                name: "sim".into(),
                kind: StageKind::Segmenter,
                description: "the simulator's ground-truth hair mask (needs world `sim`)".into(),
                version: env!("CARGO_PKG_VERSION").into(),
                options: vec![OptionDoc::new(
                    "close",
                    &SimOptions::default().close.to_string(),
                    "side of a square closing of the ground-truth mask (odd); fills the gaps \
                     the renderer leaves between strands, as a region segmenter would; 1 = none",
                )],
            },
            Factory::Segmenter,
            |o: SimOptions, _| {
                o.check()?;
                Ok(Box::new(SimSegmenter {
                    close: o.close as usize,
                }) as Box<dyn Segmenter>)
            },
        ),
        color,
    ];
    plugins[0].validate = Arc::new(|table| parse_options::<SimOptions>(table)?.check());
    plugins
}

fn color_option_docs() -> Vec<OptionDoc> {
    let d = ColorOptions::default();
    vec![
        OptionDoc::new(
            "hue_min",
            &d.hue_min.to_string(),
            "lowest hue, degrees in [0, 360]",
        ),
        OptionDoc::new(
            "hue_max",
            &d.hue_max.to_string(),
            "highest hue, degrees in [0, 360]; hue_min > hue_max wraps through red (0)",
        ),
        OptionDoc::new(
            "sat_min",
            &d.sat_min.to_string(),
            "lowest HSV saturation, [0, 1]",
        ),
        OptionDoc::new(
            "sat_max",
            &d.sat_max.to_string(),
            "highest HSV saturation, [0, 1]",
        ),
        OptionDoc::new(
            "val_min",
            &d.val_min.to_string(),
            "lowest HSV value, [0, 1]",
        ),
        OptionDoc::new(
            "val_max",
            &d.val_max.to_string(),
            "highest HSV value, [0, 1] (hair is usually the dark part of a photo)",
        ),
        OptionDoc::new(
            "open",
            &d.open.to_string(),
            "square opening size in px (removes specks); 0 or 1 = none",
        ),
        OptionDoc::new(
            "close",
            &d.close.to_string(),
            "square closing size in px (fills gaps between strands); 0 or 1 = none",
        ),
        OptionDoc::new(
            "keep_largest",
            &d.keep_largest.to_string(),
            "keep only the largest 8-connected region",
        ),
        OptionDoc::new(
            "grabcut_iterations",
            &d.grabcut_iterations.to_string(),
            "OpenCV GrabCut refinement iterations seeded by the threshold mask; 0 = off \
             (needs the `grabcut` build feature)",
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use hairloop_api::{Grid, GroundTruth, Intrinsics, OrientationField, RootHint};

    fn observation(truth: Option<Mask>) -> Observation {
        Observation {
            rgb: Grid::new(8, 6, [0, 0, 0]),
            depth: Grid::new(8, 6, 0.4),
            intrinsics: Intrinsics {
                fx: 10.0,
                fy: 10.0,
                cx: 4.0,
                cy: 3.0,
                width: 8,
                height: 6,
            },
            landmarks: None,
            ground_truth: truth.map(|m| GroundTruth {
                hair_mask: m,
                orientation: OrientationField::empty(8, 6, true),
                target: None,
            }),
            root_hint: RootHint::Up,
        }
    }

    #[test]
    fn sim_returns_the_ground_truth_mask() {
        let mask = Grid::from_fn(8, 6, |x, y| x > y);
        let got = SimSegmenter { close: 1 }
            .segment(&observation(Some(mask.clone())))
            .unwrap();
        assert_eq!(got, mask);
    }

    #[test]
    fn sim_closing_fills_the_gaps_between_strands() {
        // one-pixel strands with one-pixel gaps, as the renderer leaves them
        let mask = Grid::from_fn(8, 6, |x, _| x % 2 == 0);
        let got = SimSegmenter { close: 3 }
            .segment(&observation(Some(mask.clone())))
            .unwrap();
        for x in 1..6 {
            assert!(*got.get(x, 3), "gap at x = {x} not filled");
        }
        let bad: toml::Table = toml::from_str("close = 4").unwrap();
        match (plugins()[0].validate)(&bad) {
            Err(StageError::Options { key, .. }) => assert_eq!(key, "close"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn sim_without_ground_truth_names_the_fix() {
        match (SimSegmenter { close: 1 }).segment(&observation(None)) {
            Err(StageError::Input(m)) => {
                assert!(m.contains("world `sim`") && m.contains("`color`"), "{m}")
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn plugins_build_and_reject_bad_options() {
        let plugins = plugins();
        let names: Vec<_> = plugins.iter().map(|p| p.info.name.as_str()).collect();
        assert_eq!(names, ["sim", "color"]);
        let color = &plugins[1];
        let bad: toml::Table = toml::from_str("val_max = 2.0").unwrap();
        match (color.validate)(&bad) {
            Err(StageError::Options { key, .. }) => assert_eq!(key, "val_max"),
            other => panic!("{other:?}"),
        }
        let Factory::Segmenter(make) = &color.factory else {
            panic!("color is a segmenter")
        };
        assert!(make(&bad, &hairloop_api::StageContext::detached(0)).is_err());
        let swapped: toml::Table = toml::from_str("sat_min = 0.8\nsat_max = 0.2").unwrap();
        match (color.validate)(&swapped) {
            Err(StageError::Options { key, .. }) => assert_eq!(key, "sat_min"),
            other => panic!("{other:?}"),
        }
        let unknown: toml::Table = toml::from_str("value_max = 0.3").unwrap();
        assert!(matches!(
            (color.validate)(&unknown),
            Err(StageError::Options { .. })
        ));
    }
}
