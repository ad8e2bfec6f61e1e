//! Per-pixel argmax of |response| over the bank, from the filtered basis planes.
//!
//! Responses are a small matrix product (N angles × F basis weights, times F planes); pixels
//! go 8 at a time and angles 4 at a time so the accumulators stay in registers, which is what
//! makes evaluating all N orientations cheap.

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
pub struct Evaluator<'a> {
    pub orientations: usize,
    /// Number of basis planes.
    pub filters: usize,
    /// `weights[i * filters + j]`; empty = the planes are the N responses themselves.
    pub weights: &'a [f32],
    cos2: Vec<f32>,
    sin2: Vec<f32>,
    /// For each block of ANGLES angles (the last one zero-padded): per filter j, the block's
    /// weights side by side, so the inner loop reads them as one small array.
    blocks: Vec<Vec<[f32; ANGLES]>>,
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

impl<'a> Evaluator<'a> {
    pub fn new(orientations: usize, filters: usize, weights: &'a [f32]) -> Self {
        let (cos2, sin2) = (0..orientations)
            .map(|i| {
                // doubled angle 2θ_i of kernel i: θ has period π
                let a = 2.0 * std::f64::consts::PI * i as f64 / orientations as f64;
                (a.cos() as f32, a.sin() as f32)
            })
            .unzip();
        let blocks = if weights.is_empty() {
            Vec::new()
        } else {
            (0..orientations.div_ceil(ANGLES))
                .map(|b| {
                    (0..filters)
                        .map(|j| {
                            std::array::from_fn(|a| {
                                let i = b * ANGLES + a;
                                if i < orientations {
                                    weights[i * filters + j]
                                } else {
                                    0.0
                                }
                            })
                        })
                        .collect()
                })
                .collect()
        };
        Evaluator {
            orientations,
            filters,
            weights,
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
        if self.weights.is_empty() {
            self.orientations
        } else {
            self.filters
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
        for x0 in (0..len).step_by(LANES) {
            let mut st = Stats::new();
            for (j, p) in local.iter_mut().enumerate() {
                p.copy_from_slice(&seg[j * stride + x0..j * stride + x0 + LANES]);
            }
            if self.weights.is_empty() {
                for (i, p) in local.iter().enumerate() {
                    st.add(i, p, self.cos2[i], self.sin2[i]);
                }
            } else {
                for (b, weights) in self.blocks.iter().enumerate() {
                    let acc = block_product(&local, weights);
                    for (a, row) in acc.iter().enumerate() {
                        let i = b * ANGLES + a;
                        if i < n {
                            st.add(i, row, self.cos2[i], self.sin2[i]);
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

    #[test]
    fn blocked_evaluation_matches_a_plain_loop() {
        let (n, f, len) = (13usize, 5usize, 11usize);
        let stride = padded(len);
        let weights: Vec<f32> = (0..n * f)
            .map(|k| ((k * 7 % 5) as f32 - 2.0) * 0.3)
            .collect();
        let seg: Vec<f32> = (0..f * stride)
            .map(|k| ((k * 13 % 17) as f32 - 8.0) / 8.0)
            .collect();
        let mut out = vec![PixelResult::default(); len];
        Evaluator::new(n, f, &weights).run(&seg, stride, len, &mut out);
        for x in 0..len {
            let r: Vec<f32> = (0..n)
                .map(|i| {
                    (0..f)
                        .map(|j| weights[i * f + j] * seg[j * stride + x])
                        .sum::<f32>()
                        .abs()
                })
                .collect();
            let best = (0..n).fold(0, |b, i| if r[i] > r[b] { i } else { b });
            assert_eq!(out[x].bin as usize, best, "pixel {x}");
            let (max, min) = (r[best], r.iter().cloned().fold(f32::INFINITY, f32::min));
            assert!((out[x].contrast - (max - min)).abs() < 1e-5);
        }
    }
}
