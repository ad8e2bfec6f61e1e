//! The comb: a rigid row of tines moved through the hair by a trajectory.
//!
//! Tool frame (shared with the trajectory crate): origin at the centre of the row of tine tips,
//! z presses into the head, y is the stroke direction, x = y × z runs along the row. A tine
//! occupies `z ∈ [-tine_length, 0]` at its x position; hair within `reach` of the row (along y)
//! and between the tips and the tine tops is caught while the tips are within `contact_gap` of
//! the scalp, and moves with the comb (less the slip). Motion along the comb's own z (pressing,
//! lifting) does not carry hair.

use crate::hair::{normalish, Hair, Physics};
use crate::head::{self, HeadPose};
use crate::options::CombOptions;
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
    reach: f64,
    spacing: f64,
    contact_gap: f64,
    gap_pull: f64,
    slip: f64,
}

/// Executes `trajectory` (camera-frame comb poses) on `hair`, whose head is at `pose`, then
/// applies plasticity and lets the touched strands settle.
pub fn execute(
    hair: &mut Hair,
    physics: &Physics,
    plasticity: f64,
    settle_iterations: usize,
    comb: &CombOptions,
    pose: &HeadPose,
    trajectory: &Trajectory,
    rng: &mut ChaCha8Rng,
) -> Result<StrokeReport, StageError> {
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
    // execution noise: one rigid offset for the whole stroke, and this stroke's slip
    let jitter_t = Vec3::new(normalish(rng), normalish(rng), normalish(rng)) * comb.jitter;
    let axis = Vec3::new(normalish(rng), normalish(rng), normalish(rng));
    let angle = comb.jitter_deg.to_radians() * normalish(rng);
    let jitter_r = if axis.norm() > 1e-9 {
        UnitQuaternion::from_scaled_axis(axis.normalize() * angle)
    } else {
        UnitQuaternion::identity()
    };
    let slip = (comb.slip * (0.5 + rng.gen::<f64>())).clamp(0.0, 0.95);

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
        reach: comb.reach / s,
        spacing: comb.spacing / s,
        contact_gap: comb.contact_gap / s,
        gap_pull: comb.gap_pull,
        slip,
    };
    let substep = comb.substep / s;
    let local: Vec<Isometry3<f64>> = trajectory
        .waypoints
        .iter()
        .map(|w| to_local(&w.camera))
        .collect();

    let mut report = StrokeReport::default();
    let mut touched = vec![false; hair.strands];
    let mut touched_list = Vec::new();
    let mut before: Vec<Vec<Vec3>> = Vec::new();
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
            let moved = (to.translation.vector - from.translation.vector).norm() * s;
            report.path_length += moved;
            if in_contact(&from, &tool) {
                report.contact_substeps += 1;
                report.contact_length += moved;
                carry(
                    hair,
                    &tool,
                    &from,
                    &to,
                    physics.clearance,
                    |i, hair: &Hair| {
                        if !touched[i] {
                            touched[i] = true;
                            touched_list.push(i);
                            before.push(hair.strand(i).to_vec());
                        }
                    },
                );
            }
            from = to;
        }
    }
    report.strands_touched = touched_list.len();
    // plasticity: the set moves by a share of what the comb changed, so settling does not
    // fold the gravity sag into the set stroke after stroke
    let n = hair.particles;
    for (&i, old) in touched_list.iter().zip(&before) {
        for j in 1..n {
            let idx = i * n + j;
            let change = hair.pos[idx] - old[j];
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

/// Moves the hair caught by the comb from pose `from` to pose `to`; `on_touch` is told of each
/// strand before its first particle moves.
fn carry(
    hair: &mut Hair,
    tool: &Tool,
    from: &Isometry3<f64>,
    to: &Isometry3<f64>,
    clearance: f64,
    mut on_touch: impl FnMut(usize, &Hair),
) {
    // bounds of the catching zone in the local frame
    let (mut lo, mut hi) = (Vec3::repeat(f64::MAX), Vec3::repeat(f64::MIN));
    for &x in &[-tool.half_width, tool.half_width] {
        for &y in &[-tool.reach, tool.reach] {
            for &z in &[-tool.tine_length, BELOW_TIPS] {
                let c = (from * nalgebra::Point3::new(x, y, z)).coords;
                lo = lo.inf(&c);
                hi = hi.sup(&c);
            }
        }
    }
    let inverse = from.inverse();
    let z_axis = to.rotation * Vec3::z();
    let x_axis = to.rotation * Vec3::x();
    let n = hair.particles;
    for i in 0..hair.strands {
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
        let s = &hair.pos[i * n..(i + 1) * n];
        if !s[1..].iter().any(|p| catch(tool, &inverse, p).is_some()) {
            continue;
        }
        on_touch(i, hair);
        let seg = hair.seg_len[i];
        let s = &mut hair.pos[i * n..(i + 1) * n];
        let (mut blo, mut bhi) = (s[0], s[0]);
        for j in 1..n {
            let mut p = s[j];
            if let Some(l) = catch(tool, &inverse, &p) {
                let carried = (to * l).coords;
                let mut d = carried - p;
                d -= z_axis * d.dot(&z_axis);
                p += d * (1.0 - tool.slip);
                // hair is drawn into the gap between the two tines it lies between
                let gap = ((l.x + tool.half_width) / tool.spacing).floor() + 0.5;
                let centre = gap * tool.spacing - tool.half_width;
                p += x_axis * ((centre - l.x) * tool.gap_pull);
            }
            s[j] = crate::hair::follow(&s[j - 1], p, seg, clearance);
            blo = blo.inf(&s[j]);
            bhi = bhi.sup(&s[j]);
        }
        hair.bounds[i] = (blo, bhi);
    }
}

/// The comb-frame position of `p` when the comb at `inverse⁻¹` catches it.
#[inline]
fn catch(tool: &Tool, inverse: &Isometry3<f64>, p: &Vec3) -> Option<nalgebra::Point3<f64>> {
    let l = inverse * nalgebra::Point3::from(*p);
    (l.x.abs() <= tool.half_width
        && l.y.abs() <= tool.reach
        && l.z >= -tool.tine_length
        && l.z <= BELOW_TIPS)
        .then_some(l)
}

/// How far beyond the tine tips (into the hair pressed under them) hair still counts as caught.
const BELOW_TIPS: f64 = 0.002;
