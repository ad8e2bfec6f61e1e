//! The `[trajectory]` and `[safety]` keys, their defaults (as TOML) and meaning, for
//! `hairloop list` and the experiments README.

use crate::config::{SafetyConfig, TrajectoryConfig, Transform};
use hairloop_api::OptionDoc;

fn num(v: f64) -> String {
    // TOML floats need a point
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.1}")
    } else {
        format!("{v}")
    }
}

fn array(v: &[f64; 3]) -> String {
    format!("[{}, {}, {}]", num(v[0]), num(v[1]), num(v[2]))
}

fn transform(t: &Transform) -> String {
    let mut parts = Vec::new();
    if let Some(xyz) = &t.xyz {
        parts.push(format!("xyz = {}", array(xyz)));
    }
    if let Some(rpy) = &t.rpy {
        parts.push(format!("rpy = {}", array(rpy)));
    }
    if let Some(m) = &t.matrix {
        let rows: Vec<String> = m
            .iter()
            .map(|r| format!("[{}]", r.map(num).join(", ")))
            .collect();
        parts.push(format!("matrix = [{}]", rows.join(", ")));
    }
    format!("{{ {} }}", parts.join(", "))
}

/// Every key of `[trajectory]`.
pub fn trajectory_options() -> Vec<OptionDoc> {
    let d = TrajectoryConfig::default();
    vec![
        OptionDoc::new("hole_fill_radius_px", &d.hole_fill_radius_px.to_string(), "a stroke pixel without depth takes the mean of the readings within this radius; none there refuses the stroke"),
        OptionDoc::new("ransac_band_px", &num(d.ransac_band_px), "half-width of the band around the stroke whose depth points feed RANSAC (paper eq. 8)"),
        OptionDoc::new("ransac_threshold_m", &num(d.ransac_threshold_m), "RANSAC inlier distance to the plane"),
        OptionDoc::new("ransac_iterations", &d.ransac_iterations.to_string(), "RANSAC 3-point samples (seeded per iteration and stroke)"),
        OptionDoc::new("ransac_min_inlier_fraction", &num(d.ransac_min_inlier_fraction), "fewest inliers, as a fraction of the band's points, for the plane to be used"),
        OptionDoc::new("max_surface_offset_m", &num(d.max_surface_offset_m), "stroke points whose depth is farther than this from the plane are taken on the plane"),
        OptionDoc::new("sample_spacing_m", &num(d.sample_spacing_m), "distance between consecutive contact poses"),
        OptionDoc::new("min_length_m", &num(d.min_length_m), "shorter strokes (in 3D) are refused"),
        OptionDoc::new("press_depth_m", &num(d.press_depth_m), "how far the comb presses past the measured surface, along tool +z"),
        OptionDoc::new("approach_height_m", &num(d.approach_height_m), "lift of the approach and retreat poses above the first and last contact, along tool -z"),
        OptionDoc::new("max_rotation_step_deg", &num(d.max_rotation_step_deg), "largest orientation change between consecutive poses (slerp spreads larger turns)"),
        OptionDoc::new("speed_m_s", &num(d.speed_m_s), "tool speed along the path"),
        OptionDoc::new("camera_to_base", &transform(&d.camera_to_base), "pose of the camera in the robot base frame: xyz (m) + rpy (degrees, R = Rz·Ry·Rx), or a row-major 4×4 matrix"),
        OptionDoc::new("tool_offset", &transform(&d.tool_offset), "pose of the comb's tine-tip frame in the flange frame (same forms)"),
    ]
}

/// Every key of `[safety]`.
pub fn safety_options() -> Vec<OptionDoc> {
    let d = SafetyConfig::default();
    vec![
        OptionDoc::new("workspace_min_m", &array(&d.workspace_min_m), "lower corner of the workspace box for the flange, base frame (myCobot 280 limits)"),
        OptionDoc::new("workspace_max_m", &array(&d.workspace_max_m), "upper corner of the workspace box"),
        OptionDoc::new("reach_center_m", &array(&d.reach_center_m), "centre of the reach sphere (the myCobot 280's shoulder), base frame"),
        OptionDoc::new("reach_radius_m", &num(d.reach_radius_m), "radius of the reach sphere the flange must stay in"),
        OptionDoc::new("max_speed_m_s", &num(d.max_speed_m_s), "faster trajectories are refused"),
        OptionDoc::new("max_step_m", &num(d.max_step_m), "longest move between consecutive contact poses"),
        OptionDoc::new("max_approach_m", &num(d.max_approach_m), "longest move between an approach/retreat pose and its contact pose"),
        OptionDoc::new("max_tilt_deg", &num(d.max_tilt_deg), "largest angle between the comb's z axis and the optical axis"),
        OptionDoc::new("face_keep_out", &d.face_keep_out.to_string(), "keep the comb out of the face below the brows (needs brow or eye landmarks)"),
        OptionDoc::new("face_margin_px", &num(d.face_margin_px), "how far above the brow line the face zone starts"),
        OptionDoc::new("comb_half_width_m", &num(d.comb_half_width_m), "half the width of the row of tines: both ends must stay out of the face"),
        OptionDoc::new("keep_out", "[]", "more boxes no flange pose may enter: [[safety.keep_out]] name, min_m, max_m (base frame)"),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(docs: &[OptionDoc]) -> String {
        docs.iter()
            .map(|o| format!("{} = {}\n", o.key, o.default))
            .collect()
    }

    #[test]
    fn documented_defaults_are_the_defaults_and_every_key_is_documented() {
        let t: TrajectoryConfig = toml::from_str(&table(&trajectory_options())).unwrap();
        assert_eq!(t, TrajectoryConfig::default());
        let s: SafetyConfig = toml::from_str(&table(&safety_options())).unwrap();
        assert_eq!(s, SafetyConfig::default());
        let keys = |v: toml::Value| -> Vec<String> {
            let mut k: Vec<String> = v.as_table().unwrap().keys().cloned().collect();
            k.sort();
            k
        };
        let sorted = |docs: Vec<OptionDoc>| {
            let mut k: Vec<String> = docs.into_iter().map(|o| o.key).collect();
            k.sort();
            k
        };
        assert_eq!(
            keys(toml::Value::try_from(TrajectoryConfig::default()).unwrap()),
            sorted(trajectory_options())
        );
        assert_eq!(
            keys(toml::Value::try_from(SafetyConfig::default()).unwrap()),
            sorted(safety_options())
        );
    }
}
