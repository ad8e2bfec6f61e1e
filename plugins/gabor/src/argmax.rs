//! Per-pixel argmax of |response| over the bank, from the filtered basis planes.
//!
//! Responses are a small matrix product (N angles × F basis weights, times F planes), halved
//! by the basis's symmetry (see [`Block`]); pixels go 16 at a time and angles 4 at a time so
//! the accumulators stay in registers, which is what makes evaluating all N orientations cheap.

/// Pixels per block (two AVX registers of f32; measured faster than 8 or 32).
const LANES: usize = 16;
/// Angles per block.
const ANGLES: usize = 4;

/// Result for one pixel.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PixelResult {
    pub bin: u16,
    pub coherence: f32,
    pub contrast: f32,
}

/// Fixed inputs of the evaluation.
pub struct Evaluator {
    pub orientations: usize,
    /// Harmonics M of the basis (A_0, A_1, B_1, …, A_M, B_M); 0 = the planes are the N
    /// responses themselves.
    pub harmonics: usize,
    cos2: Vec<f32>,
    sin2: Vec<f32>,
    /// For each block of ANGLES angles among 0..=N/2 (the last one zero-padded): the block's
    /// weights side by side, per even plane (A_0, A_1 … A_M) and per odd plane (B_1 … B_M).
    blocks: Vec<Block>,
}

/// A kernel's response is even part + odd part, R_i = E_i + O_i, and the mirrored kernel's
/// R_(N−i) = E_i − O_i (cos(2π m (N − i)/N) = cos(2π m i/N), the sine changes sign), so one
/// product over the planes gives two angles: half the multiplications.
struct Block {
    even: Vec<[f32; ANGLES]>,
    odd: Vec<[f32; ANGLES]>,
}

/// Running statistics of |R_i| over the angles, for a block of pixels.
struct Stats {
    best: [f32; LANES],
    /// Kernel index as f32 (exact below 2^24), so the select vectorises with the values.
    bin: [f32; LANES],
    worst: [f32; LANES],
    sc: [f32; LANES],
    ss: [f32; LANES],
    sum: [f32; LANES],
}

impl Stats {
    fn new() -> Self {
        Stats {
            best: [f32::NEG_INFINITY; LANES],
            bin: [0.0; LANES],
            worst: [f32::INFINITY; LANES],
            sc: [0.0; LANES],
            ss: [0.0; LANES],
            sum: [0.0; LANES],
        }
    }

    #[inline(always)]
    fn add(&mut self, i: usize, r: &[f32; LANES], c: f32, s: f32) {
        let index = i as f32;
        for (l, &value) in r.iter().enumerate() {
            let v = value.abs();
            let better = v > self.best[l];
            self.best[l] = if better { v } else { self.best[l] };
            self.bin[l] = if better { index } else { self.bin[l] };
            self.worst[l] = self.worst[l].min(v);
            self.sc[l] += v * c;
            self.ss[l] += v * s;
            self.sum[l] += v;
        }
    }
}

impl Evaluator {
    pub fn new(orientations: usize, harmonics: usize) -> Self {
        let (cos2, sin2) = (0..orientations)
            .map(|i| {
                // doubled angle 2θ_i of kernel i: θ has period π
                let a = 2.0 * std::f64::consts::PI * i as f64 / orientations as f64;
                (a.cos() as f32, a.sin() as f32)
            })
            .unzip();
        let blocks = if harmonics == 0 {
            Vec::new()
        } else {
            let filters = 2 * harmonics + 1;
            let weights = crate::bank::harmonic_weights(orientations, harmonics);
            let half = orientations / 2;
            let column = |b: usize, j: usize| -> [f32; ANGLES] {
                std::array::from_fn(|a| {
                    let i = b * ANGLES + a;
                    if i <= half {
                        weights[i * filters + j]
                    } else {
                        0.0
                    }
                })
            };
            (0..(half + 1).div_ceil(ANGLES))
                .map(|b| Block {
                    even: std::iter::once(0)
                        .chain((1..=harmonics).map(|m| 2 * m - 1))
                        .map(|j| column(b, j))
                        .collect(),
                    odd: (1..=harmonics).map(|m| column(b, 2 * m)).collect(),
                })
                .collect()
        };
        Evaluator {
            orientations,
            harmonics,
            cos2,
            sin2,
            blocks,
        }
    }

    /// Evaluates `len` pixels whose basis values are `seg[j * stride + x]` (x < stride, and
    /// stride a multiple of LANES with padding beyond `len`), writing `out[..len]`.
    pub fn run(&self, seg: &[f32], stride: usize, len: usize, out: &mut [PixelResult]) {
        assert!(stride.is_multiple_of(LANES) && len <= stride && seg.len() >= self.rows() * stride);
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            unsafe { self.run_avx2(seg, stride, len, out) };
            return;
        }
        self.run_portable(seg, stride, len, out);
    }

    /// Planes the evaluation reads.
    fn rows(&self) -> usize {
        if self.harmonics == 0 {
            self.orientations
        } else {
            2 * self.harmonics + 1
        }
    }

    /// The same code compiled for AVX2 (8 f32 lanes per register instead of SSE2's 4).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(&self, seg: &[f32], stride: usize, len: usize, out: &mut [PixelResult]) {
        self.run_portable(seg, stride, len, out);
    }

    #[inline(always)]
    fn run_portable(&self, seg: &[f32], stride: usize, len: usize, out: &mut [PixelResult]) {
        let n = self.orientations;
        let mut local: Vec<[f32; LANES]> = vec![[0.0; LANES]; self.rows()];
        // the planes in the order the products read them: the direct bank's in kernel order,
        // the basis's even ones (A_0, A_1 … A_M) and then its odd ones (B_1 … B_M)
        let order: Vec<usize> = if self.harmonics == 0 {
            (0..n).collect()
        } else {
            let m = self.harmonics;
            std::iter::once(0)
                .chain((1..=m).map(|k| 2 * k - 1))
                .chain((1..=m).map(|k| 2 * k))
                .collect()
        };
        for x0 in (0..len).step_by(LANES) {
            let mut st = Stats::new();
            for (p, &j) in local.iter_mut().zip(&order) {
                p.copy_from_slice(&seg[j * stride + x0..j * stride + x0 + LANES]);
            }
            if self.harmonics == 0 {
                for (i, p) in local.iter().enumerate() {
                    st.add(i, p, self.cos2[i], self.sin2[i]);
                }
            } else {
                let (even_planes, odd_planes) = local.split_at(self.harmonics + 1);
                for (b, block) in self.blocks.iter().enumerate() {
                    let even = block_product(even_planes, &block.even);
                    let odd = block_product(odd_planes, &block.odd);
                    for (a, (e, o)) in even.iter().zip(&odd).enumerate() {
                        let i = b * ANGLES + a;
                        if i > n / 2 {
                            break;
                        }
                        let sum: [f32; LANES] = std::array::from_fn(|l| e[l] + o[l]);
                        st.add(i, &sum, self.cos2[i], self.sin2[i]);
                        let mirror = n - i;
                        if i > 0 && mirror != i {
                            let difference: [f32; LANES] = std::array::from_fn(|l| e[l] - o[l]);
                            st.add(mirror, &difference, self.cos2[mirror], self.sin2[mirror]);
                        }
                    }
                }
            }
            for l in 0..LANES.min(len - x0) {
                // first circular moment of the weights (|R_i| − min) over the doubled angles;
                // the uniform part (min) cancels over a full circle
                let first = (st.sc[l] * st.sc[l] + st.ss[l] * st.ss[l]).sqrt();
                let spread = st.sum[l] - n as f32 * st.worst[l];
                out[x0 + l] = PixelResult {
                    bin: st.bin[l] as u16,
                    coherence: if spread > 0.0 {
                        (first / spread).clamp(0.0, 1.0)
                    } else {
                        0.0
                    },
                    contrast: (st.best[l] - st.worst[l]).max(0.0),
                };
            }
        }
    }
}

/// Responses of ANGLES angles at LANES pixels: Σ_j weights[j][a] · planes[j][l].
#[inline(always)]
fn block_product(planes: &[[f32; LANES]], weights: &[[f32; ANGLES]]) -> [[f32; LANES]; ANGLES] {
    let mut acc = [[0.0f32; LANES]; ANGLES];
    for (p, w) in planes.iter().zip(weights) {
        for (row, &wa) in acc.iter_mut().zip(w) {
            for (r, &pl) in row.iter_mut().zip(p) {
                *r += wa * pl;
            }
        }
    }
    acc
}

/// `len` rounded up to a whole number of blocks.
pub fn padded(len: usize) -> usize {
    len.div_ceil(LANES) * LANES
}

#[cfg(test)]
mod tests {
    use super::*;

    /// |R_i| at pixel x, in f64, the straightforward way.
    fn plain(
        weights: &[f32],
        f: usize,
        seg: &[f32],
        stride: usize,
        n: usize,
        x: usize,
    ) -> Vec<f64> {
        (0..n)
            .map(|i| {
                (0..f)
                    .map(|j| weights[i * f + j] as f64 * seg[j * stride + x] as f64)
                    .sum::<f64>()
                    .abs()
            })
            .collect()
    }

    #[test]
    fn blocked_evaluation_matches_a_plain_loop() {
        let len = 37usize;
        let stride = padded(len);
        // odd and even N (even: the angle N/2 is its own mirror), and the direct bank
        for (n, harmonics) in [(13usize, 2usize), (12, 3), (9, 0)] {
            let f = if harmonics == 0 { n } else { 2 * harmonics + 1 };
            let weights = if harmonics == 0 {
                (0..n * n)
                    .map(|k| (k % (n + 1) == 0) as u8 as f32)
                    .collect()
            } else {
                crate::bank::harmonic_weights(n, harmonics)
            };
            let seg: Vec<f32> = (0..f * stride)
                .map(|k| ((k * 13 % 17) as f32 - 8.0) / 8.0 + (k % 5) as f32 * 0.01)
                .collect();
            let mut out = vec![PixelResult::default(); len];
            Evaluator::new(n, harmonics).run(&seg, stride, len, &mut out);
            for (x, o) in out.iter().enumerate() {
                let r = plain(&weights, f, &seg, stride, n, x);
                let max = r.iter().cloned().fold(0.0, f64::max);
                let min = r.iter().cloned().fold(f64::INFINITY, f64::min);
                // the chosen angle's response is the largest, up to f32 rounding
                let bin = o.bin as usize;
                assert!(
                    bin < n && r[bin] >= max - 1e-5,
                    "n {n}, pixel {x}: bin {bin}"
                );
                assert!(
                    (o.contrast as f64 - (max - min)).abs() < 1e-5,
                    "n {n}, pixel {x}"
                );
                // coherence: the first circular moment of |R_i| − min over 2θ_i, over their sum
                let (mut c, mut s, mut sum) = (0.0, 0.0, 0.0);
                for (i, v) in r.iter().enumerate() {
                    let a = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
                    c += (v - min) * a.cos();
                    s += (v - min) * a.sin();
                    sum += v - min;
                }
                let coherence = if sum > 0.0 {
                    (c.hypot(s) / sum).min(1.0)
                } else {
                    0.0
                };
                assert!(
                    (o.coherence as f64 - coherence).abs() < 1e-4,
                    "n {n}, pixel {x}: coherence {} vs {coherence}",
                    o.coherence
                );
            }
        }
    }
}
