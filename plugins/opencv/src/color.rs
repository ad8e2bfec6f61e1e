//! Segmenter `color`: HSV thresholds, then opening, closing and the largest region, optionally
//! refined with GrabCut.

use crate::ColorOptions;
use hairloop_api::morphology::{close, keep_largest_component, open};
use hairloop_api::{Mask, Observation, RgbImage, Segmenter, StageError};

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
    if options.grabcut_iterations > 0 {
        let seeds = crate::grabcut::seeds_around(&mask);
        mask = crate::grabcut::run(rgb, seeds, options.grabcut_iterations, "segmenter `color`")?;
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

#[cfg(test)]
mod plugin_tests {
    use hairloop_api::{Factory, StageError};

    #[test]
    fn the_declarations_are_the_plugins_without_their_stages() {
        let (plugins, declared) = (crate::plugins(), crate::declarations());
        let names: Vec<_> = plugins.iter().map(|p| p.info.name.as_str()).collect();
        assert_eq!(names, ["haar", "face-grabcut", "color"]);
        for (p, d) in plugins.iter().zip(&declared) {
            assert_eq!(p.info, d.info);
            assert_eq!(p.capabilities, d.capabilities);
        }
        let ctx = hairloop_api::StageContext::detached(0);
        let Factory::Segmenter(make) = &declared[2].factory else {
            panic!("color is a segmenter")
        };
        let e = make(&toml::Table::new(), &ctx).err().unwrap().to_string();
        assert!(e.contains("OpenCV plugin library"), "{e}");
    }

    #[test]
    fn color_rejects_bad_options_declared_or_built() {
        for plugins in [crate::plugins(), crate::declarations()] {
            let color = &plugins[2];
            let bad: toml::Table = toml::from_str("val_max = 2.0").unwrap();
            match (color.validate)(&bad) {
                Err(StageError::Options { key, .. }) => assert_eq!(key, "val_max"),
                other => panic!("{other:?}"),
            }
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
        let Factory::Segmenter(make) = &crate::plugins()[2].factory else {
            panic!("color is a segmenter")
        };
        let bad: toml::Table = toml::from_str("val_max = 2.0").unwrap();
        assert!(make(&bad, &hairloop_api::StageContext::detached(0)).is_err());
    }
}
