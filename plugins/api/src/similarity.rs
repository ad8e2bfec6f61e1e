//! Similarities fitted to point pairs (the aligners' eq. 1): what `landmarks` and
//! `onnx-landmarks` share.

use crate::{Similarity, Vec2};
use nalgebra::{Matrix2, Point2, Vector2};

/// Least-squares similarity `T` minimising Σ |T(src_i) − dst_i|² (Umeyama 1991, in 2D).
///
/// `None` when fewer than two pairs are given or the source points all coincide.
pub fn fit_similarity(pairs: &[(Vec2, Vec2)]) -> Option<Similarity> {
    if pairs.len() < 2 {
        return None;
    }
    let n = pairs.len() as f64;
    let mean_src = pairs.iter().map(|p| p.0).sum::<Vec2>() / n;
    let mean_dst = pairs.iter().map(|p| p.1).sum::<Vec2>() / n;
    let mut cov = Matrix2::zeros();
    let mut var_src = 0.0;
    for (s, d) in pairs {
        let (a, b) = (s - mean_src, d - mean_dst);
        cov += b * a.transpose();
        var_src += a.norm_squared();
    }
    cov /= n;
    var_src /= n;
    if var_src < 1e-12 {
        return None;
    }
    // In 2D the optimal rotation has a closed form: with the covariance written as
    // [[a, b], [c, d]], the angle is atan2(c − b, a + d) and the scale follows from it.
    let angle = (cov[(1, 0)] - cov[(0, 1)]).atan2(cov[(0, 0)] + cov[(1, 1)]);
    let (sin, cos) = angle.sin_cos();
    let trace_rc = cos * (cov[(0, 0)] + cov[(1, 1)]) + sin * (cov[(1, 0)] - cov[(0, 1)]);
    let scale = trace_rc / var_src;
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    let rotation = Matrix2::new(cos, -sin, sin, cos);
    let translation: Vector2<f64> = mean_dst - scale * rotation * mean_src;
    Some(Similarity::new(translation, angle, scale))
}

/// RMS distance between `T(src)` and `dst` over the pairs.
pub fn rms_residual(t: &Similarity, pairs: &[(Vec2, Vec2)]) -> f64 {
    if pairs.is_empty() {
        return 0.0;
    }
    let sum: f64 = pairs
        .iter()
        .map(|(s, d)| (t.transform_point(&Point2::from(*s)).coords - d).norm_squared())
        .sum();
    (sum / pairs.len() as f64).sqrt()
}
