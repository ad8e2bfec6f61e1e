//! Segmenter `color`: HSV thresholds, then opening, closing and the largest region, optionally
//! refined with GrabCut.

use hairloop_api::morphology::{close, keep_largest_component, open};
use hairloop_api::options::{not_above, within};
use hairloop_api::{Mask, Observation, RgbImage, Segmenter, StageError};

hairloop_api::options! {
    /// Options of segmenter `color`. Defaults pick dark hair (value ≤ 0.35, any hue).
    pub struct ColorOptions {
        /// lowest hue, degrees
        hue_min: f64 = 0.0, within(0.0, 360.0);
        /// highest hue, degrees; hue_min > hue_max wraps through red (0)
        hue_max: f64 = 360.0, within(0.0, 360.0);
        /// lowest HSV saturation
        sat_min: f64 = 0.0, within(0.0, 1.0);
        /// highest HSV saturation
        sat_max: f64 = 1.0, within(0.0, 1.0);
        /// lowest HSV value
        val_min: f64 = 0.0, within(0.0, 1.0);
        /// highest HSV value (hair is usually the dark part of a photo)
        val_max: f64 = 0.35, within(0.0, 1.0);
        /// square opening size in px (removes specks); 0 or 1 = none
        open: usize = 3, within(0.0, 101.0);
        /// square closing size in px (fills gaps between strands); 0 or 1 = none
        close: usize = 7, within(0.0, 101.0);
        /// keep only the largest 8-connected region
        keep_largest: bool = true;
        /// OpenCV GrabCut refinement iterations seeded by the threshold mask; 0 = off (needs the `grabcut` build feature)
        grabcut_iterations: usize = 0, within(0.0, 50.0);
    }
    check_together = |o: &ColorOptions| o.check_together_rules();
}

impl ColorOptions {
    fn check_together_rules(&self) -> Result<(), StageError> {
        not_above("sat_min", self.sat_min, "sat_max", self.sat_max)?;
        not_above("val_min", self.val_min, "val_max", self.val_max)?;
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
    hairloop_api::Options::validate(options)?;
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
            if truth[(x, y)] {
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
                if (x * 7 + y * 13) % 97 == 0 && !truth[(x, y)] {
                    assert!(!mask[(x, y)], "speck at ({x},{y})");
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
