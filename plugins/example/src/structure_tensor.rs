//! Orientation extractor `structure-tensor`: an ordinary [`OrientationExtractor`].
//!
//! Method: the grey image is smoothed (Gaussian, `pre_sigma`), its gradient g taken with
//! central differences, and the structure tensor J = g gᵀ averaged with a Gaussian window
//! (`sigma`) over hair pixels. The dominant gradient direction is ½·atan2(2 Jxy, Jxx − Jyy);
//! strands run across it, so the orientation is that plus π/2, in [0, π) (undirected). The
//! confidence is the coherence ((λ1 − λ2) / (λ1 + λ2))², 0 where the image is flat and
//! outside the mask.

use hairloop_api::options::{above, within};
use hairloop_api::{
    Factory, Grid, Mask, OrientationExtractor, OrientationField, Plugin, PluginInfo, RgbImage,
    StageError, StageKind,
};
use std::f32::consts::PI;

hairloop_api::options! {
    /// Options of `structure-tensor`.
    pub struct TensorOptions {
        /// Gaussian window of the tensor, px
        sigma: f32 = 2.5, above(0.0, 50.0);
        /// Gaussian blur of the grey image before the gradient, px (0 = none)
        pre_sigma: f32 = 1.0, within(0.0, 50.0);
    }
}

/// The extractor.
#[derive(Clone, Debug)]
pub struct StructureTensor {
    pub options: TensorOptions,
}

/// A normalised 1D Gaussian kernel (radius 3σ).
fn kernel(sigma: f32) -> Vec<f32> {
    let r = (3.0 * sigma).ceil() as i64;
    let k: Vec<f32> = (-r..=r)
        .map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f32 = k.iter().sum();
    k.into_iter().map(|v| v / sum).collect()
}

/// Separable Gaussian blur of `v` (w × h) weighted by `weight`: Σ k·w·v / Σ k·w, so pixels
/// outside the weight do not bleed in. Where the weights sum to 0 the result is 0.
fn blur(v: &[f32], weight: &[f32], w: usize, h: usize, sigma: f32) -> Vec<f32> {
    if sigma <= 0.0 {
        return v.to_vec();
    }
    let k = kernel(sigma);
    let r = (k.len() / 2) as i64;
    let pass = |src: &[f32], horizontal: bool| -> Vec<f32> {
        let mut out = vec![0.0; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for (j, kv) in k.iter().enumerate() {
                    let d = j as i64 - r;
                    let (xx, yy) = if horizontal {
                        (x as i64 + d, y as i64)
                    } else {
                        (x as i64, y as i64 + d)
                    };
                    if xx >= 0 && yy >= 0 && (xx as usize) < w && (yy as usize) < h {
                        acc += kv * src[yy as usize * w + xx as usize];
                    }
                }
                out[y * w + x] = acc;
            }
        }
        out
    };
    let wv: Vec<f32> = v.iter().zip(weight).map(|(a, b)| a * b).collect();
    let num = pass(&pass(&wv, true), false);
    let den = pass(&pass(weight, true), false);
    num.iter()
        .zip(&den)
        .map(|(n, d)| if *d > 1e-6 { n / d } else { 0.0 })
        .collect()
}

impl OrientationExtractor for StructureTensor {
    fn extract(&mut self, rgb: &RgbImage, mask: &Mask) -> Result<OrientationField, StageError> {
        if !rgb.same_size(mask) {
            return Err(StageError::input(format!(
                "image {}×{} and mask {}×{} differ in size",
                rgb.width(),
                rgb.height(),
                mask.width(),
                mask.height()
            )));
        }
        let (w, h) = (rgb.width(), rgb.height());
        let ones = vec![1.0; w * h];
        let grey: Vec<f32> = rgb
            .data()
            .iter()
            .map(|p| (0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32) / 255.0)
            .collect();
        let grey = blur(&grey, &ones, w, h, self.options.pre_sigma);
        let at = |x: usize, y: usize| grey[y * w + x];
        let (mut jxx, mut jxy, mut jyy) = (vec![0.0; w * h], vec![0.0; w * h], vec![0.0; w * h]);
        for y in 0..h {
            for x in 0..w {
                let gx = (at((x + 1).min(w - 1), y) - at(x.saturating_sub(1), y)) * 0.5;
                let gy = (at(x, (y + 1).min(h - 1)) - at(x, y.saturating_sub(1))) * 0.5;
                let i = y * w + x;
                jxx[i] = gx * gx;
                jxy[i] = gx * gy;
                jyy[i] = gy * gy;
            }
        }
        let weight: Vec<f32> = mask.data().iter().map(|&m| m as u8 as f32).collect();
        let s = self.options.sigma;
        let (jxx, jxy, jyy) = (
            blur(&jxx, &weight, w, h, s),
            blur(&jxy, &weight, w, h, s),
            blur(&jyy, &weight, w, h, s),
        );
        let mut angle = vec![0.0f32; w * h];
        let mut confidence = vec![0.0f32; w * h];
        for i in 0..w * h {
            if !mask.data()[i] {
                continue;
            }
            let gradient = 0.5 * (2.0 * jxy[i]).atan2(jxx[i] - jyy[i]);
            let mut theta = gradient + PI / 2.0;
            theta = theta.rem_euclid(PI);
            if theta >= PI {
                theta = 0.0;
            }
            angle[i] = theta;
            let trace = jxx[i] + jyy[i];
            if trace > 1e-9 {
                let diff = ((jxx[i] - jyy[i]).powi(2) + 4.0 * jxy[i] * jxy[i]).sqrt();
                confidence[i] = (diff / trace).clamp(0.0, 1.0).powi(2);
            }
        }
        Ok(OrientationField {
            angle: Grid::from_vec(w, h, angle).expect("w × h"),
            confidence: Grid::from_vec(w, h, confidence).expect("w × h"),
            directed: false,
        })
    }
}

/// The registration of `structure-tensor`.
pub fn plugin() -> Plugin {
    Plugin::new(
        PluginInfo::new(
            "structure-tensor",
            StageKind::Orientation,
            "smoothed gradient structure tensor: orientation in [0, π), coherence as confidence \
             (example dynamic plugin)",
            env!("CARGO_PKG_VERSION"),
        ),
        Factory::Orientation,
        |options: TensorOptions, _ctx| {
            Ok(Box::new(StructureTensor { options }) as Box<dyn OrientationExtractor>)
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Stripes along direction θ: the extractor finds θ with high confidence.
    #[test]
    fn finds_the_direction_of_stripes() {
        for deg in [0.0f32, 30.0, 90.0, 135.0] {
            let t = deg.to_radians();
            let (n, c, s) = (48, t.cos(), t.sin());
            let rgb = Grid::from_fn(n, n, |x, y| {
                // distance across the stripes
                let d = -(x as f32) * s + y as f32 * c;
                let v = (127.0 + 120.0 * (d * 2.0 * PI / 6.0).sin()) as u8;
                [v, v, v]
            });
            let mask = Grid::new(n, n, true);
            let f = StructureTensor {
                options: TensorOptions::default(),
            }
            .extract(&rgb, &mask)
            .unwrap();
            let i = (n / 2) * n + n / 2;
            let got = f.angle.data()[i];
            let err = hairloop_api::angular_distance(got, t, false);
            assert!(err < 0.05, "{deg}°: got {}°", got.to_degrees());
            assert!(f.confidence.data()[i] > 0.8, "{}", f.confidence.data()[i]);
        }
    }

    #[test]
    fn options_are_checked_by_key() {
        let p = &plugin();
        let t: toml::Table = toml::from_str("sigma = -1.0").unwrap();
        match (p.validate)(&t) {
            Err(StageError::Options { key, .. }) => assert_eq!(key, "sigma"),
            other => panic!("{other:?}"),
        }
    }
}
