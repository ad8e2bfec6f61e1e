//! The straightforward bank: every kernel correlated directly at every mask pixel, then the
//! argmax. Slow (N × k² per pixel); kept as the yardstick the fast path is tested against.

use crate::bank::{bank, BankParams};
use crate::reflect101;
use hairloop_api::{Grid, Mask};

/// Index of the kernel with the largest |response| at each mask pixel (first one on ties), 0 elsewhere.
pub fn argmax_bins(gray: &Grid<f32>, mask: &Mask, params: &BankParams) -> Grid<u16> {
    let kernels = bank(params);
    let (w, h) = (gray.width(), gray.height());
    let r = (params.kernel_size / 2) as i64;
    Grid::from_fn(w, h, |x, y| {
        if !mask[(x, y)] {
            return 0;
        }
        let mut best = (f64::NEG_INFINITY, 0u16);
        for (i, k) in kernels.iter().enumerate() {
            let mut sum = 0.0;
            for dy in -r..=r {
                let sy = reflect101(y as i64 + dy, h);
                for dx in -r..=r {
                    let sx = reflect101(x as i64 + dx, w);
                    let t = ((dy + r) as usize) * k.size + (dx + r) as usize;
                    sum += k.values[t] * gray[(sx, sy)] as f64;
                }
            }
            let sum = f64::abs(sum);
            if sum > best.0 {
                best = (sum, i as u16);
            }
        }
        best.1
    })
}

/// Circular distance between two bins of an `n`-bin bank.
pub fn bin_distance(a: u16, b: u16, n: usize) -> usize {
    let d = (a as i64 - b as i64).unsigned_abs() as usize % n;
    d.min(n - d)
}
