//! Aligners (paper eq. 1): the similarity taking TARGET pixel coordinates to CURRENT pixel
//! coordinates. `landmarks` fits it to corresponding face landmarks by least squares (Umeyama);
//! `none` is the identity, for targets already shot from the same pose.

use hairloop_api::options::within;
pub use hairloop_api::similarity::{fit_similarity, rms_residual};
use hairloop_api::{
    Aligner, Factory, Landmarks, NoOptions, Observation, Plugin, PluginInfo, Similarity,
    StageError, StageKind, Vec2,
};

hairloop_api::options! {
    /// Options of aligner `landmarks`.
    pub struct LandmarkOptions {
        /// landmark names to use, e.g. ["left_eye", "right_eye", "nose_tip"]; empty = all names both frames have
        names: Vec<String> = Vec::new();
        /// fewest common landmarks accepted (a similarity needs two point pairs)
        min_points: usize = 2, within(2.0, 1000.0);
        /// largest accepted RMS fit residual in current-image pixels (a worse fit means the landmark sets do not correspond); 0 = no limit
        max_rms_px: f64 = 0.0, within(0.0, 1e6);
    }
    check_together = |o: &LandmarkOptions| {
        if !o.names.is_empty() && o.names.len() < o.min_points {
            return Err(StageError::option(
                "names",
                format!("lists {} names but min_points is {}", o.names.len(), o.min_points),
            ));
        }
        Ok(())
    };
}

/// Aligner `landmarks`.
#[derive(Debug, Clone)]
pub struct LandmarkAligner {
    options: LandmarkOptions,
}

impl LandmarkAligner {
    pub fn new(options: LandmarkOptions) -> Result<Self, StageError> {
        hairloop_api::Options::validate(&options)?;
        Ok(LandmarkAligner { options })
    }

    /// The (target, current) point pairs the options select.
    fn pairs(
        &self,
        target: &Landmarks,
        current: &Landmarks,
    ) -> Result<Vec<(Vec2, Vec2)>, StageError> {
        if self.options.names.is_empty() {
            let pairs: Vec<_> = target
                .correspondences(current)
                .into_iter()
                .map(|(_, t, c)| (t, c))
                .collect();
            if pairs.len() < self.options.min_points {
                return Err(StageError::input(format!(
                    "aligner `landmarks`: the target and current frames share {} landmark \
                     name(s) ({}), fewer than min_points = {}",
                    pairs.len(),
                    common_names(target, current).join(", "),
                    self.options.min_points
                )));
            }
            return Ok(pairs);
        }
        let mut pairs = Vec::new();
        for name in &self.options.names {
            let t = target
                .get(name)
                .ok_or_else(|| missing(name, "target", target))?;
            let c = current
                .get(name)
                .ok_or_else(|| missing(name, "current", current))?;
            pairs.push((t, c));
        }
        Ok(pairs)
    }
}

fn common_names(a: &Landmarks, b: &Landmarks) -> Vec<String> {
    a.correspondences(b)
        .into_iter()
        .map(|(n, _, _)| n)
        .collect()
}

fn missing(name: &str, which: &str, set: &Landmarks) -> StageError {
    let have: Vec<&str> = set.points.keys().map(String::as_str).collect();
    StageError::input(format!(
        "aligner `landmarks`: landmark `{name}` is missing from the {which} frame (it has: {})",
        if have.is_empty() {
            "none".to_string()
        } else {
            have.join(", ")
        }
    ))
}

/// The largest factor between the two faces' sizes a landmark alignment accepts.
const MAX_SCALE: f64 = 20.0;

impl Aligner for LandmarkAligner {
    fn align(
        &mut self,
        target: &Observation,
        current: &Observation,
    ) -> Result<Similarity, StageError> {
        let hint = "give the frame landmarks (the simulator does; for a photo, a landmarks JSON \
                    file beside it) or use aligner `haar`";
        let t = target.landmarks.as_ref().ok_or_else(|| {
            StageError::input(format!(
                "aligner `landmarks`: the target has no landmarks; {hint}"
            ))
        })?;
        let c = current.landmarks.as_ref().ok_or_else(|| {
            StageError::input(format!(
                "aligner `landmarks`: the current frame has no landmarks; {hint}"
            ))
        })?;
        let pairs = self.pairs(t, c)?;
        if pairs.iter().any(|(a, b)| {
            !(a.x.is_finite() && a.y.is_finite() && b.x.is_finite() && b.y.is_finite())
        }) {
            return Err(StageError::input(
                "aligner `landmarks`: a landmark coordinate is not a finite number",
            ));
        }
        let fit = fit_similarity(&pairs).ok_or_else(|| {
            // the fit fails when either set has no extent: name the one that has none
            let spread = |side: &dyn Fn(&(Vec2, Vec2)) -> Vec2| {
                let mean = pairs.iter().map(side).sum::<Vec2>() / pairs.len() as f64;
                pairs
                    .iter()
                    .map(|p| (side(p) - mean).norm())
                    .fold(0.0, f64::max)
            };
            let which = if spread(&|p| p.0) < 1e-6 {
                "the target's"
            } else if spread(&|p| p.1) < 1e-6 {
                "the current frame's"
            } else {
                "the two frames'"
            };
            StageError::input(format!(
                "aligner `landmarks`: {which} landmarks coincide (or mirror each other), so no \
                 similarity fits them"
            ))
        })?;
        // a face cannot be a twentieth or twenty times the other's size in one set-up
        let scale = fit.scaling();
        if !(1.0 / MAX_SCALE..=MAX_SCALE).contains(&scale) {
            return Err(StageError::input(format!(
                "aligner `landmarks`: the landmarks would scale the target by {scale:.3e}, \
                 beyond 1/{MAX_SCALE}–{MAX_SCALE}: the two sets cannot be one face's"
            )));
        }
        let rms = rms_residual(&fit, &pairs);
        if self.options.max_rms_px > 0.0 && rms > self.options.max_rms_px {
            return Err(StageError::input(format!(
                "aligner `landmarks`: the best similarity leaves an RMS residual of {rms:.2} px, \
                 above max_rms_px = {}; the landmark sets probably do not correspond",
                self.options.max_rms_px
            )));
        }
        Ok(fit)
    }
}

/// Aligner `none`: the identity, for a target shot from the current camera and head pose.
/// It still refuses frames of different sizes, where the identity cannot be meant.
#[derive(Debug, Default)]
pub struct IdentityAligner;

impl Aligner for IdentityAligner {
    fn align(
        &mut self,
        target: &Observation,
        current: &Observation,
    ) -> Result<Similarity, StageError> {
        if !target.rgb.same_size(&current.rgb) {
            return Err(StageError::input(format!(
                "aligner `none`: the target is {}x{} and the current frame {}x{}; \
                 use aligner `landmarks` or `haar` to map one onto the other",
                target.rgb.width(),
                target.rgb.height(),
                current.rgb.width(),
                current.rgb.height()
            )));
        }
        Ok(Similarity::identity())
    }
}

/// The plugins of this crate: aligners `landmarks` and `none`.
pub fn plugins() -> Vec<Plugin> {
    let version = env!("CARGO_PKG_VERSION");
    vec![
        Plugin::new(
            PluginInfo::new(
                "landmarks",
                StageKind::Aligner,
                "least-squares similarity (Umeyama) from corresponding face landmarks",
                version,
            ),
            Factory::Aligner,
            |o: LandmarkOptions, _| Ok(Box::new(LandmarkAligner::new(o)?) as Box<dyn Aligner>),
        ),
        Plugin::new(
            PluginInfo::new(
                "none",
                StageKind::Aligner,
                "identity: the target already matches the current camera and pose",
                version,
            ),
            Factory::Aligner,
            |_: NoOptions, _| Ok(Box::new(IdentityAligner) as Box<dyn Aligner>),
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use hairloop_api::nalgebra::{Point2, Vector2};
    use hairloop_api::{Grid, Intrinsics, RootHint};

    fn observation(landmarks: Option<Landmarks>, size: usize) -> Observation {
        Observation {
            rgb: Grid::new(size, size, [0, 0, 0]),
            depth: Grid::new(size, size, 0.4),
            intrinsics: Intrinsics {
                fx: 500.0,
                fy: 500.0,
                cx: size as f64 / 2.0,
                cy: size as f64 / 2.0,
                width: size,
                height: size,
            },
            landmarks,
            supplied_mask: None,
            ground_truth: None,
            root_hint: RootHint::Up,
        }
    }

    fn face() -> Landmarks {
        let mut l = Landmarks::default();
        l.insert(Landmarks::LEFT_EYE, Vec2::new(210.0, 240.0));
        l.insert(Landmarks::RIGHT_EYE, Vec2::new(300.0, 238.0));
        l.insert(Landmarks::NOSE_TIP, Vec2::new(256.0, 290.0));
        l.insert(Landmarks::MOUTH_LEFT, Vec2::new(225.0, 330.0));
        l.insert(Landmarks::MOUTH_RIGHT, Vec2::new(287.0, 331.0));
        l
    }

    fn moved(l: &Landmarks, t: &Similarity, noise: f64) -> Landmarks {
        let mut out = Landmarks::default();
        for (i, (name, p)) in l.points.iter().enumerate() {
            let q = t.transform_point(&Point2::new(p[0], p[1]));
            // deterministic small jitter
            let (jx, jy) = (
                noise * (i as f64 * 2.3).sin(),
                noise * (i as f64 * 1.7).cos(),
            );
            out.insert(name, Vec2::new(q.x + jx, q.y + jy));
        }
        out
    }

    #[test]
    fn recovers_a_known_shift_rotation_and_scale() {
        let truth = Similarity::new(Vector2::new(-14.0, 9.5), 0.12, 1.15);
        let target = face();
        let current = moved(&target, &truth, 0.0);
        let mut aligner = LandmarkAligner::new(LandmarkOptions::default()).unwrap();
        let fit = aligner
            .align(
                &observation(Some(target.clone()), 512),
                &observation(Some(current.clone()), 512),
            )
            .unwrap();
        for (name, p) in &target.points {
            let got = fit.transform_point(&Point2::new(p[0], p[1]));
            let want = current.get(name).unwrap();
            assert!((got.coords - want).norm() < 1e-6, "{name}");
        }
        assert!((fit.scaling() - 1.15).abs() < 1e-9);
        assert!((fit.isometry.rotation.angle() - 0.12).abs() < 1e-9);
    }

    #[test]
    fn noisy_landmarks_fit_within_their_noise() {
        let truth = Similarity::new(Vector2::new(20.0, -5.0), -0.3, 0.8);
        let target = face();
        let current = moved(&target, &truth, 1.0);
        let pairs: Vec<_> = target
            .correspondences(&current)
            .into_iter()
            .map(|(_, a, b)| (a, b))
            .collect();
        let fit = fit_similarity(&pairs).unwrap();
        assert!(rms_residual(&fit, &pairs) < 1.5);
        for (a, _) in &pairs {
            let p = Point2::from(*a);
            assert!((fit.transform_point(&p) - truth.transform_point(&p)).norm() < 2.0);
        }
    }

    #[test]
    fn selected_names_are_used_and_missing_ones_named() {
        let truth = Similarity::new(Vector2::new(3.0, 4.0), 0.0, 1.0);
        let target = face();
        let mut current = moved(&target, &truth, 0.0);
        // a wrong nose in the current frame must not matter when only the eyes are used
        current.insert(Landmarks::NOSE_TIP, Vec2::new(0.0, 0.0));
        let mut eyes = LandmarkAligner::new(LandmarkOptions {
            names: vec!["left_eye".into(), "right_eye".into()],
            ..LandmarkOptions::default()
        })
        .unwrap();
        let fit = eyes
            .align(
                &observation(Some(target.clone()), 512),
                &observation(Some(current.clone()), 512),
            )
            .unwrap();
        assert!((fit.isometry.translation.vector - Vector2::new(3.0, 4.0)).norm() < 1e-9);

        current.points.remove("right_eye");
        match eyes.align(
            &observation(Some(target), 512),
            &observation(Some(current), 512),
        ) {
            Err(StageError::Input(m)) => {
                assert!(m.contains("right_eye") && m.contains("current"), "{m}")
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn missing_landmark_sets_and_degenerate_ones_are_errors() {
        let mut a = LandmarkAligner::new(LandmarkOptions::default()).unwrap();
        match a.align(&observation(None, 64), &observation(Some(face()), 64)) {
            Err(StageError::Input(m)) => assert!(m.contains("target has no landmarks"), "{m}"),
            other => panic!("{other:?}"),
        }
        let mut one = Landmarks::default();
        one.insert("left_eye", Vec2::new(1.0, 2.0));
        match a.align(
            &observation(Some(one.clone()), 64),
            &observation(Some(face()), 64),
        ) {
            Err(StageError::Input(m)) => assert!(m.contains("share 1"), "{m}"),
            other => panic!("{other:?}"),
        }
        let mut same = one.clone();
        same.insert("right_eye", Vec2::new(1.0, 2.0));
        match a.align(
            &observation(Some(same.clone()), 64),
            &observation(Some(face()), 64),
        ) {
            Err(StageError::Input(m)) => {
                assert!(m.contains("the target's landmarks coincide"), "{m}")
            }
            other => panic!("{other:?}"),
        }
        // the current frame's set collapsed: named as the current frame's
        match a.align(&observation(Some(face()), 64), &observation(Some(same), 64)) {
            Err(StageError::Input(m)) => {
                assert!(m.contains("the current frame's landmarks coincide"), "{m}")
            }
            other => panic!("{other:?}"),
        }
        // two eyes a millionth of a pixel apart fit, at an absurd scale: refused
        let mut tiny = Landmarks::default();
        tiny.insert("left_eye", Vec2::new(200.0, 270.0));
        tiny.insert("right_eye", Vec2::new(200.000001, 270.0));
        let mut eyes = Landmarks::default();
        eyes.insert("left_eye", Vec2::new(180.0, 270.0));
        eyes.insert("right_eye", Vec2::new(240.0, 270.0));
        match a.align(&observation(Some(eyes), 512), &observation(Some(tiny), 512)) {
            Err(StageError::Input(m)) => assert!(m.contains("cannot be one face's"), "{m}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn residual_limit_rejects_non_corresponding_sets() {
        let target = face();
        let mut current = target.clone();
        current.insert(Landmarks::NOSE_TIP, Vec2::new(256.0, 100.0));
        let mut a = LandmarkAligner::new(LandmarkOptions {
            max_rms_px: 5.0,
            ..LandmarkOptions::default()
        })
        .unwrap();
        assert!(a
            .align(
                &observation(Some(target), 512),
                &observation(Some(current), 512)
            )
            .is_err());
    }

    #[test]
    fn identity_checks_sizes() {
        let mut none = IdentityAligner;
        assert_eq!(
            none.align(&observation(None, 32), &observation(None, 32))
                .unwrap(),
            Similarity::identity()
        );
        assert!(none
            .align(&observation(None, 32), &observation(None, 64))
            .is_err());
    }

    #[test]
    fn options_are_checked_with_their_keys() {
        let p = plugins();
        let t: toml::Table = toml::from_str("min_points = 1").unwrap();
        match (p[0].validate)(&t) {
            Err(StageError::Options { key, .. }) => assert_eq!(key, "min_points"),
            other => panic!("{other:?}"),
        }
        let t: toml::Table = toml::from_str("nmes = []").unwrap();
        assert!((p[0].validate)(&t).is_err());
        let t: toml::Table = toml::from_str("x = 1").unwrap();
        assert!((p[1].validate)(&t).is_err());
    }
}
