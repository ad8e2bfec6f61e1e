//! Synthetic hair images with a known orientation field, for tests and the benchmark.

use hairloop_api::{Grid, Mask, RgbImage};
use std::f64::consts::PI;

/// A drawn hair patch and the orientation its strands follow.
#[derive(Clone, Debug)]
pub struct SyntheticHair {
    pub rgb: RgbImage,
    pub mask: Mask,
    /// Undirected strand orientation in [0, π) at every pixel (the flow the strands follow).
    pub truth: Grid<f32>,
}

/// The flow: hair hanging down with a sideways sweep that varies across the image.
fn flow(x: f64, y: f64, w: f64, h: f64) -> f64 {
    PI / 2.0 + 0.6 * (2.0 * PI * x / w).sin() + 0.3 * (y / h - 0.5)
}

/// A `width × height` image: thin strands of varying brightness following [`flow`] inside an
/// elliptical hair region, over a flat skin-coloured background. Deterministic in `seed`.
pub fn synthetic_hair(width: usize, height: usize, seed: u64) -> SyntheticHair {
    let (w, h) = (width as f64, height as f64);
    let (cx, cy, rx, ry) = (0.5 * w, 0.42 * h, 0.42 * w, 0.36 * h);
    let mask = Mask::from_fn(width, height, |x, y| {
        let (dx, dy) = ((x as f64 - cx) / rx, (y as f64 - cy) / ry);
        dx * dx + dy * dy <= 1.0
    });
    let truth = Grid::from_fn(width, height, |x, y| {
        flow(x as f64, y as f64, w, h).rem_euclid(PI) as f32
    });
    let mut state = seed ^ 0x9e37_79b9_7f4a_7c15;
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let length = 0.15 * h.max(w);
    let strands = (mask.count() as f64 * 2.5 / (2.0 * length)).ceil() as usize;
    let mut shine = Grid::new(width, height, 0.0f32);
    for _ in 0..strands {
        let (mut px, mut py) = (
            cx + rx * (2.0 * next() - 1.0),
            cy + ry * (2.0 * next() - 1.0),
        );
        let brightness = 0.4 + 0.6 * next();
        // trace half a length each way from the seed
        let start = (px, py);
        for direction in [1.0, -1.0] {
            (px, py) = start;
            let mut travelled = 0.0;
            while travelled < length / 2.0 {
                let a = flow(px, py, w, h);
                px += direction * 0.5 * a.cos();
                py += direction * 0.5 * a.sin();
                travelled += 0.5;
                splat(&mut shine, px, py, brightness as f32);
            }
        }
    }
    let rgb = Grid::from_fn(width, height, |x, y| {
        if mask[(x, y)] {
            let s = shine[(x, y)];
            [
                (45.0 + 150.0 * s) as u8,
                (30.0 + 110.0 * s) as u8,
                (20.0 + 80.0 * s) as u8,
            ]
        } else {
            [225, 185, 160]
        }
    });
    SyntheticHair { rgb, mask, truth }
}

/// Max-blends a Gaussian dot (sigma 0.5 px) at a sub-pixel position.
fn splat(img: &mut Grid<f32>, x: f64, y: f64, brightness: f32) {
    let (x0, y0) = (x.round() as i64, y.round() as i64);
    for yy in y0 - 1..=y0 + 1 {
        for xx in x0 - 1..=x0 + 1 {
            if xx < 0 || yy < 0 || xx >= img.width() as i64 || yy >= img.height() as i64 {
                continue;
            }
            let d2 = (xx as f64 - x).powi(2) + (yy as f64 - y).powi(2);
            let v = brightness * (-d2 / (2.0 * 0.25)).exp() as f32;
            let cell = &mut img[(xx as usize, yy as usize)];
            *cell = cell.max(v);
        }
    }
}
