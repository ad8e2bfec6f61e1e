//! Options of world `sim` (strict serde, every field defaulted) and their range checks.

use crate::style::Style;
use hairloop_api::{parse_options, OptionDoc, StageError};
use serde::Deserialize;

/// All options of world `sim`. Nested tables (`hair`, `physics`, `comb`, `noise`, `view`,
/// `target_view`) group the parameters; every field has a default.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct WorldOptions {
    /// Hairstyle the hair starts in.
    pub initial: String,
    /// The experiment's target hairstyle.
    pub target: String,
    /// Target names for comparison panels (after the target itself).
    pub compare: Vec<String>,
    /// Image size in pixels.
    pub width: usize,
    pub height: usize,
    /// Focal length in image widths (1.3671875 × 512 = 700 px).
    pub focal: f64,
    pub hair: HairOptions,
    pub physics: PhysicsOptions,
    pub comb: CombOptions,
    pub noise: NoiseOptions,
    /// Head pose and appearance of the mannequin being styled.
    pub view: ViewOptions,
    /// Head pose and appearance the target images are rendered with.
    pub target_view: TargetViewOptions,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct HairOptions {
    pub strands: usize,
    pub particles: usize,
    /// Strand lengths in metres: roots at the hairline get `length_min`, at the crown `length_max`.
    pub length_min: f64,
    pub length_max: f64,
    /// Rendered width of one strand (a lock of hair), pixels.
    pub width_px: f64,
    /// Seed of the root layout: the same mannequin in every trial unless changed.
    pub layout_seed: u64,
    /// Per-trial random deviation of each strand of the initial style, degrees (seeded by the world seed).
    pub initial_noise_deg: f64,
    /// Relative brightness variation between strands.
    pub color_variation: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsOptions {
    /// Fraction of the way to the rest shape a particle moves per relaxation iteration.
    pub stiffness: f64,
    /// How far gravity makes a free particle sag below its rest position, metres.
    pub gravity_sag: f64,
    /// Fraction of tangential relaxation motion friction removes for particles on the scalp.
    pub friction: f64,
    /// After a stroke the rest shape moves this fraction of the way to the combed shape.
    pub plasticity: f64,
    /// Relaxation iterations after a stroke (and when the world is built: 4×).
    pub settle_iterations: usize,
    /// Least height of a hair particle above the scalp, metres.
    pub clearance: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CombOptions {
    /// Length of the row of tines, metres.
    pub width: f64,
    /// Length of each tine, metres: hair up to this far above the tine tips is caught.
    pub tine_length: f64,
    /// Distance between tines, metres.
    pub spacing: f64,
    /// Hair up to this far beyond the line of the tine tips is still caught, metres: soft tines
    /// bend onto the head (the paper's soft comb), so a comb tilted by a plane fit still combs.
    pub softness: f64,
    /// The comb touches the hair when its tine tips come this close to the scalp, metres.
    pub contact_gap: f64,
    /// Mean chance per centimetre of comb travel that a held strand slips out of the tines.
    pub slip: f64,
    /// How strongly caught hair is drawn into the gaps between tines (0..1 per substep).
    pub gap_pull: f64,
    /// Execution noise: standard deviation of a stroke's position offset, metres.
    pub jitter: f64,
    /// Execution noise: standard deviation of a stroke's rotation offset, degrees.
    pub jitter_deg: f64,
    /// Largest comb motion between two physics substeps, metres.
    pub substep: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseOptions {
    /// Standard deviation of RGB noise, 8-bit levels.
    pub rgb: f64,
    /// Standard deviation of depth noise, metres.
    pub depth: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ViewOptions {
    pub hair_color: [u8; 3],
    pub skin_color: [u8; 3],
    /// Direction from the head towards the light, camera frame (x right, y down, z forward).
    pub light: [f64; 3],
    /// Head shift from its default place (0, 0.015, 0.44) m, camera frame, metres.
    pub shift: [f64; 3],
    /// Head rotation [roll, yaw, pitch] in degrees.
    pub rotation_deg: [f64; 3],
    pub scale: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TargetViewOptions {
    /// Render targets with the mannequin's own colours and light (`view`).
    pub same_appearance: bool,
    /// Render targets with the mannequin's own head pose (`view`).
    pub same_pose: bool,
    pub hair_color: [u8; 3],
    pub skin_color: [u8; 3],
    pub light: [f64; 3],
    pub shift: [f64; 3],
    pub rotation_deg: [f64; 3],
    pub scale: f64,
}

impl Default for WorldOptions {
    fn default() -> Self {
        WorldOptions {
            initial: "natural".into(),
            target: "part-5-5".into(),
            compare: vec!["natural".into(), "part-5-5".into(), "part-7-3".into()],
            width: 512,
            height: 512,
            focal: 1.3671875,
            hair: HairOptions::default(),
            physics: PhysicsOptions::default(),
            comb: CombOptions::default(),
            noise: NoiseOptions::default(),
            view: ViewOptions::default(),
            target_view: TargetViewOptions::default(),
        }
    }
}

impl Default for HairOptions {
    fn default() -> Self {
        HairOptions {
            strands: 600,
            particles: 24,
            length_min: 0.05,
            length_max: 0.10,
            width_px: 2.0,
            layout_seed: 1,
            initial_noise_deg: 4.0,
            color_variation: 0.25,
        }
    }
}

impl Default for PhysicsOptions {
    fn default() -> Self {
        PhysicsOptions {
            stiffness: 0.2,
            gravity_sag: 0.0015,
            friction: 0.3,
            plasticity: 0.9,
            settle_iterations: 30,
            clearance: 0.0005,
        }
    }
}

impl Default for CombOptions {
    fn default() -> Self {
        CombOptions {
            width: 0.03,
            tine_length: 0.015,
            spacing: 0.003,
            softness: 0.006,
            contact_gap: 0.006,
            slip: 0.04,
            gap_pull: 0.15,
            jitter: 0.001,
            jitter_deg: 2.0,
            substep: 0.001,
        }
    }
}

impl Default for NoiseOptions {
    fn default() -> Self {
        NoiseOptions {
            rgb: 3.0,
            depth: 0.0005,
        }
    }
}

impl Default for ViewOptions {
    fn default() -> Self {
        ViewOptions {
            hair_color: [92, 62, 40],
            skin_color: [228, 186, 158],
            light: [-0.35, -0.6, -1.0],
            shift: [0.0, 0.0, 0.0],
            rotation_deg: [0.0, 0.0, 0.0],
            scale: 1.0,
        }
    }
}

impl Default for TargetViewOptions {
    fn default() -> Self {
        TargetViewOptions {
            same_appearance: false,
            same_pose: false,
            hair_color: [52, 36, 26],
            skin_color: [210, 166, 136],
            light: [0.45, -0.55, -1.0],
            shift: [0.012, 0.01, 0.03],
            rotation_deg: [6.0, 4.0, 0.0],
            scale: 0.95,
        }
    }
}

/// The documented options, defaults written as TOML.
pub fn world_option_docs() -> Vec<OptionDoc> {
    let d = |k: &str, v: &str, doc: &str| OptionDoc::new(k, v, doc);
    vec![
        d("initial", "\"natural\"", "hairstyle the hair starts in"),
        d("target", "\"part-5-5\"", "the experiment's target hairstyle (natural, part-5-5, part-7-3, part-A-B, part:F, swept-left, swept-right)"),
        d("compare", "[\"natural\", \"part-5-5\", \"part-7-3\"]", "more target names for comparison panels"),
        d("width", "512", "image width, pixels"),
        d("height", "512", "image height, pixels"),
        d("focal", "1.3671875", "focal length in image widths (700 px at 512)"),
        d("hair.strands", "600", "number of front hair strands"),
        d("hair.particles", "24", "particles per strand (root included)"),
        d("hair.length_min", "0.05", "strand length at the hairline, metres"),
        d("hair.length_max", "0.10", "strand length at the crown, metres"),
        d("hair.width_px", "2.0", "rendered strand width, pixels"),
        d("hair.layout_seed", "1", "seed of the root layout (the same mannequin in every trial)"),
        d("hair.initial_noise_deg", "4.0", "per-trial random deviation of the initial style's strands, degrees"),
        d("hair.color_variation", "0.25", "relative brightness variation between strands"),
        d("physics.stiffness", "0.2", "pull towards the rest shape per relaxation iteration (0..1]"),
        d("physics.gravity_sag", "0.0015", "sag of a free particle under gravity, metres"),
        d("physics.friction", "0.3", "share of tangential relaxation motion friction removes on the scalp [0, 1]"),
        d("physics.plasticity", "0.9", "share of the combed change the rest shape keeps after a stroke [0, 1]"),
        d("physics.settle_iterations", "30", "relaxation iterations after each stroke"),
        d("physics.clearance", "0.0005", "least height of hair above the scalp, metres"),
        d("comb.width", "0.03", "length of the row of tines, metres"),
        d("comb.tine_length", "0.015", "tine length, metres"),
        d("comb.spacing", "0.003", "distance between tines, metres"),
        d("comb.softness", "0.006", "hair up to this far beyond the tine tips is still caught (soft tines), metres"),
        d("comb.contact_gap", "0.006", "the comb touches the hair when its tips are this close to the scalp, metres"),
        d("comb.slip", "0.04", "mean chance per centimetre of travel that a held strand slips out of the tines [0, 0.9]"),
        d("comb.gap_pull", "0.15", "how strongly caught hair is drawn between the tines [0, 1]"),
        d("comb.jitter", "0.001", "execution noise: std. dev. of a stroke's position offset, metres"),
        d("comb.jitter_deg", "2.0", "execution noise: std. dev. of a stroke's rotation offset, degrees"),
        d("comb.substep", "0.001", "largest comb motion per physics substep, metres"),
        d("noise.rgb", "3.0", "camera noise, std. dev. in 8-bit levels"),
        d("noise.depth", "0.0005", "depth noise, std. dev., metres"),
        d("view.hair_color", "[92, 62, 40]", "hair colour of the mannequin, RGB"),
        d("view.skin_color", "[228, 186, 158]", "skin colour of the mannequin, RGB"),
        d("view.light", "[-0.35, -0.6, -1.0]", "direction towards the light, camera frame"),
        d("view.shift", "[0.0, 0.0, 0.0]", "head shift from (0, 0.015, 0.44) m, camera frame"),
        d("view.rotation_deg", "[0.0, 0.0, 0.0]", "head [roll, yaw, pitch], degrees"),
        d("view.scale", "1.0", "head scale"),
        d("target_view.same_appearance", "false", "render targets with `view`'s colours and light"),
        d("target_view.same_pose", "false", "render targets with `view`'s head pose"),
        d("target_view.hair_color", "[52, 36, 26]", "target hair colour, RGB"),
        d("target_view.skin_color", "[210, 166, 136]", "target skin colour, RGB"),
        d("target_view.light", "[0.45, -0.55, -1.0]", "target light direction"),
        d("target_view.shift", "[0.012, 0.01, 0.03]", "target head shift, metres"),
        d("target_view.rotation_deg", "[6.0, 4.0, 0.0]", "target head [roll, yaw, pitch], degrees"),
        d("target_view.scale", "0.95", "target head scale"),
    ]
}

fn check(ok: bool, key: &str, msg: impl FnOnce() -> String) -> Result<(), StageError> {
    if ok {
        Ok(())
    } else {
        Err(StageError::option(key, msg()))
    }
}

fn in_range(v: f64, lo: f64, hi: f64, key: &str, unit: &str) -> Result<(), StageError> {
    check(v.is_finite() && v >= lo && v <= hi, key, || {
        format!("must be between {lo} and {hi}{unit}, got {v}")
    })
}

fn direction(v: [f64; 3], key: &str) -> Result<(), StageError> {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    check(n.is_finite() && n > 1e-9, key, || {
        format!("must be a non-zero finite direction, got {v:?}")
    })
}

fn pose(shift: [f64; 3], rot: [f64; 3], scale: f64, at: &str) -> Result<(), StageError> {
    for (i, s) in shift.iter().enumerate() {
        in_range(*s, -0.1, 0.1, &format!("{at}.shift[{i}]"), " m")?;
    }
    for (i, r) in rot.iter().enumerate() {
        in_range(
            *r,
            -30.0,
            30.0,
            &format!("{at}.rotation_deg[{i}]"),
            " degrees",
        )?;
    }
    in_range(scale, 0.7, 1.3, &format!("{at}.scale"), "")
}

impl WorldOptions {
    /// Parses and range-checks an options table.
    pub fn parse(table: &toml::Table) -> Result<WorldOptions, StageError> {
        let o: WorldOptions = parse_options(table)?;
        o.check()?;
        Ok(o)
    }

    /// Range checks, naming the offending key.
    pub fn check(&self) -> Result<(), StageError> {
        Style::parse(&self.initial).map_err(|m| StageError::option("initial", m))?;
        Style::parse(&self.target).map_err(|m| StageError::option("target", m))?;
        for (i, c) in self.compare.iter().enumerate() {
            Style::parse(c).map_err(|m| StageError::option(format!("compare[{i}]"), m))?;
        }
        check((64..=4096).contains(&self.width), "width", || {
            format!("must be 64..=4096 pixels, got {}", self.width)
        })?;
        check((64..=4096).contains(&self.height), "height", || {
            format!("must be 64..=4096 pixels, got {}", self.height)
        })?;
        in_range(self.focal, 0.3, 5.0, "focal", " image widths")?;
        let h = &self.hair;
        check((1..=20_000).contains(&h.strands), "hair.strands", || {
            format!("must be 1..=20000, got {}", h.strands)
        })?;
        check((3..=200).contains(&h.particles), "hair.particles", || {
            format!("must be 3..=200, got {}", h.particles)
        })?;
        in_range(h.length_min, 0.01, 0.3, "hair.length_min", " m")?;
        in_range(
            h.length_max,
            h.length_min,
            0.3,
            "hair.length_max",
            " m (and ≥ hair.length_min)",
        )?;
        in_range(h.width_px, 0.5, 8.0, "hair.width_px", " px")?;
        in_range(
            h.initial_noise_deg,
            0.0,
            45.0,
            "hair.initial_noise_deg",
            " degrees",
        )?;
        in_range(h.color_variation, 0.0, 0.9, "hair.color_variation", "")?;
        let p = &self.physics;
        in_range(p.stiffness, 0.001, 1.0, "physics.stiffness", "")?;
        in_range(p.gravity_sag, 0.0, 0.02, "physics.gravity_sag", " m")?;
        in_range(p.friction, 0.0, 1.0, "physics.friction", "")?;
        in_range(p.plasticity, 0.0, 1.0, "physics.plasticity", "")?;
        check(
            p.settle_iterations <= 10_000,
            "physics.settle_iterations",
            || format!("must be at most 10000, got {}", p.settle_iterations),
        )?;
        in_range(p.clearance, 0.0, 0.005, "physics.clearance", " m")?;
        let c = &self.comb;
        in_range(c.width, 0.002, 0.15, "comb.width", " m")?;
        in_range(c.tine_length, 0.002, 0.05, "comb.tine_length", " m")?;
        in_range(
            c.spacing,
            0.0005,
            c.width,
            "comb.spacing",
            " m (and ≤ comb.width)",
        )?;
        in_range(c.softness, 0.0, 0.02, "comb.softness", " m")?;
        in_range(c.contact_gap, 0.0, 0.03, "comb.contact_gap", " m")?;
        in_range(c.slip, 0.0, 0.9, "comb.slip", "")?;
        in_range(c.gap_pull, 0.0, 1.0, "comb.gap_pull", "")?;
        in_range(c.jitter, 0.0, 0.02, "comb.jitter", " m")?;
        in_range(c.jitter_deg, 0.0, 20.0, "comb.jitter_deg", " degrees")?;
        in_range(c.substep, 0.0002, 0.01, "comb.substep", " m")?;
        in_range(self.noise.rgb, 0.0, 50.0, "noise.rgb", " levels")?;
        in_range(self.noise.depth, 0.0, 0.02, "noise.depth", " m")?;
        let v = &self.view;
        direction(v.light, "view.light")?;
        pose(v.shift, v.rotation_deg, v.scale, "view")?;
        let t = &self.target_view;
        direction(t.light, "target_view.light")?;
        pose(t.shift, t.rotation_deg, t.scale, "target_view")?;
        Ok(())
    }
}

/// Options of arm `sim`: none yet (comb and noise live with the world, which owns the scene);
/// the table must be empty so that typos are caught.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ArmOptions {}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(s: &str) -> toml::Table {
        toml::from_str(s).unwrap()
    }

    #[test]
    fn defaults_parse_and_docs_cover_every_default() {
        assert_eq!(
            WorldOptions::parse(&table("")).unwrap(),
            WorldOptions::default()
        );
        // every documented default parses back to the default value
        for doc in world_option_docs() {
            let (head, key) = match doc.key.split_once('.') {
                Some((h, k)) => (Some(h), k),
                None => (None, doc.key.as_str()),
            };
            let text = match head {
                Some(h) => format!("[{h}]\n{key} = {}", doc.default),
                None => format!("{key} = {}", doc.default),
            };
            let parsed =
                WorldOptions::parse(&table(&text)).unwrap_or_else(|e| panic!("{}: {e}", doc.key));
            assert_eq!(parsed, WorldOptions::default(), "{}", doc.key);
        }
    }

    #[test]
    fn bad_values_name_their_key() {
        let cases = [
            ("target = \"mohawk\"", "target"),
            ("compare = [\"natural\", \"nope\"]", "compare[1]"),
            ("[comb]\nwidth = -1.0", "comb.width"),
            ("[physics]\nplasticity = 2.0", "physics.plasticity"),
            ("[hair]\nstrandz = 3", ""),
            ("[view]\nlight = [0.0, 0.0, 0.0]", "view.light"),
            ("[target_view]\nscale = 3.0", "target_view.scale"),
        ];
        for (text, key) in cases {
            match WorldOptions::parse(&table(text)) {
                Err(StageError::Options { key: k, message }) => {
                    if key.is_empty() {
                        assert!(message.contains("strandz"), "{message}");
                    } else {
                        assert_eq!(k, key, "{text}: {message}");
                    }
                }
                other => panic!("{text}: {other:?}"),
            }
        }
    }
}
