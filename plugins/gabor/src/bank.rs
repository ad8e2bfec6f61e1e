//! The Gabor filter bank and its angular-harmonic (steerable) decomposition.
//!
//! Kernel i of an N-orientation bank has wave direction θ_i = iπ/N. Taking the DFT of the
//! bank along i gives basis kernels A_m, B_m with
//!     g_i = A_0 + 2 Σ_{m=1}^{M} (A_m cos(2π m i / N) + B_m sin(2π m i / N)),
//! exact when M reaches N/2 and, because a Gabor kernel is smooth in θ, accurate to a tiny
//! residual for a small M. The response to every kernel is then the same combination of
//! 2M + 1 basis responses, so the image is filtered 2M + 1 times instead of N times.

/// Parameters of the bank, in OpenCV's `getGaborKernel` terms (psi = 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BankParams {
    pub orientations: usize,
    /// Odd side of the square kernel.
    pub kernel_size: usize,
    pub sigma: f64,
    pub lambda: f64,
    pub gamma: f64,
}

/// A square correlation kernel: `values[(dy + r) * size + (dx + r)]` multiplies the pixel at
/// offset (dx, dy) from the output pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct Kernel {
    pub size: usize,
    pub values: Vec<f64>,
}

impl Kernel {
    pub fn radius(&self) -> usize {
        self.size / 2
    }
}

/// The kernel with wave direction `theta`, as OpenCV's `getGaborKernel(ksize, sigma, theta,
/// lambd, gamma, psi = 0)` builds it (OpenCV stores f(x, y) at row ymax − y, column xmax − x,
/// i.e. the offset (−x, −y); with psi = 0 the kernel is point-symmetric anyway).
pub fn gabor_kernel(p: &BankParams, theta: f64) -> Kernel {
    let r = (p.kernel_size / 2) as i64;
    let size = p.kernel_size;
    let sigma_x = p.sigma;
    let sigma_y = p.sigma / p.gamma;
    let ex = -0.5 / (sigma_x * sigma_x);
    let ey = -0.5 / (sigma_y * sigma_y);
    let k = 2.0 * std::f64::consts::PI / p.lambda;
    let (s, c) = theta.sin_cos();
    let mut values = vec![0.0; size * size];
    for dy in -r..=r {
        for dx in -r..=r {
            let (x, y) = (-dx as f64, -dy as f64);
            let xr = x * c + y * s;
            let yr = -x * s + y * c;
            values[((dy + r) as usize) * size + (dx + r) as usize] =
                (ex * xr * xr + ey * yr * yr).exp() * (k * xr).cos();
        }
    }
    Kernel { size, values }
}

/// Wave direction of kernel `i` (radians).
pub fn kernel_angle(i: usize, orientations: usize) -> f64 {
    i as f64 * std::f64::consts::PI / orientations as f64
}

/// How the responses to the N kernels are obtained from filtered images.
#[derive(Clone, Debug)]
pub struct Decomposition {
    /// Kernels to filter the image with.
    pub basis: Vec<Kernel>,
    /// Number of harmonics M kept (0 when the bank itself is used); the response to bank
    /// kernel i is then Σ_j [`harmonic_weights`] · basis response j.
    pub harmonics: usize,
}

impl Decomposition {
    pub fn is_direct(&self) -> bool {
        self.harmonics == 0
    }
}

/// The bank's kernels, in orientation order.
pub fn bank(p: &BankParams) -> Vec<Kernel> {
    (0..p.orientations)
        .map(|i| gabor_kernel(p, kernel_angle(i, p.orientations)))
        .collect()
}

/// Decomposes the bank, keeping the fewest harmonics whose discarded energy is at most
/// `tolerance` × the bank's energy. When that needs as many filters as the bank has kernels
/// (or `tolerance` is 0), the bank itself is returned: exact, and no more work.
pub fn decompose(p: &BankParams, tolerance: f64) -> Decomposition {
    let kernels = bank(p);
    let n = p.orientations;
    let taps = p.kernel_size * p.kernel_size;
    let direct = || Decomposition {
        basis: kernels.clone(),
        harmonics: 0,
    };
    if tolerance <= 0.0 || n < 4 {
        return direct();
    }
    let two_pi = 2.0 * std::f64::consts::PI;
    // A_m and B_m for m < N/2 (the Nyquist term, if any, is never kept), harmonic by harmonic
    // until the kept energy suffices (at 180 orientations M = 8 of 89: computing them all was
    // 7 % of a cold `hairloop orient`).
    let max_m = (n - 1) / 2;
    let harmonic = |m: usize| {
        let (mut a, mut b) = (vec![0.0; taps], vec![0.0; taps]);
        for (i, kernel) in kernels.iter().enumerate() {
            let (s, c) = (two_pi * (m * i) as f64 / n as f64).sin_cos();
            for (t, v) in kernel.values.iter().enumerate() {
                a[t] += v * c / n as f64;
                b[t] += v * s / n as f64;
            }
        }
        (a, b)
    };
    let total: f64 = kernels
        .iter()
        .flat_map(|k| k.values.iter())
        .map(|v| v * v)
        .sum::<f64>()
        / n as f64;
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let mut kept = 0.0;
    let mut harmonics = max_m;
    for m in 0..=max_m {
        let (am, bm) = harmonic(m);
        // Parseval along i: Σ_i |g_i|² = N (|A_0|² + 2 Σ_m (|A_m|² + |B_m|²)) (+ Nyquist).
        let e: f64 = am.iter().chain(&bm).map(|v| v * v).sum();
        kept += if m == 0 { e } else { 2.0 * e };
        a.push(am);
        b.push(bm);
        if total - kept <= tolerance * total {
            harmonics = m.max(1);
            break;
        }
    }
    if a.len() <= harmonics {
        // the energy was reached at m = 0: one harmonic is kept all the same
        let (am, bm) = harmonic(harmonics);
        a.push(am);
        b.push(bm);
    }
    let filters = 2 * harmonics + 1;
    if filters >= n {
        return direct();
    }
    let mut basis = vec![Kernel {
        size: p.kernel_size,
        values: a[0].clone(),
    }];
    for m in 1..=harmonics {
        basis.push(Kernel {
            size: p.kernel_size,
            values: a[m].clone(),
        });
        basis.push(Kernel {
            size: p.kernel_size,
            values: b[m].clone(),
        });
    }
    Decomposition { basis, harmonics }
}

/// The weights of the harmonic basis (A_0, A_1, B_1, …, A_M, B_M) for each of the N kernels,
/// `weights[i * (2M + 1) + j]`: 1, then 2 cos(2π m i / N), 2 sin(2π m i / N) for m = 1..M.
pub fn harmonic_weights(n: usize, harmonics: usize) -> Vec<f32> {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut weights = Vec::with_capacity(n * (2 * harmonics + 1));
    for i in 0..n {
        weights.push(1.0);
        for m in 1..=harmonics {
            let (s, c) = (two_pi * (m * i) as f64 / n as f64).sin_cos();
            weights.push((2.0 * c) as f32);
            weights.push((2.0 * s) as f32);
        }
    }
    weights
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(n: usize) -> BankParams {
        BankParams {
            orientations: n,
            kernel_size: 17,
            sigma: 1.8,
            lambda: 4.0,
            gamma: 0.75,
        }
    }

    #[test]
    fn kernel_is_symmetric_and_oriented() {
        let k = gabor_kernel(&params(8), 0.0);
        let r = k.radius();
        let at =
            |dx: i64, dy: i64| k.values[((dy + r as i64) as usize) * 17 + (dx + r as i64) as usize];
        assert!((at(0, 0) - 1.0).abs() < 1e-12);
        assert!((at(3, 2) - at(-3, -2)).abs() < 1e-12);
        // theta = 0: the wave runs along x (cos(2π·2/4) = −1 two pixels across), the envelope
        // is wider along y (sigma / gamma)
        assert!(at(2, 0) < -0.5);
        assert!(at(0, 2) > 0.5);
    }

    #[test]
    fn decomposition_reproduces_every_kernel() {
        for n in [32usize, 180] {
            let p = params(n);
            let d = decompose(&p, 1e-6);
            assert!(!d.is_direct(), "n = {n}");
            assert!(2 * d.harmonics + 1 < n);
            let f = d.basis.len();
            let weights = harmonic_weights(n, d.harmonics);
            for (i, kernel) in bank(&p).iter().enumerate() {
                let mut err = 0.0;
                let mut norm = 0.0;
                for t in 0..kernel.values.len() {
                    let approx: f64 = (0..f)
                        .map(|j| weights[i * f + j] as f64 * d.basis[j].values[t])
                        .sum();
                    err += (approx - kernel.values[t]).powi(2);
                    norm += kernel.values[t].powi(2);
                }
                assert!(err / norm < 1e-4, "n = {n}, kernel {i}: {}", err / norm);
            }
        }
    }

    #[test]
    fn zero_tolerance_or_few_orientations_use_the_bank() {
        assert!(decompose(&params(32), 0.0).is_direct());
        assert!(decompose(&params(3), 1e-6).is_direct());
        // never more filters than kernels
        for n in 4..12 {
            assert!(decompose(&params(n), 1e-6).basis.len() <= n);
        }
    }
}
