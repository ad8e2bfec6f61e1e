//! 2D FFT correlation of one image with many small kernels.
//!
//! Two real kernels share one complex FFT (one in the real part, one in the imaginary part):
//! correlating a real image with `k1 + i·k2` gives `r1 + i·r2`, so each inverse transform
//! yields two filtered images.

use crate::bank::Kernel;
use rustfft::num_complex::Complex32;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// Smallest n' ≥ n of the form 2^a 3^b 5^c (fast sizes for the FFT).
pub fn smooth_size(n: usize) -> usize {
    let mut m = n.max(1);
    loop {
        let mut r = m;
        for f in [2, 3, 5] {
            while r.is_multiple_of(f) {
                r /= f;
            }
        }
        if r == 1 {
            return m;
        }
        m += 1;
    }
}

/// Forward and inverse 2D transforms of a `width × height` complex grid. The spectrum is kept
/// transposed (`height` entries per frequency column), which saves a transpose each way.
pub struct Fft2 {
    pub width: usize,
    pub height: usize,
    row_fwd: Arc<dyn Fft<f32>>,
    row_inv: Arc<dyn Fft<f32>>,
    col_fwd: Arc<dyn Fft<f32>>,
    col_inv: Arc<dyn Fft<f32>>,
}

impl Fft2 {
    pub fn new(width: usize, height: usize) -> Self {
        let mut planner = FftPlanner::new();
        Fft2 {
            width,
            height,
            row_fwd: planner.plan_fft_forward(width),
            row_inv: planner.plan_fft_inverse(width),
            col_fwd: planner.plan_fft_forward(height),
            col_inv: planner.plan_fft_inverse(height),
        }
    }

    fn scratch_len(&self) -> usize {
        [&self.row_fwd, &self.row_inv, &self.col_fwd, &self.col_inv]
            .iter()
            .map(|f| f.get_inplace_scratch_len())
            .max()
            .unwrap_or(0)
    }

    /// Row-major `data` (height rows of width) → transposed spectrum in `out`.
    pub fn forward(&self, data: &mut [Complex32], out: &mut [Complex32], scratch: &mut Work) {
        scratch.ensure(self.scratch_len());
        self.row_fwd.process_with_scratch(data, &mut scratch.fft);
        transpose(data, out, self.width, self.height);
        self.col_fwd.process_with_scratch(out, &mut scratch.fft);
    }

    /// As [`Fft2::forward`] when only `rows` of `data` may be non-zero (the FFT of a zero row
    /// is zero, so the others are skipped): a small kernel's spectrum at half the cost.
    pub fn forward_sparse(
        &self,
        data: &mut [Complex32],
        rows: &[usize],
        out: &mut [Complex32],
        scratch: &mut Work,
    ) {
        scratch.ensure(self.scratch_len());
        for &y in rows {
            let row = &mut data[y * self.width..(y + 1) * self.width];
            self.row_fwd.process_with_scratch(row, &mut scratch.fft);
        }
        transpose(data, out, self.width, self.height);
        self.col_fwd.process_with_scratch(out, &mut scratch.fft);
    }

    /// Transposed spectrum (consumed) → row-major data in `out`, not normalised (× width·height).
    pub fn inverse(&self, spectrum: &mut [Complex32], out: &mut [Complex32], scratch: &mut Work) {
        scratch.ensure(self.scratch_len());
        self.col_inv
            .process_with_scratch(spectrum, &mut scratch.fft);
        transpose(spectrum, out, self.height, self.width);
        self.row_inv.process_with_scratch(out, &mut scratch.fft);
    }
}

/// Reusable scratch memory of one worker.
#[derive(Default)]
pub struct Work {
    fft: Vec<Complex32>,
}

impl Work {
    fn ensure(&mut self, n: usize) {
        if self.fft.len() < n {
            self.fft.resize(n, Complex32::new(0.0, 0.0));
        }
    }
}

/// `src` is `rows × cols` row-major; `dst` becomes `cols × rows`. Blocked for the cache.
fn transpose(src: &[Complex32], dst: &mut [Complex32], cols: usize, rows: usize) {
    const B: usize = 32;
    for r0 in (0..rows).step_by(B) {
        for c0 in (0..cols).step_by(B) {
            for r in r0..(r0 + B).min(rows) {
                for c in c0..(c0 + B).min(cols) {
                    dst[c * rows + r] = src[r * cols + c];
                }
            }
        }
    }
}

/// The transposed spectrum of `k1 + i·k2` laid out for correlation: the value for offset
/// (dx, dy) sits at index (−dx, −dy) modulo the grid, so that a convolution correlates.
pub fn kernel_pair_spectrum(
    fft: &Fft2,
    k1: &Kernel,
    k2: Option<&Kernel>,
    work: &mut Work,
) -> Vec<Complex32> {
    let (w, h) = (fft.width, fft.height);
    let mut data = vec![Complex32::new(0.0, 0.0); w * h];
    let r = k1.radius() as i64;
    for dy in -r..=r {
        for dx in -r..=r {
            let t = ((dy + r) as usize) * k1.size + (dx + r) as usize;
            let x = (-dx).rem_euclid(w as i64) as usize;
            let y = (-dy).rem_euclid(h as i64) as usize;
            data[y * w + x] =
                Complex32::new(k1.values[t] as f32, k2.map_or(0.0, |k| k.values[t] as f32));
        }
    }
    let mut rows: Vec<usize> = (-r..=r)
        .map(|dy| (-dy).rem_euclid(h as i64) as usize)
        .collect();
    rows.sort_unstable();
    rows.dedup();
    let mut out = vec![Complex32::new(0.0, 0.0); w * h];
    fft.forward_sparse(&mut data, &rows, &mut out, work);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smooth_sizes() {
        assert_eq!(smooth_size(1), 1);
        assert_eq!(smooth_size(7), 8);
        assert_eq!(smooth_size(528), 540);
        assert_eq!(smooth_size(512), 512);
    }

    #[test]
    fn correlation_by_fft_matches_direct_sums() {
        let (w, h) = (24usize, 18usize);
        let img: Vec<f32> = (0..w * h).map(|i| ((i * 37 % 11) as f32) / 11.0).collect();
        let k1 = Kernel {
            size: 3,
            values: vec![0.0, 1.0, 0.0, 2.0, -1.0, 0.5, 0.0, 0.0, 3.0],
        };
        let k2 = Kernel {
            size: 3,
            values: vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -2.0],
        };
        let fft = Fft2::new(w, h);
        let mut work = Work::default();
        let spec_k = kernel_pair_spectrum(&fft, &k1, Some(&k2), &mut work);
        let mut data: Vec<Complex32> = img.iter().map(|&v| Complex32::new(v, 0.0)).collect();
        let mut spec = vec![Complex32::new(0.0, 0.0); w * h];
        fft.forward(&mut data, &mut spec, &mut work);
        for (s, k) in spec.iter_mut().zip(&spec_k) {
            *s *= k;
        }
        let mut out = vec![Complex32::new(0.0, 0.0); w * h];
        fft.inverse(&mut spec, &mut out, &mut work);
        let norm = (w * h) as f32;
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                let (mut d1, mut d2) = (0.0, 0.0);
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let t = ((dy + 1) * 3 + dx + 1) as usize;
                        let v = img[(y as i64 + dy) as usize * w + (x as i64 + dx) as usize];
                        d1 += k1.values[t] as f32 * v;
                        d2 += k2.values[t] as f32 * v;
                    }
                }
                let got = out[y * w + x] / norm;
                assert!((got.re - d1).abs() < 1e-4 && (got.im - d2).abs() < 1e-4);
            }
        }
    }
}
