//! Per-pixel argmax of |response| over the bank, from the filtered basis planes.
//!
//! Responses are a small matrix product (N angles × F basis weights, times F planes); pixels
//! go 8 at a time and angles 4 at a time so the accumulators stay in registers, which is what
//! makes evaluating all N orientations cheap.

/// Pixels per block (one or two SIMD registers of f32).
const LANES: usize = 8;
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
        Evaluator {
            orientations,
            filters,
            weights,
            cos2,
            sin2,
        }
    }

    /// Evaluates `len` pixels whose basis values are `seg[j * stride + x]` (x < stride, and
    /// stride a multiple of LANES with padding beyond `len`), writing `out[..len]`.
    pub fn run(&self, seg: &[f32], stride: usize, len: usize, out: &mut [PixelResult]) {
        debug_assert!(stride.is_multiple_of(LANES) && len <= stride);
        let n = self.orientations;
        for x0 in (0..len).step_by(LANES) {
            let mut st = Stats::new();
            let plane = |j: usize| -> [f32; LANES] {
                seg[j * stride + x0..j * stride + x0 + LANES]
                    .try_into()
                    .expect("LANES-long slice")
            };
            if self.weights.is_empty() {
                for i in 0..n {
                    st.add(i, &plane(i), self.cos2[i], self.sin2[i]);
                }
            } else {
                let f = self.filters;
                let mut i = 0;
                while i + ANGLES <= n {
                    let mut acc = [[0.0f32; LANES]; ANGLES];
                    for j in 0..f {
                        let p = plane(j);
                        for (a, row) in acc.iter_mut().enumerate() {
                            let w = self.weights[(i + a) * f + j];
                            for l in 0..LANES {
                                row[l] += w * p[l];
                            }
                        }
                    }
                    for (a, row) in acc.iter().enumerate() {
                        st.add(i + a, row, self.cos2[i + a], self.sin2[i + a]);
                    }
                    i += ANGLES;
                }
                for i in i..n {
                    let mut acc = [0.0f32; LANES];
                    for j in 0..f {
                        let p = plane(j);
                        let w = self.weights[i * f + j];
                        for l in 0..LANES {
                            acc[l] += w * p[l];
                        }
                    }
                    st.add(i, &acc, self.cos2[i], self.sin2[i]);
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
