//! Perception on simulator renders: the Gabor field and the committed strand-map network against
//! the simulator's ground truth, and landmark alignment of a target rendered with a known head
//! shift, roll and scale.

use hairloop_align::{LandmarkAligner, LandmarkOptions};
use hairloop_api::nalgebra::Point2;
use hairloop_api::orientation::angular_distance;
use hairloop_api::{Aligner, Observation, Options, World};
use hairloop_api::{Mask, OrientationExtractor};
use hairloop_gabor::{gabor_field, GaborOptions};
use hairloop_onnx::{OnnxExtractor, OnnxOptions};
use hairloop_sim::{SimWorld, WorldOptions};

fn world(extra: &str) -> SimWorld {
    let table: toml::Table = toml::from_str(extra).unwrap();
    SimWorld::new(WorldOptions::parse(&table).unwrap(), 7).unwrap()
}

/// Gabor parameters for the simulator's renders: the default 4 px wavelength, elongated along
/// the strand (sigma 2 across, 5 along) to average the renderer's pixel noise. With the
/// defaults (Paris et al.'s sigma 1.8, gamma 0.75) the error on confident pixels is ~24°.
fn sim_gabor() -> GaborOptions {
    GaborOptions {
        kernel_size: 17,
        sigma: 2.0,
        lambda: 4.0,
        gamma: 0.4,
        ..GaborOptions::default()
    }
}

/// Mean undirected angular error (degrees) of the Gabor field against the ground truth over
/// the eroded hair mask's pixels with confidence ≥ `confident`, and the share of them.
fn gabor_error(obs: &Observation, confident: f32) -> (f64, f64) {
    gabor_error_with(obs, confident, &sim_gabor())
}

fn gabor_error_with(obs: &Observation, confident: f32, options: &GaborOptions) -> (f64, f64) {
    let truth = obs.ground_truth.as_ref().expect("sim gives ground truth");
    let mask = truth.hair_mask.erode(15);
    let field = gabor_field(&obs.rgb, &mask, options).unwrap();
    let (mut sum, mut n) = (0.0f64, 0usize);
    for i in 0..mask.len() {
        if mask.data()[i] && field.confidence.data()[i] >= confident {
            let t = truth.orientation.angle.data()[i];
            sum += angular_distance(field.angle.data()[i], t, false) as f64;
            n += 1;
        }
    }
    assert!(n > 0, "no confident hair pixel");
    (
        (sum / n as f64).to_degrees(),
        n as f64 / mask.count() as f64,
    )
}

/// Pixels at or above this Gabor confidence count as confident.
const CONFIDENT: f32 = 0.15;

#[test]
fn gabor_field_matches_the_simulators_ground_truth() {
    for style in ["natural", "part-5-5", "part-7-3"] {
        let mut w = world(&format!("initial = \"{style}\""));
        let obs = w.capture().unwrap();
        let (confident, share) = gabor_error(&obs, CONFIDENT);
        let (all, _) = gabor_error(&obs, 0.0);
        eprintln!(
            "{style}: {confident:.2}° on {:.0}% confident pixels, {all:.2}° on all",
            share * 100.0
        );
        assert!(
            confident <= 10.0,
            "{style}: mean error {confident:.2}° on confident pixels"
        );
        assert!(
            share >= 0.25,
            "{style}: only {:.0}% of hair pixels are confident",
            share * 100.0
        );
    }
}

#[test]
fn smoothing_lowers_the_error_over_all_hair_pixels() {
    let smoothed = GaborOptions {
        smoothing: 3.0,
        ..sim_gabor()
    };
    for style in ["natural", "part-5-5"] {
        let obs = world(&format!("initial = \"{style}\"")).capture().unwrap();
        let (raw, _) = gabor_error(&obs, 0.0);
        let (smooth, _) = gabor_error_with(&obs, 0.0, &smoothed);
        eprintln!("{style}: {raw:.2}° without smoothing, {smooth:.2}° with sigma 3 px");
        assert!(
            smooth < 0.5 * raw,
            "{style}: {smooth:.2}° smoothed vs {raw:.2}° raw"
        );
    }
}

/// What perception gives the extractor on paper-table1: the `sim` segmenter's mask closed by
/// 9 px, then the paper's 15 × 15 erosion.
fn pipeline_mask(truth: &Mask) -> Mask {
    hairloop_segment::close(truth, 9).erode(15)
}

/// The committed strand-map network on the whole frame (paper-table1 runs it on the window
/// around the hair, `crop_margin`: the same field on the mask, tested below).
fn strand_net() -> OnnxExtractor {
    strand_net_with(OnnxOptions::default())
}

fn strand_net_with(options: OnnxOptions) -> OnnxExtractor {
    let options = OnnxOptions {
        model: "plugins/onnx/model/strand_net/strand_net.onnx".into(),
        ..options
    };
    OnnxExtractor::new(
        options,
        std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/..")),
    )
    .unwrap()
}

/// Issue 16's bound: ≤ 6° mean error over *all* eroded hair pixels (not only confident ones),
/// for every style, the target's look and pose, and a combed state; the network never saw
/// this mannequin (layout seed 1), `part-7-3` or `swept-right` in training.
#[test]
fn strand_net_matches_the_simulators_ground_truth_within_6_degrees() {
    let mut net = strand_net();
    let mut frames = Vec::new();
    for style in [
        "natural",
        "part-5-5",
        "part-7-3",
        "swept-left",
        "swept-right",
    ] {
        let mut w = world(&format!("initial = \"{style}\""));
        frames.push((style.to_string(), w.capture().unwrap()));
    }
    let mut w = world("target = \"part-7-3\"");
    frames.push((
        "part-7-3 as the target is shown".into(),
        w.target(None).unwrap(),
    ));
    for (what, obs) in frames {
        let truth = obs.ground_truth.as_ref().expect("sim gives ground truth");
        let mask = pipeline_mask(&truth.hair_mask);
        let scored = Mask::from_fn(mask.width(), mask.height(), |x, y| {
            mask[(x, y)] && truth.hair_mask[(x, y)]
        });
        let field = net.extract(&obs.rgb, &mask).unwrap();
        let undirected = field
            .mean_error(&truth.orientation, &scored, false)
            .unwrap()
            .to_degrees();
        let directed = field
            .mean_error(&truth.orientation, &scored, true)
            .unwrap()
            .to_degrees();
        let gabor = gabor_field(&obs.rgb, &mask, &sim_gabor()).unwrap();
        let gabor = gabor
            .mean_error(&truth.orientation, &scored, false)
            .unwrap()
            .to_degrees();
        eprintln!(
            "{what}: strand_net {undirected:.2}° (directed {directed:.2}°), Gabor {gabor:.2}°, \
             over {} pixels",
            scored.count()
        );
        assert!(
            undirected <= 6.0,
            "{what}: mean error {undirected:.2}° over all eroded hair"
        );
        assert!(
            directed <= 8.0,
            "{what}: mean directed error {directed:.2}°"
        );
    }
}

#[test]
fn landmarks_align_a_shifted_rolled_scaled_target_within_2_px() {
    let mut w = world(
        "[target_view]\nsame_pose = false\nshift = [0.012, -0.008, 0.0]\n\
         rotation_deg = [7.0, 0.0, 0.0]\nscale = 1.1",
    );
    let current = w.capture().unwrap();
    let target = w.target(None).unwrap();
    // the nose tip stands ~4 cm proud of the eyes, so a head shift moves it by parallax that
    // no 2D similarity follows; the fit uses the flatter features
    let names = [
        "left_eye",
        "right_eye",
        "left_brow",
        "right_brow",
        "mouth_left",
        "mouth_right",
    ];
    let fit = LandmarkAligner::new(LandmarkOptions {
        names: names.iter().map(|s| s.to_string()).collect(),
        ..LandmarkOptions::default()
    })
    .unwrap()
    .align(&target, &current)
    .unwrap();
    let (t, c) = (target.landmarks.unwrap(), current.landmarks.unwrap());
    let pairs = t.correspondences(&c);
    assert!(pairs.len() >= 6, "{pairs:?}");
    for (name, tp, cp) in pairs {
        let moved = fit.transform_point(&Point2::from(tp));
        let err = (moved.coords - cp).norm();
        eprintln!("{name}: {err:.3} px");
        if names.contains(&name.as_str()) {
            assert!(err <= 2.0, "{name}: {err:.2} px off after alignment");
        }
    }
    // the target really was moved: without alignment the eyes are far off
    let (te, ce) = (t.get("left_eye").unwrap(), c.get("left_eye").unwrap());
    assert!((te - ce).norm() > 10.0);
}

/// `gt_view_score` is the ground truth over the masks perception used: equal to `gt_score`
/// when those masks are the simulator's own (raw segmentation, no erosion, target seen from
/// the same pose),
/// and different once the paper's erosion narrows them.
#[test]
fn ground_truth_in_view_equals_ground_truth_on_the_raw_masks() {
    use hairloop::registry::Registry;
    use hairloop::run::{run, RunOptions};
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("view.toml");
    std::fs::write(
        &file,
        r#"
[experiment]
name = "view"
trials = 1
iterations = 1
seed = 3
[world]
kind = "sim"
# the target photographed from the mannequin's own pose: no alignment needed
target_view = { same_pose = true }
[segmenter]
kind = "sim"
close = 1  # the simulator's own mask
[aligner]
kind = "none"
[orientation]
kind = "gabor"
[arm]
kind = "sim"
[report]
panels = false
[[method]]
name = "random"
selector = "random"
"#,
    )
    .unwrap();
    let records = |overrides: &[&str]| {
        let opts = RunOptions {
            overrides: overrides
                .iter()
                .map(|o| hairloop::config::Override::parse(o).unwrap())
                .collect(),
            out: Some(dir.path().to_path_buf()),
            quiet: true,
            ..Default::default()
        };
        let cancel = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        run(&file, &opts, &Registry::builtin(), cancel)
            .unwrap()
            .records
    };
    let scores = |erosion: &str| {
        records(&[&format!("perception.erosion={erosion}")])
            .iter()
            .map(|r| (r.gt_score.unwrap(), r.gt_view_score.unwrap()))
            .collect::<Vec<_>>()
    };
    for (gt, view) in scores("1") {
        assert_eq!(gt, view);
    }
    for (gt, view) in scores("15") {
        assert!((gt - view).abs() > 1e-3, "eroded view {view} vs raw {gt}");
    }
    // perfect orientation perception: the perceived score is the ground truth in view
    let truth = records(&["perception.truth_orientation=true"]);
    assert_eq!(truth.len(), 2, "iteration 0 and the final state");
    for r in &truth {
        assert_eq!(r.score, r.gt_view_score.unwrap());
        assert_eq!(r.orientation_error_deg, Some(0.0), "the truth has no error");
    }
    // the same, directed (a strand map's scale): still the ground truth in view, and never
    // below the undirected score of the same state (a flip counts up to π instead of π/2)
    let directed = records(&["perception.truth_directed=true"]);
    for d in &directed {
        assert_eq!(d.score, d.gt_view_score.unwrap());
        assert_eq!(d.orientation_error_deg, Some(0.0));
    }
    assert!(
        directed[0].score > truth[0].score,
        "iteration 0, one state: directed {} vs undirected {}",
        directed[0].score,
        truth[0].score
    );
    let gabor = records(&[]);
    assert!((gabor[0].score - truth[0].score).abs() > 0.05);
    // the Gabor field's error is what separates its score from the truth's (the default bank,
    // made for photo hair, on the raw mask with its gaps: about 30°)
    let error = gabor[0].orientation_error_deg.unwrap();
    assert!((5.0..45.0).contains(&error), "{error}");
    assert_eq!(
        gabor[0].orientation_axis_error_deg,
        Some(error),
        "an undirected field has only an axis"
    );
    // the hair masks' mismatch is the world's, the same whatever perception does
    assert_eq!(gabor[0].gt_hair_mismatch, truth[0].gt_hair_mismatch);
    let mismatch = gabor[0].gt_hair_mismatch.unwrap();
    assert!(
        mismatch > 0.05 && mismatch < 0.9,
        "another head's hair: {mismatch}"
    );
}

/// strand_net's receptive field reaches 38 px up and left of a pixel and 31 px down and right
/// (3 × 3 convolutions and stride-2 steps down to 1/8 scale, nearest upsampling back, the 3 × 3
/// head; plugins/onnx/model/strand_net/README.md): with `crop_margin = 48`, as the experiments
/// set it, the network runs on the window around the hair and the field on the mask is the
/// whole frame's, bit for bit; with 8 px it is not (so the window is really what ran).
#[test]
fn strand_net_on_a_window_around_the_hair_gives_the_whole_frames_field() {
    let on_window = |crop_margin: usize| {
        strand_net_with(OnnxOptions {
            input_width: 0,
            input_height: 0,
            crop_margin,
            ..OnnxOptions::default()
        })
    };
    let (mut whole, mut wide, mut narrow) = (strand_net(), on_window(48), on_window(8));
    let frames = [
        world("initial = \"natural\"").capture().unwrap(),
        world("target = \"part-7-3\"").target(None).unwrap(),
    ];
    for obs in frames {
        let mask = pipeline_mask(&obs.ground_truth.as_ref().unwrap().hair_mask);
        let window = hairloop_onnx::crop_window(&mask, 48, 32);
        assert!(window.is_some(), "the window is not the whole frame");
        let full = whole.extract(&obs.rgb, &mask).unwrap();
        let differing = |field: &hairloop_api::OrientationField| {
            (0..mask.len())
                .filter(|&i| mask.data()[i])
                .filter(|&i| {
                    field.angle.data()[i].to_bits() != full.angle.data()[i].to_bits()
                        || field.confidence.data()[i].to_bits()
                            != full.confidence.data()[i].to_bits()
                })
                .count()
        };
        let windowed = wide.extract(&obs.rgb, &mask).unwrap();
        assert_eq!(differing(&windowed), 0);
        assert!((0..mask.len()).all(|i| mask.data()[i] || windowed.confidence.data()[i] == 0.0));
        assert!(differing(&narrow.extract(&obs.rgb, &mask).unwrap()) > 100);
    }
}
