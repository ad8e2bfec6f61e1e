//! Options of world `sim` (declared once: defaults, ranges and docs) and of arm `sim`.

use crate::style::Style;
use hairloop_api::options::{group, not_above, not_below, within, Accepts};
use hairloop_api::NoOptions;

hairloop_api::options! {
    /// All options of world `sim`. Nested tables (`hair`, `physics`, `comb`, `noise`, `view`,
    /// `target_view`) group the parameters; every field has a default.
    pub struct WorldOptions {
        /// hairstyle the hair starts in
        initial: String = "natural".into(), STYLE;
        /// the experiment's target hairstyle (natural, part-5-5, part-7-3, part-A-B, part:F, swept-left, swept-right)
        target: String = "part-5-5".into(), STYLE;
        /// more target names for comparison panels
        compare: Vec<String> = vec!["natural".into(), "part-5-5".into(), "part-7-3".into()], STYLES;
        /// image width, pixels
        width: usize = 512, within(64.0, 4096.0);
        /// image height, pixels
        height: usize = 512, within(64.0, 4096.0);
        /// focal length in image widths (700 px at 512)
        focal: f64 = 1.3671875, within(0.3, 5.0);
        /// give planning the simulator's root map (arc length from the root) to tell a traced strand's root end; false: the upward rule a camera's frames get
        root_map: bool = true;
        /// front hair
        hair: HairOptions = HairOptions::default(), group::<HairOptions>();
        /// quasi-static physics
        physics: PhysicsOptions = PhysicsOptions::default(), group::<PhysicsOptions>();
        /// the comb arm `sim` moves
        comb: CombOptions = CombOptions::default(), group::<CombOptions>();
        /// camera noise
        noise: NoiseOptions = NoiseOptions::default(), group::<NoiseOptions>();
        /// head pose and appearance of the mannequin being styled
        view: ViewOptions = ViewOptions::default(), group::<ViewOptions>();
        /// head pose and appearance the target images are rendered with
        target_view: TargetViewOptions = TargetViewOptions::default(), group::<TargetViewOptions>();
    }
}

hairloop_api::options! {
    /// `[world.hair]`.
    pub struct HairOptions {
        /// number of front hair strands
        strands: usize = 600, within(1.0, 20_000.0);
        /// particles per strand (root included)
        particles: usize = 24, within(3.0, 200.0);
        /// strand length at the hairline, metres
        length_min: f64 = 0.05, within(0.01, 0.3);
        /// strand length at the crown, metres (≥ length_min)
        length_max: f64 = 0.10, within(0.01, 0.3);
        /// rendered strand width, pixels
        width_px: f64 = 2.0, within(0.5, 8.0);
        /// seed of the root layout (the same mannequin in every trial)
        layout_seed: u64 = 1;
        /// per-trial random deviation of the initial style's strands, degrees
        initial_noise_deg: f64 = 4.0, within(0.0, 45.0);
        /// relative brightness variation between strands
        color_variation: f64 = 0.25, within(0.0, 0.9);
        /// hairline raised (positive) or lowered from the mannequin's, radians of elevation
        hairline: f64 = 0.0, within(-0.15, 0.15);
        /// tilt of the fibres' cuticle scales, degrees: 0 shades a strand the same both ways along it (one highlight lobe, Kajiya–Kay); real hair's 2.5–5° shift its white reflection towards the root by twice the tilt and add a hair-coloured one, wider and fainter, three times the tilt towards the tip (Marschner et al. 2003's R and TRT lobes): the one cue in a render of which way a strand runs
        cuticle_tilt_deg: f64 = 0.0, within(0.0, 10.0);
    }
    check_together = |h: &HairOptions| {
        not_below("length_max", h.length_max, "length_min", h.length_min)
    };
}

hairloop_api::options! {
    /// `[world.physics]`.
    pub struct PhysicsOptions {
        /// pull towards the rest shape per relaxation iteration
        stiffness: f64 = 0.2, within(0.001, 1.0);
        /// sag of a free particle under gravity, metres
        gravity_sag: f64 = 0.0015, within(0.0, 0.02);
        /// share of tangential relaxation motion friction removes on the scalp
        friction: f64 = 0.3, within(0.0, 1.0);
        /// share of the combed change the rest shape keeps after a stroke
        plasticity: f64 = 0.9, within(0.0, 1.0);
        /// relaxation iterations after each stroke (and 4× when the world is built)
        settle_iterations: usize = 30, within(0.0, 10_000.0);
        /// least height of hair above the scalp, metres
        clearance: f64 = 0.0005, within(0.0, 0.005);
    }
}

hairloop_api::options! {
    /// `[world.comb]`.
    pub struct CombOptions {
        /// length of the row of tines, metres
        width: f64 = 0.03, within(0.002, 0.15);
        /// tine length, metres: hair up to this far above the tine tips is caught
        tine_length: f64 = 0.015, within(0.002, 0.05);
        /// distance between tines, metres (≤ width)
        spacing: f64 = 0.003, within(0.0005, 0.15);
        /// hair up to this far beyond the tine tips is still caught (soft tines bend onto the head, so a comb tilted by a plane fit still combs), metres
        softness: f64 = 0.006, within(0.0, 0.02);
        /// the comb touches the hair when its tips are this close to the scalp, metres
        contact_gap: f64 = 0.006, within(0.0, 0.03);
        /// mean chance per centimetre of travel that a held strand slips out of the tines
        slip: f64 = 0.04, within(0.0, 0.9);
        /// how strongly caught hair is drawn between the tines
        gap_pull: f64 = 0.15, within(0.0, 1.0);
        /// execution noise: std. dev. of a stroke's position offset, metres
        jitter: f64 = 0.001, within(0.0, 0.02);
        /// execution noise: std. dev. of a stroke's rotation offset, degrees
        jitter_deg: f64 = 2.0, within(0.0, 20.0);
        /// largest comb motion per physics substep, metres
        substep: f64 = 0.001, within(0.0002, 0.01);
    }
    check_together = |c: &CombOptions| not_above("spacing", c.spacing, "width", c.width);
}

hairloop_api::options! {
    /// `[world.noise]`.
    pub struct NoiseOptions {
        /// camera noise, std. dev. in 8-bit levels
        rgb: f64 = 3.0, within(0.0, 50.0);
        /// depth noise, std. dev., metres
        depth: f64 = 0.0005, within(0.0, 0.02);
    }
}

hairloop_api::options! {
    /// `[world.view]`: head pose and appearance of the mannequin being styled.
    pub struct ViewOptions {
        /// hair colour of the mannequin, RGB
        hair_color: [u8; 3] = [92, 62, 40];
        /// skin colour of the mannequin, RGB
        skin_color: [u8; 3] = [228, 186, 158];
        /// direction towards the light, camera frame (x right, y down, z forward)
        light: [f64; 3] = [-0.35, -0.6, -1.0], DIRECTION;
        /// head shift from (0, 0.015, 0.44) m, camera frame, metres
        shift: [f64; 3] = [0.0, 0.0, 0.0], within(-0.1, 0.1);
        /// head [roll, yaw, pitch], degrees
        rotation_deg: [f64; 3] = [0.0, 0.0, 0.0], within(-30.0, 30.0);
        /// head scale
        scale: f64 = 1.0, within(0.7, 1.3);
    }
}

hairloop_api::options! {
    /// `[world.target_view]`: head pose and appearance the target images are rendered with.
    pub struct TargetViewOptions {
        /// render targets with `view`'s colours and light
        same_appearance: bool = false;
        /// render targets with `view`'s head pose
        same_pose: bool = false;
        /// the target is the mannequin's own hair in the target style (not another head)
        same_head: bool = false;
        /// another head: its root layout seed
        layout_seed: u64 = 2;
        /// another head: its number of front hair strands
        strands: usize = 520, within(1.0, 20_000.0);
        /// another head: strand length at its hairline, metres
        length_min: f64 = 0.06, within(0.01, 0.3);
        /// another head: strand length at its crown, metres (≥ length_min)
        length_max: f64 = 0.11, within(0.01, 0.3);
        /// another head: its hairline raised (positive) or lowered from the mannequin's, radians
        hairline: f64 = 0.04, within(-0.15, 0.15);
        /// target hair colour, RGB
        hair_color: [u8; 3] = [52, 36, 26];
        /// target skin colour, RGB
        skin_color: [u8; 3] = [210, 166, 136];
        /// target light direction
        light: [f64; 3] = [0.45, -0.55, -1.0], DIRECTION;
        /// target head shift, metres
        shift: [f64; 3] = [0.012, 0.01, 0.03], within(-0.1, 0.1);
        /// target head [roll, yaw, pitch], degrees
        rotation_deg: [f64; 3] = [6.0, 4.0, 0.0], within(-30.0, 30.0);
        /// target head scale
        scale: f64 = 0.95, within(0.7, 1.3);
    }
    check_together = |t: &TargetViewOptions| {
        not_below("length_max", t.length_max, "length_min", t.length_min)
    };
}

impl WorldOptions {
    /// The hair of the head the targets show: the mannequin's own with `target_view.same_head`,
    /// else another head (its own layout, count, lengths and hairline; strand build, width and
    /// colour variation as the mannequin's).
    pub fn target_hair(&self) -> HairOptions {
        let t = &self.target_view;
        if t.same_head {
            return self.hair.clone();
        }
        HairOptions {
            layout_seed: t.layout_seed,
            strands: t.strands,
            length_min: t.length_min,
            length_max: t.length_max,
            hairline: t.hairline,
            ..self.hair.clone()
        }
    }
}

/// A hairstyle name ([`Style::parse`]).
const STYLE: Accepts = Accepts::Rule {
    check: |v| v.as_str().map_or(Ok(()), |s| Style::parse(s).map(|_| ())),
    describe: "a hairstyle",
};

/// A list of hairstyle names.
const STYLES: Accepts = Accepts::Rule {
    check: |v| {
        for (i, s) in v.as_array().into_iter().flatten().enumerate() {
            if let Some(name) = s.as_str() {
                Style::parse(name).map_err(|m| format!("entry {i}: {m}"))?;
            }
        }
        Ok(())
    },
    describe: "hairstyles",
};

/// A direction: three finite numbers, not all zero.
const DIRECTION: Accepts = Accepts::Rule {
    check: |v| {
        let xs: Vec<f64> = v
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|x| x.as_float())
            .collect();
        let n = xs.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n.is_finite() && n > 1e-9 {
            Ok(())
        } else {
            Err(format!("must be a non-zero finite direction, got {v}"))
        }
    },
    describe: "a non-zero direction",
};

/// Options of arm `sim`: none yet (comb and noise live with the world, which owns the scene);
/// the table must be empty so that typos are caught.
pub type ArmOptions = NoOptions;

#[cfg(test)]
mod tests {
    use super::*;
    use hairloop_api::{Options, StageError};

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
        for doc in WorldOptions::docs() {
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
            ("compare = [\"natural\", \"nope\"]", "compare"),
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
