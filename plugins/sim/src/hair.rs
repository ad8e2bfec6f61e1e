//! Front hair as chains of particles, and its quasi-static position-based physics: a pull towards
//! each strand's rest ("set") shape plus gravity, follow-the-leader inextensibility from the root,
//! collision with the head and friction on the scalp.

use crate::head::{self, ROOT_AZIMUTH_MAX, ROOT_ELEVATION_MAX};
use crate::options::{HairOptions, PhysicsOptions};
use crate::style::Style;
use hairloop_api::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// All strands of the front hair, in the head's local frame (metres).
#[derive(Clone, Debug)]
pub struct Hair {
    pub strands: usize,
    pub particles: usize,
    /// Particle positions, strand-major: strand `i` is `pos[i * particles .. (i + 1) * particles]`;
    /// particle 0 is the root (fixed).
    pub pos: Vec<Vec3>,
    /// The rest ("set") shape, same layout.
    pub rest: Vec<Vec3>,
    /// Segment length of each strand.
    pub seg_len: Vec<f64>,
    /// Brightness factor of each strand (colour variation).
    pub tone: Vec<f32>,
    /// Axis-aligned bounds of each strand (min, max), kept current by the physics.
    pub bounds: Vec<(Vec3, Vec3)>,
}

/// The physics constants in the form the solver uses.
#[derive(Clone, Copy, Debug)]
pub struct Physics {
    pub stiffness: f64,
    /// Displacement per relaxation iteration, local frame.
    pub gravity: Vec3,
    pub friction: f64,
    pub clearance: f64,
}

impl Physics {
    /// `down` is the local-frame direction of gravity (the camera's +y for an upright head).
    pub fn new(o: &PhysicsOptions, down: Vec3) -> Physics {
        Physics {
            stiffness: o.stiffness,
            gravity: down.normalize() * (o.gravity_sag * o.stiffness),
            friction: o.friction,
            clearance: o.clearance,
        }
    }
}

/// A point of a quasi-random (R2) sequence in the unit square, offset by `shift`.
fn r2(n: usize, shift: (f64, f64)) -> (f64, f64) {
    const G: f64 = 1.324_717_957_244_746;
    let (a1, a2) = (1.0 / G, 1.0 / (G * G));
    (
        (shift.0 + a1 * n as f64).fract(),
        (shift.1 + a2 * n as f64).fract(),
    )
}

/// Roughly normal samples from uniforms (sum of three), mean 0, standard deviation 1.
pub fn normalish(rng: &mut impl Rng) -> f64 {
    (rng.gen::<f64>() + rng.gen::<f64>() + rng.gen::<f64>() - 1.5) * 2.0
}

impl Hair {
    /// Lays the hair out in `style`: roots from `o.layout_seed` (the same mannequin every time),
    /// each strand following the style's direction field over the scalp, deviating by about
    /// `noise_deg` degrees per strand (seeded by `noise_seed`). Positions start at the rest shape.
    pub fn layout(o: &HairOptions, style: Style, noise_deg: f64, noise_seed: u64) -> Hair {
        let mut layout_rng = ChaCha8Rng::seed_from_u64(o.layout_seed);
        let mut noise_rng = ChaCha8Rng::seed_from_u64(noise_seed);
        let shift = (layout_rng.gen::<f64>(), layout_rng.gen::<f64>());
        let hairline = |phi: f64| head::hairline(phi) + o.hairline;
        let v_lo = hairline(ROOT_AZIMUTH_MAX).sin();
        let v_hi = ROOT_ELEVATION_MAX.sin();
        let n = o.particles;
        let mut hair = Hair {
            strands: o.strands,
            particles: n,
            pos: Vec::with_capacity(o.strands * n),
            rest: Vec::new(),
            seg_len: Vec::with_capacity(o.strands),
            tone: Vec::with_capacity(o.strands),
            bounds: Vec::with_capacity(o.strands),
        };
        let mut k = 0usize;
        while hair.seg_len.len() < o.strands {
            let (a, b) = r2(k, shift);
            k += 1;
            let phi = (2.0 * a - 1.0) * ROOT_AZIMUTH_MAX;
            let lambda = (v_lo + b * (v_hi - v_lo)).asin();
            let line = hairline(phi);
            if lambda < line {
                continue;
            }
            // per-strand properties come from the layout stream: identical across styles
            let depth = ((lambda - line) / (ROOT_ELEVATION_MAX - line)).clamp(0.0, 1.0);
            let length = (o.length_min + depth * (o.length_max - o.length_min))
                * (0.9 + 0.2 * layout_rng.gen::<f64>());
            let lift = 0.0012 + 0.0022 * depth + 0.0012 * layout_rng.gen::<f64>();
            let tone = 1.0 + o.color_variation * (2.0 * layout_rng.gen::<f64>() - 1.0);
            let wobble = 0.03 * normalish(&mut layout_rng);
            let deviation = noise_deg.to_radians() * normalish(&mut noise_rng) + wobble;
            let seg = length / (n - 1) as f64;
            lay_strand(&mut hair.pos, style, phi, lambda, seg, n, lift, deviation);
            hair.seg_len.push(seg);
            hair.tone.push(tone as f32);
            hair.bounds.push((Vec3::zeros(), Vec3::zeros()));
        }
        for i in 0..hair.strands {
            hair.constrain(i, 0.0);
        }
        hair.rest = hair.pos.clone();
        hair
    }

    pub fn strand(&self, i: usize) -> &[Vec3] {
        &self.pos[i * self.particles..(i + 1) * self.particles]
    }

    /// Follow-the-leader from the root with collision: every particle is put at its segment
    /// length from its predecessor, outside the head by `clearance`. Updates the strand's bounds.
    pub fn constrain(&mut self, i: usize, clearance: f64) {
        let n = self.particles;
        let seg = self.seg_len[i];
        let s = &mut self.pos[i * n..(i + 1) * n];
        let (mut lo, mut hi) = (s[0], s[0]);
        for j in 1..n {
            s[j] = follow(&s[j - 1], s[j], seg, clearance);
            lo = lo.inf(&s[j]);
            hi = hi.sup(&s[j]);
        }
        self.bounds[i] = (lo, hi);
    }

    /// `iterations` rounds of relaxation of strand `i`: each particle moves part of the way to its
    /// rest position, sags under gravity, loses some tangential motion to friction on the scalp,
    /// then follow-the-leader and collision restore the constraints.
    pub fn relax(&mut self, i: usize, iterations: usize, ph: &Physics) {
        let n = self.particles;
        let seg = self.seg_len[i];
        let range = i * n..(i + 1) * n;
        for _ in 0..iterations {
            let (s, r) = (&mut self.pos[range.clone()], &self.rest[range.clone()]);
            let (mut lo, mut hi) = (s[0], s[0]);
            for j in 1..n {
                let x = s[j];
                let mut d = (r[j] - x) * ph.stiffness + ph.gravity;
                if head::height(&x) < ph.clearance + 0.0005 {
                    let nrm = head::normal(&x);
                    let dn = nrm * d.dot(&nrm);
                    d = dn + (d - dn) * (1.0 - ph.friction);
                }
                s[j] = follow(&s[j - 1], x + d, seg, ph.clearance);
                lo = lo.inf(&s[j]);
                hi = hi.sup(&s[j]);
            }
            self.bounds[i] = (lo, hi);
        }
    }

    /// Relaxes every strand.
    pub fn relax_all(&mut self, iterations: usize, ph: &Physics) {
        for i in 0..self.strands {
            self.relax(i, iterations, ph);
        }
    }
}

/// The position of a particle wanting to be at `want`, `seg` from `prev` and `clearance` above
/// the scalp: alternate the two projections a few times, the last one being the collision.
#[inline]
pub(crate) fn follow(prev: &Vec3, want: Vec3, seg: f64, clearance: f64) -> Vec3 {
    let mut p = want;
    for _ in 0..4 {
        let d = p - prev;
        let len = d.norm();
        p = if len > 1e-12 {
            prev + d * (seg / len)
        } else {
            prev + head::normal(prev) * seg
        };
        if head::height(&p) >= clearance {
            return p;
        }
        p = head::push_out(&p, clearance);
    }
    p
}

/// Appends the rest shape of one strand rooted at (`phi`, `lambda`): it follows the style's
/// direction field over the scalp, rising to `lift` above it within a few particles.
#[allow(clippy::too_many_arguments)]
fn lay_strand(
    out: &mut Vec<Vec3>,
    style: Style,
    phi: f64,
    lambda: f64,
    seg: f64,
    n: usize,
    lift: f64,
    deviation: f64,
) {
    let root = head::surface_point(phi, lambda);
    let root = root + head::normal(&root) * 0.0002;
    out.push(root);
    let mut p = root;
    for j in 1..n {
        let (ph, la) = head::coords(&p);
        let angle = style.angle(phi, ph, seg * (j - 1) as f64) + deviation;
        let (side, down) = head::tangents(ph, la);
        let q = p + (side * angle.sin() + down * angle.cos()) * seg;
        let (qp, ql) = head::coords(&q);
        let s = head::surface_point(qp, ql);
        let h = lift * (j as f64 / 3.0).min(1.0);
        p = s + head::normal(&s) * h;
        out.push(p);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::options::WorldOptions;

    #[test]
    fn layout_keeps_lengths_and_stays_outside() {
        let o = WorldOptions::default();
        let hair = Hair::layout(&o.hair, Style::Natural, 4.0, 7);
        assert_eq!(hair.pos.len(), 600 * 24);
        for i in 0..hair.strands {
            let s = hair.strand(i);
            for w in s.windows(2) {
                let l = (w[1] - w[0]).norm();
                assert!((l / hair.seg_len[i] - 1.0).abs() < 0.01);
            }
            for p in &s[1..] {
                assert!(head::level(p) >= 1.0);
            }
        }
    }

    #[test]
    fn the_same_layout_seed_gives_the_same_roots_in_every_style() {
        let o = WorldOptions::default();
        let a = Hair::layout(&o.hair, Style::Natural, 4.0, 1);
        let b = Hair::layout(&o.hair, Style::Part { fraction: 0.5 }, 0.0, 2);
        for i in 0..a.strands {
            assert_eq!(a.strand(i)[0], b.strand(i)[0]);
        }
    }
}
