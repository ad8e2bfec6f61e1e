//! Refines an eye-based similarity by matching the face itself: Gauss–Newton on the four
//! parameters of a similarity (x' = [a −b; b a] x + t), minimising the difference between
//! the target's face and the current image warped onto it, with both normalised to zero mean
//! and unit variance over the face (so lighting may differ), coarse (blurred) then fine.
//!
//! Only the face below the brows is matched — the part that does not change when the hair
//! does. Eye centres from a cascade are good to a few pixels, so their similarity's scale
//! and angle are off by several per cent and degrees; the face's whole texture fixes them.

use hairloop_api::nalgebra::{Matrix4, Point2, Vector2, Vector4};
use hairloop_api::{Grid, RgbImage, Similarity};

/// Grey levels of an image, blurred by a Gaussian of `sigma` px.
fn gray_blurred(rgb: &RgbImage, sigma: f64) -> Grid<f32> {
    let g = rgb.map(|p| 0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32);
    let r = (3.0 * sigma).ceil() as i64;
    let k: Vec<f32> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32)
        .collect();
    let sum: f32 = k.iter().sum();
    let (w, h) = (g.width() as i64, g.height() as i64);
    let pass = |src: &Grid<f32>, dx: i64, dy: i64| {
        Grid::from_fn(w as usize, h as usize, |x, y| {
            let mut acc = 0.0;
            for (j, kv) in k.iter().enumerate() {
                let o = j as i64 - r;
                let sx = (x as i64 + o * dx).clamp(0, w - 1) as usize;
                let sy = (y as i64 + o * dy).clamp(0, h - 1) as usize;
                acc += kv * src[(sx, sy)];
            }
            acc / sum
        })
    };
    pass(&pass(&g, 1, 0), 0, 1)
}

/// The blur levels the refinement matches at, coarse then fine (px).
const SIGMAS: [f64; 2] = [3.0, 1.5];

/// An image's grey levels at each of [`SIGMAS`]: what the refinement reads of a frame, made once
/// per frame (the aligner keeps the target's, which does not change between iterations).
#[derive(Debug)]
pub struct Blurred([Grid<f32>; 2]);

impl Blurred {
    pub fn of(rgb: &RgbImage) -> Blurred {
        Blurred(SIGMAS.map(|sigma| gray_blurred(rgb, sigma)))
    }
}

/// The similarity's parameters (a, b, tx, ty).
fn params(s: &Similarity) -> Vector4<f64> {
    let (scale, angle) = (s.scaling(), s.isometry.rotation.angle());
    let t = s.isometry.translation.vector;
    Vector4::new(scale * angle.cos(), scale * angle.sin(), t.x, t.y)
}

fn similarity(p: &Vector4<f64>) -> Similarity {
    let scale = (p[0] * p[0] + p[1] * p[1]).sqrt();
    Similarity::new(Vector2::new(p[2], p[3]), p[1].atan2(p[0]), scale)
}

/// `start` (target pixels → current pixels) refined on the face box `face` of the target
/// (x, y, w, h); `None` when the match does not hold (too little of the face in view, or no
/// better than `start`).
pub fn refine(
    target: &Blurred,
    current: &Blurred,
    face: [i32; 4],
    start: &Similarity,
) -> Option<Similarity> {
    let (tw, th) = (target.0[0].width() as f64, target.0[0].height() as f64);
    let [fx, fy, fw, fh] = face.map(|v| v as f64);
    // below the brows: the lower 70 % of the box, its outer tenth on each side left out
    let (x0, y0) = ((fx + fw * 0.1).round(), (fy + fh * 0.3).round());
    let region: Vec<(f64, f64)> = (0..(fh * 0.7) as usize)
        .flat_map(|j| (0..(fw * 0.8) as usize).map(move |i| (x0 + i as f64, y0 + j as f64)))
        .filter(|&(x, y)| x >= 0.0 && y >= 0.0 && x < tw && y < th)
        .collect();
    if region.len() < 400 {
        return None;
    }
    let mut p = params(start);
    let mut best_cost = f64::INFINITY;
    for (level, (t_img, c_img)) in target.0.iter().zip(&current.0).enumerate() {
        let grad = |g: &Grid<f32>, x: f64, y: f64| -> Option<(f64, f64)> {
            Some((
                (g.bilinear(x + 1.0, y)? - g.bilinear(x - 1.0, y)?) as f64 / 2.0,
                (g.bilinear(x, y + 1.0)? - g.bilinear(x, y - 1.0)?) as f64 / 2.0,
            ))
        };
        let t_vals: Vec<f64> = region
            .iter()
            .map(|&(x, y)| t_img[(x as usize, y as usize)] as f64)
            .collect();
        let (t_mean, t_std) = mean_std(&t_vals);
        for _ in 0..30 {
            let s = similarity(&p);
            let mut samples = Vec::with_capacity(region.len());
            for (k, &(x, y)) in region.iter().enumerate() {
                let q = s.transform_point(&Point2::new(x, y));
                if let (Some(v), Some(g)) = (c_img.bilinear(q.x, q.y), grad(c_img, q.x, q.y)) {
                    samples.push((k, x, y, v as f64, g));
                }
            }
            if samples.len() < region.len() * 3 / 4 {
                return None; // the face leaves the current image
            }
            let vals: Vec<f64> = samples.iter().map(|s| s.3).collect();
            let (c_mean, c_std) = mean_std(&vals);
            let (mut h, mut g, mut cost) = (Matrix4::zeros(), Vector4::zeros(), 0.0);
            for &(k, x, y, v, (gx, gy)) in &samples {
                let e = (v - c_mean) / c_std - (t_vals[k] - t_mean) / t_std;
                // d(x')/d(a, b, tx, ty) = [[x, −y, 1, 0], [y, x, 0, 1]]
                let j = Vector4::new(gx * x + gy * y, -gx * y + gy * x, gx, gy) / c_std;
                h += j * j.transpose();
                g += j * e;
                cost += e * e;
            }
            cost /= samples.len() as f64;
            let step = h.try_inverse()? * g;
            p -= step;
            if level == SIGMAS.len() - 1 {
                best_cost = best_cost.min(cost);
            }
            if step[2].abs() < 1e-3
                && step[3].abs() < 1e-3
                && step[0].abs() < 1e-6
                && step[1].abs() < 1e-6
            {
                break;
            }
        }
    }
    let refined = similarity(&p);
    // a match that wandered far from the eyes is not trusted
    let moved = (refined.transform_point(&Point2::new(fx + fw / 2.0, fy + fh / 2.0))
        - start.transform_point(&Point2::new(fx + fw / 2.0, fy + fh / 2.0)))
    .norm();
    let turned = (refined.isometry.rotation.angle() - start.isometry.rotation.angle()).abs();
    let rescaled = (refined.scaling() / start.scaling()).ln().abs();
    (best_cost.is_finite() && moved < 0.15 * fw && turned < 0.15 && rescaled < 0.2)
        .then_some(refined)
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt().max(1e-6))
}
