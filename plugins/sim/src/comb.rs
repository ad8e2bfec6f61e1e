//! The comb: a rigid row of tines (with soft tips) moved through the hair by a trajectory.
//!
//! Tool frame (shared with the trajectory crate): origin at the centre of the row of tine tips,
//! z presses into the head, y is the stroke direction, x = y × z runs along the row. A tine
//! occupies `z ∈ [-tine_length, 0]` at its x position. While the tips are within `contact_gap`
//! of the scalp, the row catches the strands it sweeps over and holds each at its rootmost
//! crossing; follow-the-leader from the root pulls a taut strand through the gaps one particle
//! at a time, so it is laid along the comb's path. Held strands may slip out; when the comb
//! lifts, everything is released. Motion along the comb's own z does not carry hair.

use crate::hair::{normalish, Hair, Physics};
use crate::head::{self, HeadPose};
use crate::options::WorldOptions;
use hairloop_api::{Pose, StageError, Trajectory, Vec3};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// What one stroke did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StrokeReport {
    pub substeps: usize,
    /// Substeps in which the comb touched the hair.
    pub contact_substeps: usize,
    /// Strands the comb moved.
    pub strands_touched: usize,
    /// Comb path length in contact, metres (camera frame).
    pub contact_length: f64,
    /// Whole comb path length, metres (camera frame).
    pub path_length: f64,
}

/// Comb dimensions in the head's local frame (divided by the head's scale).
struct Tool {
    half_width: f64,
    tine_length: f64,
    spacing: f64,
    contact_gap: f64,
    gap_pull: f64,
    slip: f64,
    /// How far beyond the rigid line of the tips hair is still caught (soft tines bend).
    softness: f64,
}

/// Executes `trajectory` (camera-frame comb poses) on `hair`, whose head is at `pose`, then
/// applies plasticity and lets the touched strands settle.
pub fn execute(
    hair: &mut Hair,
    physics: &Physics,
    options: &WorldOptions,
    pose: &HeadPose,
    trajectory: &Trajectory,
    rng: &mut ChaCha8Rng,
) -> Result<StrokeReport, StageError> {
    let comb = &options.comb;
    let (plasticity, settle_iterations) = (
        options.physics.plasticity,
        options.physics.settle_iterations,
    );
    for (k, w) in trajectory.waypoints.iter().enumerate() {
        let ok = w.camera.translation.vector.iter().all(|v| v.is_finite())
            && w.camera.rotation.coords.iter().all(|v| v.is_finite());
        if !ok {
            return Err(StageError::input(format!(
                "arm `sim`: waypoint {k} of stroke {} has a non-finite camera pose",
                trajectory.stroke
            )));
        }
    }
    // execution noise: one rigid offset for the whole stroke, and this stroke's slip rate
    let jitter_t = Vec3::new(normalish(rng), normalish(rng), normalish(rng)) * comb.jitter;
    let axis = Vec3::new(normalish(rng), normalish(rng), normalish(rng));
    let angle = comb.jitter_deg.to_radians() * normalish(rng);
    let jitter_r = if axis.norm() > 1e-9 {
        UnitQuaternion::from_scaled_axis(axis.normalize() * angle)
    } else {
        UnitQuaternion::identity()
    };
    let slip = comb.slip * (0.5 + rng.gen::<f64>());

    let to_local = |p: &Pose| -> Isometry3<f64> {
        let jittered = Translation3::from(jitter_t) * p * jitter_r;
        let t = pose.to_local(&jittered.translation.vector);
        let r = UnitQuaternion::from_rotation_matrix(&pose.rotation.inverse()) * jittered.rotation;
        Isometry3::from_parts(Translation3::from(t), r)
    };
    let s = pose.scale;
    let tool = Tool {
        half_width: comb.width / 2.0 / s,
        tine_length: comb.tine_length / s,
        spacing: comb.spacing / s,
        contact_gap: comb.contact_gap / s,
        gap_pull: comb.gap_pull,
        slip,
        softness: comb.softness / s,
    };
    let substep = comb.substep / s;
    let local: Vec<Isometry3<f64>> = trajectory
        .waypoints
        .iter()
        .map(|w| to_local(&w.camera))
        .collect();

    let mut report = StrokeReport::default();
    let mut comb_state = Combing::new(hair.strands);
    for pair in local.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let dist = (b.translation.vector - a.translation.vector).norm();
        let turn = a.rotation.angle_to(&b.rotation);
        let steps =
            ((dist / substep).max(turn / 2f64.to_radians()).ceil() as usize).clamp(1, 100_000);
        let mut from = a;
        for k in 1..=steps {
            let to = a.lerp_slerp(&b, k as f64 / steps as f64);
            report.substeps += 1;
            let moved = (to.translation.vector - from.translation.vector).norm();
            report.path_length += moved * s;
            if in_contact(&to, &tool) {
                report.contact_substeps += 1;
                report.contact_length += moved * s;
                comb_state.step(hair, &tool, &from, &to, moved, physics.clearance, rng);
            } else {
                // the comb lifted: it lets go of everything
                comb_state.release_all();
            }
            from = to;
        }
    }
    report.strands_touched = comb_state.touched.len();
    // plasticity: the set moves by a share of what the comb changed, so settling does not
    // fold the gravity sag into the set stroke after stroke
    let n = hair.particles;
    for (&i, old) in comb_state.touched.iter().zip(&comb_state.before) {
        for (j, was) in old.iter().enumerate().skip(1) {
            let idx = i * n + j;
            let change = hair.pos[idx] - was;
            hair.rest[idx] += change * plasticity;
        }
        hair.relax(i, settle_iterations, physics);
    }
    Ok(report)
}

/// True when the tine tips (row centre or either end) are within `contact_gap` of the scalp.
fn in_contact(comb: &Isometry3<f64>, tool: &Tool) -> bool {
    [-tool.half_width, 0.0, tool.half_width].iter().any(|&x| {
        let tip = comb * nalgebra::Point3::new(x, 0.0, 0.0);
        head::height(&tip.coords) < tool.contact_gap
    })
}

/// A strand the comb holds: particle `at` lies on the row at comb coordinates (`x`, `z`).
#[derive(Clone, Copy, Debug)]
struct Held {
    at: usize,
    x: f64,
    z: f64,
}

/// What the comb holds during one stroke, and which strands it has changed.
struct Combing {
    held: Vec<Option<Held>>,
    touched: Vec<usize>,
    /// Each touched strand's particles before the comb first moved it.
    before: Vec<Vec<Vec3>>,
    is_touched: Vec<bool>,
}

impl Combing {
    fn new(strands: usize) -> Combing {
        Combing {
            held: vec![None; strands],
            touched: Vec::new(),
            before: Vec::new(),
            is_touched: vec![false; strands],
        }
    }

    fn release_all(&mut self) {
        self.held.iter_mut().for_each(|h| *h = None);
    }

    /// One substep of the comb from pose `from` to pose `to` (local frame, `moved` metres apart).
    ///
    /// The row catches a strand where it sweeps over one of its particles (the particle was
    /// ahead of the row and would be left behind). A held strand's particle on the row is
    /// carried with the comb; when follow-the-leader from the root cannot let it reach the row
    /// any more, the strand slides through the gap and the comb holds the next particle
    /// instead, so a strand combed from its root ends up laid along the comb's path. A held
    /// strand may slip out of the tines (chance `slip` per centimetre of travel), and is let go
    /// when the comb slides off its tip or lifts.
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        hair: &mut Hair,
        tool: &Tool,
        from: &Isometry3<f64>,
        to: &Isometry3<f64>,
        moved: f64,
        clearance: f64,
        rng: &mut ChaCha8Rng,
    ) {
        // bounds of the swept volume in the local frame, to skip strands far away
        let (mut lo, mut hi) = (Vec3::repeat(f64::MAX), Vec3::repeat(f64::MIN));
        for pose in [from, to] {
            for &x in &[-tool.half_width, tool.half_width] {
                for &z in &[-tool.tine_length, tool.softness] {
                    let c = (pose * nalgebra::Point3::new(x, 0.0, z)).coords;
                    lo = lo.inf(&c);
                    hi = hi.sup(&c);
                }
            }
        }
        let old = from.inverse();
        let new = to.inverse();
        let slip_chance = (tool.slip * moved / 0.01).min(1.0);
        let n = hair.particles;
        for i in 0..hair.strands {
            if self.held[i].is_some() && rng.gen::<f64>() < slip_chance {
                self.held[i] = None;
                continue;
            }
            if self.held[i].is_none() {
                let (blo, bhi) = hair.bounds[i];
                if blo.x > hi.x
                    || blo.y > hi.y
                    || blo.z > hi.z
                    || bhi.x < lo.x
                    || bhi.y < lo.y
                    || bhi.z < lo.z
                {
                    continue;
                }
            }
            // the rootmost particle the row sweeps over holds the strand: where the comb meets
            // a strand nearer its root than where it holds it, it holds it there instead
            let limit = self.held[i].map_or(n, |h| h.at);
            let s = &hair.pos[i * n..(i + 1) * n];
            let caught = (1..limit).find_map(|j| {
                sweep(tool, &old, &new, &s[j]).map(|l| {
                    // hair settles into the middle of the gap it lies in
                    let gap = ((l.x + tool.half_width) / tool.spacing).floor() + 0.5;
                    let centre = gap * tool.spacing - tool.half_width;
                    Held {
                        at: j,
                        x: l.x + (centre - l.x) * tool.gap_pull,
                        z: l.z.clamp(-tool.tine_length, 0.0),
                    }
                })
            });
            if caught.is_some() {
                self.held[i] = caught;
            }
            let Some(mut h) = self.held[i] else { continue };
            if !self.is_touched[i] {
                self.is_touched[i] = true;
                self.touched.push(i);
                self.before.push(hair.strand(i).to_vec());
            }
            // the tines press the hair they hold down into the hair layer
            let on_row = (to * nalgebra::Point3::new(h.x, 0.0, h.z)).coords;
            let on_row = head::push_out(&head::pull_in(&on_row, HELD_HEIGHT), clearance);
            let seg = hair.seg_len[i];
            let s = &mut hair.pos[i * n..(i + 1) * n];
            let (mut blo, mut bhi) = (s[0], s[0]);
            let mut released = false;
            let mut slid = false;
            // a held particle that lags the row by more than this cannot follow it: the
            // strand is taut and slides through (a strand swinging round its root lags far less)
            let lag = (0.5 * moved).max(1e-4);
            for j in 1..n {
                let want = if !released && j == h.at { on_row } else { s[j] };
                s[j] = crate::hair::follow(&s[j - 1], want, seg, clearance);
                if !released && !slid && j == h.at && (s[j] - on_row).norm() > lag {
                    // the next particle comes onto the row (one per substep)
                    slid = true;
                    if h.at + 1 < n {
                        h.at += 1;
                    } else {
                        released = true;
                    }
                }
                blo = blo.inf(&s[j]);
                bhi = bhi.sup(&s[j]);
            }
            hair.bounds[i] = (blo, bhi);
            self.held[i] = (!released).then_some(h);
        }
    }
}

/// The new comb-frame position of `p` when the row moving from `old⁻¹` to `new⁻¹` sweeps over
/// it: it was ahead of the row (or on it) and would now be behind it, within the tines.
#[inline]
fn sweep(
    tool: &Tool,
    old: &Isometry3<f64>,
    new: &Isometry3<f64>,
    p: &Vec3,
) -> Option<nalgebra::Point3<f64>> {
    let l = new * nalgebra::Point3::from(*p);
    if l.y >= 0.0 || l.x.abs() > tool.half_width || l.z < -tool.tine_length || l.z > tool.softness {
        return None;
    }
    let before = old * nalgebra::Point3::from(*p);
    (before.y >= 0.0).then_some(l)
}

/// The highest a held particle rides above the scalp, metres.
const HELD_HEIGHT: f64 = 0.004;
