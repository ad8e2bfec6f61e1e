//! Hair segmenters of masks that are given, not computed: `sim` (the simulator's ground truth)
//! and `supplied` (the frame's own mask.png). The segmenters that compute a mask from a photo,
//! `color` and `face-grabcut`, are in `hairloop-opencv`.
//!
//! The runner erodes whatever mask a segmenter returns (paper eq. 2, `Mask::erode`); segmenters
//! here return the mask before erosion.

pub use hairloop_api::morphology::{close, dilate, keep_largest_component, open};

use hairloop_api::options::odd;
use hairloop_api::{
    Factory, Mask, Observation, Plugin, PluginInfo, Segmenter, StageError, StageKind,
};

hairloop_api::options! {
    /// Segmenter `sim`'s options.
    pub struct SimOptions {
        /// side of a square closing of the ground-truth mask; fills the gaps the renderer leaves between strands, as a region segmenter would (without it the 15 × 15 erosion leaves too little hair to score); 1 = the raw mask
        close: u32 = 9, odd(1, 63);
    }
}

/// Where a mask that is given, not computed, comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GivenMask {
    /// The simulator's ground truth (segmenter `sim`).
    Truth,
    /// The frame's own `mask.png` (segmenter `supplied`).
    Supplied,
}

/// Returns a given hair mask — the simulator's truth or the frame's own — optionally closed:
/// the renderer leaves gaps between strands that a region segmenter (the paper's) would not,
/// and without the closing the erosion of eq. 2 removes most of the fringe.
#[derive(Debug)]
pub struct SimSegmenter {
    pub close: usize,
    pub from: GivenMask,
}

impl Segmenter for SimSegmenter {
    fn segment(&mut self, observation: &Observation) -> Result<Mask, StageError> {
        let (mask, name) = match self.from {
            GivenMask::Truth => (
                observation.ground_truth.as_ref().map(|t| &t.hair_mask),
                "segmenter `sim` needs the simulator's ground truth, and this observation has \
                 none: use world `sim`, or segmenter `color` for photos and camera frames",
            ),
            GivenMask::Supplied => (
                observation.supplied_mask.as_ref(),
                "segmenter `supplied` needs a hair mask with each frame (mask.png in the frame \
                 folder), and this observation has none: use segmenter `color`",
            ),
        };
        let mask = mask.ok_or_else(|| StageError::input(name))?;
        if !mask.same_size(&observation.rgb) {
            return Err(StageError::input(format!(
                "segmenter `{}`: the given mask is {}x{} but the image is {}x{}",
                if self.from == GivenMask::Truth {
                    "sim"
                } else {
                    "supplied"
                },
                mask.width(),
                mask.height(),
                observation.rgb.width(),
                observation.rgb.height()
            )));
        }
        Ok(if self.close > 1 {
            close(mask, self.close)
        } else {
            mask.clone()
        })
    }
}

/// The plugins of this crate: segmenters `sim` and `supplied`.
pub fn plugins() -> Vec<Plugin> {
    let version = env!("CARGO_PKG_VERSION");
    vec![
        Plugin::new(
            PluginInfo::new(
                "sim",
                StageKind::Segmenter,
                "the simulator's ground-truth hair mask (needs world `sim`)",
                version,
            ),
            Factory::Segmenter,
            |o: SimOptions, _| {
                Ok(Box::new(SimSegmenter {
                    close: o.close as usize,
                    from: GivenMask::Truth,
                }) as Box<dyn Segmenter>)
            },
        ),
        Plugin::new(
            PluginInfo::new(
                "supplied",
                StageKind::Segmenter,
                "the hair mask that came with the frame (mask.png, e.g. a capture script's own \
                 segmentation)",
                version,
            ),
            Factory::Segmenter,
            |o: SimOptions, _| {
                Ok(Box::new(SimSegmenter {
                    close: o.close as usize,
                    from: GivenMask::Supplied,
                }) as Box<dyn Segmenter>)
            },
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
            supplied_mask: None,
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
        let got = SimSegmenter {
            close: 1,
            from: GivenMask::Truth,
        }
        .segment(&observation(Some(mask.clone())))
        .unwrap();
        assert_eq!(got, mask);
    }

    #[test]
    fn sim_closing_fills_the_gaps_between_strands() {
        // one-pixel strands with one-pixel gaps, as the renderer leaves them
        let mask = Grid::from_fn(8, 6, |x, _| x % 2 == 0);
        let got = SimSegmenter {
            close: 3,
            from: GivenMask::Truth,
        }
        .segment(&observation(Some(mask.clone())))
        .unwrap();
        for x in 1..6 {
            assert!(got[(x, 3)], "gap at x = {x} not filled");
        }
        let bad: toml::Table = toml::from_str("close = 4").unwrap();
        match (plugins()[0].validate)(&bad) {
            Err(StageError::Options { key, .. }) => assert_eq!(key, "close"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn sim_without_ground_truth_names_the_fix() {
        match (SimSegmenter {
            close: 1,
            from: GivenMask::Truth,
        })
        .segment(&observation(None))
        {
            Err(StageError::Input(m)) => {
                assert!(m.contains("world `sim`") && m.contains("`color`"), "{m}")
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn supplied_returns_the_frames_own_mask_and_says_when_there_is_none() {
        let mask = Grid::from_fn(8, 6, |x, _| x % 2 == 0);
        let mut with_mask = observation(None);
        with_mask.supplied_mask = Some(mask.clone());
        let mut supplied = SimSegmenter {
            close: 1,
            from: GivenMask::Supplied,
        };
        assert_eq!(supplied.segment(&with_mask).unwrap(), mask);
        // the truth is not what it reads
        let e = supplied.segment(&observation(Some(mask))).unwrap_err();
        assert!(e.to_string().contains("mask.png"), "{e}");
        with_mask.supplied_mask = Some(Grid::new(3, 3, true));
        let e = supplied.segment(&with_mask).unwrap_err().to_string();
        assert!(e.contains("supplied") && e.contains("3x3"), "{e}");
    }
}
