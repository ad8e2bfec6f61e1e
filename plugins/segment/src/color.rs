//! Segmenter `color`: HSV thresholds, then opening, closing and the largest region, optionally
//! refined with GrabCut.

use crate::morphology::{close, keep_largest_component, open};
use hairloop_api::{Mask, Observation, RgbImage, Segmenter, StageError};
use serde::Deserialize;

/// Options of segmenter `color`. Defaults pick dark hair (value ≤ 0.35, any hue).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ColorOptions {
    pub hue_min: f64,
    pub hue_max: f64,
    pub sat_min: f64,
    pub sat_max: f64,
    pub val_min: f64,
    pub val_max: f64,
    pub open: usize,
    pub close: usize,
    pub keep_largest: bool,
    pub grabcut_iterations: usize,
}

impl Default for ColorOptions {
    fn default() -> Self {
        ColorOptions {
            hue_min: 0.0,
            hue_max: 360.0,
            sat_min: 0.0,
            sat_max: 1.0,
            val_min: 0.0,
            val_max: 0.35,
            open: 3,
            close: 7,
            keep_largest: true,
            grabcut_iterations: 0,
        }
    }
}

impl ColorOptions {
    /// Range checks, each naming its key.
    pub fn check(&self) -> Result<(), StageError> {
        for (key, v, hi) in [
            ("hue_min", self.hue_min, 360.0),
            ("hue_max", self.hue_max, 360.0),
            ("sat_min", self.sat_min, 1.0),
            ("sat_max", self.sat_max, 1.0),
            ("val_min", self.val_min, 1.0),
            ("val_max", self.val_max, 1.0),
        ] {
            if !(0.0..=hi).contains(&v) {
                return Err(StageError::option(
                    key,
                    format!("must be in [0, {hi}], got {v}"),
                ));
            }
        }
        if self.sat_min > self.sat_max {
            return Err(StageError::option(
                "sat_min",
                format!("is above sat_max ({} > {})", self.sat_min, self.sat_max),
            ));
        }
        if self.val_min > self.val_max {
            return Err(StageError::option(
                "val_min",
                format!("is above val_max ({} > {})", self.val_min, self.val_max),
            ));
        }
        for (key, v) in [("open", self.open), ("close", self.close)] {
            if v > 101 {
                return Err(StageError::option(
                    key,
                    format!("must be at most 101 px, got {v}"),
                ));
            }
        }
        if self.grabcut_iterations > 50 {
            return Err(StageError::option(
                "grabcut_iterations",
                format!("must be at most 50, got {}", self.grabcut_iterations),
            ));
        }
        if self.grabcut_iterations > 0 && !cfg!(feature = "grabcut") {
            return Err(StageError::option(
                "grabcut_iterations",
                "GrabCut needs OpenCV, and this build of hairloop-segment was made without its \
                 `grabcut` feature; set grabcut_iterations = 0",
            ));
        }
        Ok(())
    }

    fn hue_in_range(&self, hue: f64) -> bool {
        if self.hue_min <= self.hue_max {
            (self.hue_min..=self.hue_max).contains(&hue)
        } else {
            // e.g. 330..30 wraps through red
            hue >= self.hue_min || hue <= self.hue_max
        }
    }
}

/// Hue in degrees [0, 360), saturation and value in [0, 1].
pub fn rgb_to_hsv(p: [u8; 3]) -> (f64, f64, f64) {
    let [r, g, b] = p.map(|c| c as f64 / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let delta = max - min;
    let hue = if delta == 0.0 {
        0.0
    } else if max == r {
        60.0 * ((g - b) / delta).rem_euclid(6.0)
    } else if max == g {
        60.0 * ((b - r) / delta + 2.0)
    } else {
        60.0 * ((r - g) / delta + 4.0)
    };
    let sat = if max == 0.0 { 0.0 } else { delta / max };
    (hue, sat, max)
}

/// The `color` segmentation of an image (no erosion: the runner does that).
pub fn segment_color(rgb: &RgbImage, options: &ColorOptions) -> Result<Mask, StageError> {
    options.check()?;
    if rgb.is_empty() {
        return Err(StageError::input("segmenter `color`: the image is empty"));
    }
    let mut mask = rgb.map(|&p| {
        let (h, s, v) = rgb_to_hsv(p);
        options.hue_in_range(h)
            && (options.sat_min..=options.sat_max).contains(&s)
            && (options.val_min..=options.val_max).contains(&v)
    });
    mask = open(&mask, options.open);
    mask = close(&mask, options.close);
    if options.keep_largest {
        mask = keep_largest_component(&mask);
    }
    if mask.count() == 0 {
        return Err(StageError::input(
            "segmenter `color`: no pixel passed the colour thresholds; check hue/sat/val \
             ranges against the photo",
        ));
    }
    #[cfg(feature = "grabcut")]
    if options.grabcut_iterations > 0 {
        mask = crate::grabcut::refine(rgb, &mask, options.grabcut_iterations)?;
    }
    Ok(mask)
}

/// Segmenter `color` with its options.
#[derive(Debug)]
pub struct ColorSegmenter {
    options: ColorOptions,
}

impl ColorSegmenter {
    pub fn new(options: ColorOptions) -> Self {
        ColorSegmenter { options }
    }
}

impl Segmenter for ColorSegmenter {
    fn segment(&mut self, observation: &Observation) -> Result<Mask, StageError> {
        segment_color(&observation.rgb, &self.options)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hairloop_api::Grid;

    /// Dark brown hair over a skin-coloured face on a light background, with noise specks.
    fn portrait() -> (RgbImage, Mask) {
        let truth = Mask::from_fn(64, 64, |x, y| {
            let (dx, dy) = (x as f64 - 32.0, y as f64 - 34.0);
            dx * dx + dy * dy < 26.0 * 26.0 && y < 26
        });
        let rgb = Grid::from_fn(64, 64, |x, y| {
            let (dx, dy) = (x as f64 - 32.0, y as f64 - 34.0);
            if *truth.get(x, y) {
                // strands: alternating darker and lighter brown
                if x % 3 == 0 {
                    [40, 25, 15]
                } else {
                    [70, 45, 30]
                }
            } else if dx * dx + dy * dy < 26.0 * 26.0 {
                [225, 180, 150]
            } else if (x * 7 + y * 13) % 97 == 0 {
                [20, 20, 20] // dark speck in the background
            } else {
                [230, 230, 235]
            }
        });
        (rgb, truth)
    }

    #[test]
    fn hsv_of_primaries() {
        assert_eq!(rgb_to_hsv([255, 0, 0]), (0.0, 1.0, 1.0));
        let (h, s, v) = rgb_to_hsv([0, 255, 0]);
        assert!((h - 120.0).abs() < 1e-9 && s == 1.0 && v == 1.0);
        let (h, _, _) = rgb_to_hsv([0, 0, 255]);
        assert!((h - 240.0).abs() < 1e-9);
        assert_eq!(rgb_to_hsv([0, 0, 0]), (0.0, 0.0, 0.0));
    }

    #[test]
    fn dark_hair_is_found_and_specks_are_dropped() {
        let (rgb, truth) = portrait();
        let mask = segment_color(&rgb, &ColorOptions::default()).unwrap();
        let agree = mask
            .data()
            .iter()
            .zip(truth.data())
            .filter(|(a, b)| a == b)
            .count();
        assert!(agree as f64 / mask.len() as f64 > 0.98, "{agree}");
        // no background speck survives
        for y in 0..64 {
            for x in 0..64 {
                if (x * 7 + y * 13) % 97 == 0 && !*truth.get(x, y) {
                    assert!(!*mask.get(x, y), "speck at ({x},{y})");
                }
            }
        }
    }

    #[test]
    fn hue_range_wraps_through_red() {
        let o = ColorOptions {
            hue_min: 330.0,
            hue_max: 30.0,
            ..ColorOptions::default()
        };
        assert!(o.hue_in_range(350.0) && o.hue_in_range(10.0) && !o.hue_in_range(180.0));
    }

    #[test]
    fn nothing_passing_is_a_clear_error() {
        let rgb = Grid::new(16, 16, [250, 250, 250]);
        match segment_color(&rgb, &ColorOptions::default()) {
            Err(StageError::Input(m)) => assert!(m.contains("thresholds"), "{m}"),
            other => panic!("{other:?}"),
        }
    }
}
