//! Strands (polylines from root to tip) and comb strokes.

use crate::Vec2;
use serde::{Deserialize, Serialize};

/// The length of a polyline in pixels: the sum of its segments.
pub fn polyline_length(points: &[Vec2]) -> f64 {
    points.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// A hair strand in image pixels, `points[0]` the root.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Strand {
    pub points: Vec<Vec2>,
}

impl Strand {
    pub fn new(points: Vec<Vec2>) -> Self {
        Strand { points }
    }

    /// Polyline length in pixels.
    pub fn length(&self) -> f64 {
        polyline_length(&self.points)
    }

    pub fn root(&self) -> Option<Vec2> {
        self.points.first().copied()
    }

    pub fn tip(&self) -> Option<Vec2> {
        self.points.last().copied()
    }

    /// The same strand with root and tip swapped.
    pub fn reversed(&self) -> Strand {
        Strand {
            points: self.points.iter().rev().copied().collect(),
        }
    }

    /// `n ≥ 2` points evenly spaced by arc length from root to tip (a copy of the single point
    /// for a degenerate strand; empty for an empty one).
    pub fn resample(&self, n: usize) -> Strand {
        let n = n.max(2);
        let total = self.length();
        match self.points.len() {
            0 => return Strand::default(),
            1 => {
                return Strand {
                    points: vec![self.points[0]; n],
                }
            }
            _ => {}
        }
        if total <= 0.0 {
            return Strand {
                points: vec![self.points[0]; n],
            };
        }
        let mut out = Vec::with_capacity(n);
        let mut seg = 0usize;
        let mut seg_start = 0.0;
        for i in 0..n {
            let s = total * i as f64 / (n - 1) as f64;
            loop {
                let len = (self.points[seg + 1] - self.points[seg]).norm();
                if s <= seg_start + len || seg + 2 >= self.points.len() {
                    let t = if len > 0.0 {
                        ((s - seg_start) / len).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    out.push(self.points[seg] + (self.points[seg + 1] - self.points[seg]) * t);
                    break;
                }
                seg_start += len;
                seg += 1;
            }
        }
        Strand { points: out }
    }

    /// Evenly spaced points about `spacing` pixels apart (at least 2).
    pub fn resample_spacing(&self, spacing: f64) -> Strand {
        let n = (self.length() / spacing.max(1e-9)).round() as usize + 1;
        self.resample(n)
    }

    /// The pointwise mean of strands, each first resampled to `n` points (paper eq. 5).
    pub fn mean(strands: &[Strand], n: usize) -> Option<Strand> {
        if strands.is_empty() {
            return None;
        }
        let mut acc = vec![Vec2::zeros(); n.max(2)];
        for s in strands {
            for (a, p) in acc.iter_mut().zip(s.resample(n).points) {
                *a += p;
            }
        }
        let k = strands.len() as f64;
        Some(Strand {
            points: acc.into_iter().map(|a| a / k).collect(),
        })
    }
}

/// A 2D comb stroke in image pixels, in the order the comb travels, with what chose it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Stroke {
    pub path: Vec<Vec2>,
    pub origin: StrokeOrigin,
}

/// Why a stroke was made: recorded in the iteration's record.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StrokeOrigin {
    /// Index of the significant-difference region (by rank) the stroke addresses, if any.
    pub region: Option<usize>,
    /// The root where the comb engages.
    pub root: Option<Vec2>,
    /// Size of the cluster of target strands behind the path (1 for a single strand).
    pub cluster_size: usize,
    /// True when the selector fell back (e.g. no DBSCAN cluster: nearest target strand).
    pub fallback: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resample_is_even_and_keeps_ends() {
        let s = Strand::new(vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(3.0, 0.0),
            Vec2::new(3.0, 1.0),
        ]);
        let r = s.resample(5);
        assert_eq!(r.points.len(), 5);
        assert!((r.points[0] - Vec2::new(0.0, 0.0)).norm() < 1e-12);
        assert!((r.points[4] - Vec2::new(3.0, 1.0)).norm() < 1e-12);
        for w in r.points.windows(2) {
            // chord ≤ arc; on the straight part they equal 1.0
            assert!((w[1] - w[0]).norm() <= 1.0 + 1e-9);
        }
        assert!((r.points[2] - Vec2::new(2.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn mean_of_parallel_strands_is_between_them() {
        let a = Strand::new(vec![Vec2::new(0.0, 0.0), Vec2::new(0.0, 10.0)]);
        let b = Strand::new(vec![Vec2::new(2.0, 0.0), Vec2::new(2.0, 10.0)]);
        let m = Strand::mean(&[a, b], 11).unwrap();
        assert!(m.points.iter().all(|p| (p.x - 1.0).abs() < 1e-12));
        assert!((m.length() - 10.0).abs() < 1e-9);
    }
}
