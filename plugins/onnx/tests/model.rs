//! The real load → infer → decode path on the committed tiny models (model/make_model.py).

use hairloop_api::{angular_distance, Grid, Mask, RgbImage, StageError};
use hairloop_onnx::{OnnxExtractor, OnnxOptions};
use std::f32::consts::PI;
use std::path::PathBuf;

fn model_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("model")
}

fn options(model: &str) -> OnnxOptions {
    OnnxOptions {
        model: model.into(),
        input_width: 0,
        input_height: 0,
        ..OnnxOptions::default()
    }
}

/// Bright lines along direction `phi` (period 6 px across).
fn stripes(size: usize, phi: f32) -> RgbImage {
    let (s, c) = phi.sin_cos();
    Grid::from_fn(size, size, |x, y| {
        let across = -(x as f32) * s + y as f32 * c;
        let v = (0.5 + 0.5 * (2.0 * PI * across / 6.0).cos()) * 200.0 + 30.0;
        [v as u8, (v * 0.8) as u8, (v * 0.6) as u8]
    })
}

#[test]
fn tiny_model_reads_strand_direction_pointing_down() {
    let mut m = OnnxExtractor::new(options("strands.onnx"), &model_dir()).unwrap();
    let mask = Mask::new(48, 48, true);
    for deg in [20.0f32, 60.0, 90.0, 120.0, 160.0] {
        let phi = deg.to_radians();
        let field = m.field(&stripes(48, phi), &mask).unwrap();
        assert!(field.directed);
        for y in 12..36 {
            for x in 12..36 {
                let a = field.angle[(x, y)];
                // directed: the model points down the image, i.e. at phi itself (0 < phi < π)
                let err = angular_distance(a, phi, true);
                assert!(
                    err < 6f32.to_radians(),
                    "{deg}° at ({x},{y}): {}",
                    a.to_degrees()
                );
                assert!(field.confidence[(x, y)] > 0.5);
            }
        }
    }
}

/// The tiny model is mirror-symmetric (Sobel and Gaussian kernels), so averaging it with its
/// run on the mirrored image must give back its own field: which holds only if the mirrored
/// run's x component is turned back and its mask is mirrored with the image. On a window of a
/// mask off the image's centre, at the image's size and resized.
#[test]
fn mirror_averaging_a_mirror_symmetric_model_changes_nothing() {
    let mask = Mask::from_fn(64, 48, |x, y| (4..40).contains(&x) && (6..44).contains(&y));
    for (input, crop_margin) in [(0, 8), (0, 0), (32, 0)] {
        let with = |mirror_average| {
            let mut m = OnnxExtractor::new(
                OnnxOptions {
                    input_width: input,
                    input_height: input,
                    crop_margin,
                    crop_multiple: 8,
                    mirror_average,
                    ..options("strands.onnx")
                },
                &model_dir(),
            )
            .unwrap();
            let mask = &mask;
            move |rgb: &RgbImage| m.field(rgb, mask).unwrap()
        };
        let (mut plain, mut averaged) = (with(false), with(true));
        for deg in [25.0f32, 70.0, 115.0, 150.0] {
            let rgb = stripes(64, deg.to_radians());
            let rgb = Grid::from_fn(64, 48, |x, y| rgb[(x, y)]);
            let (a, b) = (plain(&rgb), averaged(&rgb));
            for y in 10..40 {
                for x in 8..36 {
                    let err = angular_distance(a.angle[(x, y)], b.angle[(x, y)], true);
                    assert!(
                        err < 0.5f32.to_radians(),
                        "{deg}°, input {input}, margin {crop_margin}, at ({x},{y}): {} vs {}",
                        a.angle[(x, y)].to_degrees(),
                        b.angle[(x, y)].to_degrees()
                    );
                    let dc = (a.confidence[(x, y)] - b.confidence[(x, y)]).abs();
                    assert!(dc < 0.02, "{deg}° at ({x},{y}): confidence off by {dc}");
                }
            }
            assert_eq!(b.confidence[(50, 20)], 0.0, "off the mask stays empty");
        }
    }
}

#[test]
fn mask_zeroes_the_field_and_resizing_works() {
    let mut m = OnnxExtractor::new(
        OnnxOptions {
            input_width: 32,
            input_height: 32,
            ..options("strands.onnx")
        },
        &model_dir(),
    )
    .unwrap();
    let mask = Mask::from_fn(64, 64, |x, _| x < 40);
    let phi = 70f32.to_radians();
    let field = m.field(&stripes(64, phi), &mask).unwrap();
    assert_eq!(field.confidence[(50, 30)], 0.0);
    let err = angular_distance(field.angle[(20, 30)], phi, true);
    assert!(
        err < 10f32.to_radians(),
        "{}",
        field.angle[(20, 30)].to_degrees()
    );
}

#[test]
fn decoding_convention_is_configurable() {
    let phi = 60f32.to_radians();
    let img = stripes(40, phi);
    let mask = Mask::new(40, 40, true);
    let mut up = OnnxExtractor::new(
        OnnxOptions {
            y_sign: -1.0,
            ..options("strands.onnx")
        },
        &model_dir(),
    )
    .unwrap();
    let a = up.field(&img, &mask).unwrap().angle[(20, 20)];
    // y flipped: (cos φ, −sin φ)
    assert!(
        angular_distance(a, 2.0 * PI - phi, true) < 6f32.to_radians(),
        "{}",
        a.to_degrees()
    );
    let mut swapped = OnnxExtractor::new(
        OnnxOptions {
            x_channel: 1,
            ..options("strands.onnx")
        },
        &model_dir(),
    )
    .unwrap();
    let a = swapped.field(&img, &mask).unwrap().angle[(20, 20)];
    // channels swapped: (sin φ, cos φ) = direction π/2 − φ
    assert!(
        angular_distance(a, PI / 2.0 - phi, true) < 6f32.to_radians(),
        "{}",
        a.to_degrees()
    );
}

#[test]
fn missing_file_is_an_option_error() {
    match OnnxExtractor::new(options("no_such_model.onnx"), &model_dir()) {
        Err(StageError::Options { key, message }) => {
            assert_eq!(key, "model");
            assert!(message.contains("no_such_model.onnx"), "{message}");
        }
        other => panic!("{other:?}"),
    }
    match OnnxExtractor::new(OnnxOptions::default(), &model_dir()) {
        Err(StageError::Options { key, .. }) => assert_eq!(key, "model"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn wrong_input_shape_is_refused_when_loading() {
    match OnnxExtractor::new(options("wrong_input.onnx"), &model_dir()) {
        Err(StageError::Input(m)) => assert!(m.contains("axis 1 = 1"), "{m}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn wrong_output_shape_and_nan_are_errors() {
    let img = stripes(16, 1.0);
    let mask = Mask::new(16, 16, true);
    let mut wrong = OnnxExtractor::new(options("wrong_output.onnx"), &model_dir()).unwrap();
    match wrong.field(&img, &mask) {
        Err(StageError::Input(m)) => assert!(m.contains("[1, 3, 16, 16]"), "{m}"),
        other => panic!("{other:?}"),
    }
    // an empty mask is not run through the network at all: an empty field, no error
    let none = wrong.field(&img, &Mask::new(16, 16, false)).unwrap();
    assert!(none.confidence.data().iter().all(|&c| c == 0.0));
    let mut nan = OnnxExtractor::new(options("nan_output.onnx"), &model_dir()).unwrap();
    match nan.field(&img, &mask) {
        // the model's doing, not the machine's: an input error, which resuming would repeat
        Err(StageError::Input(m)) => assert!(m.contains("NaN"), "{m}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn options_are_checked() {
    let p = hairloop_onnx::plugins();
    for (text, key) in [
        ("model = \"m.onnx\"\nx_channel = 2", "x_channel"),
        ("model = \"m.onnx\"\ny_sign = 0.5", "y_sign"),
        ("model = \"m.onnx\"\nstd = [1.0, 0.0, 1.0]", "std.1"),
        ("model = \"m.onnx\"\ninput_width = 0", "input_width"),
        ("model = \"m.onnx\"\ncrop_margin = 48", "crop_margin"),
        ("model = \"m.onnx\"\ncrop_multiple = 0", "crop_multiple"),
    ] {
        let t: toml::Table = toml::from_str(text).unwrap();
        match (p[0].validate)(&t) {
            Err(StageError::Options { key: k, .. }) => assert_eq!(k, key, "{text}"),
            other => panic!("{text}: {other:?}"),
        }
    }
}

// ---- segmenter `onnx` and aligner `onnx-landmarks` on model/make_face_models.py's models

use hairloop_api::nalgebra::{Point2, Vector2};
use hairloop_api::{Aligner, Intrinsics, Observation, RootHint, Segmenter, Similarity};
use hairloop_onnx::{OnnxLandmarkOptions, OnnxLandmarks, OnnxSegmenter, OnnxSegmenterOptions};

fn observation(rgb: RgbImage) -> Observation {
    let (w, h) = (rgb.width(), rgb.height());
    Observation {
        depth: Grid::new(w, h, 0.0),
        intrinsics: Intrinsics {
            fx: 100.0,
            fy: 100.0,
            cx: w as f64 / 2.0,
            cy: h as f64 / 2.0,
            width: w,
            height: h,
        },
        rgb,
        landmarks: None,
        supplied_mask: None,
        ground_truth: None,
        root_hint: RootHint::Up,
    }
}

/// Dark hair (a cap over the top of a disc) on a light face and background.
fn portrait() -> (RgbImage, Mask) {
    let hair = Mask::from_fn(96, 80, |x, y| {
        let (dx, dy) = (x as f64 - 48.0, y as f64 - 44.0);
        dx * dx + dy * dy < 30.0 * 30.0 && y < 34
    });
    let rgb = Grid::from_fn(96, 80, |x, y| {
        if hair[(x, y)] {
            [40 + (x % 3) as u8 * 8, 30, 20]
        } else {
            [215, 190, 170]
        }
    });
    (rgb, hair)
}

fn seg_options() -> OnnxSegmenterOptions {
    OnnxSegmenterOptions {
        model: "hair_seg.onnx".into(),
        input_width: 0,
        input_height: 0,
        ..OnnxSegmenterOptions::default()
    }
}

fn disagreement(a: &Mask, b: &Mask) -> f64 {
    let wrong = a
        .data()
        .iter()
        .zip(b.data())
        .filter(|(a, b)| a != b)
        .count();
    wrong as f64 / b.count() as f64
}

#[test]
fn onnx_segmenter_reads_the_hair_class_at_the_image_size_and_resized() {
    let (rgb, hair) = portrait();
    let obs = observation(rgb);
    let mut seg = OnnxSegmenter::new(seg_options(), &model_dir()).unwrap();
    assert_eq!(
        seg.segment(&obs).unwrap(),
        hair,
        "at the image's own size: exact"
    );
    let mut resized = OnnxSegmenter::new(
        OnnxSegmenterOptions {
            input_width: 48,
            input_height: 40,
            ..seg_options()
        },
        &model_dir(),
    )
    .unwrap();
    let got = resized.segment(&obs).unwrap();
    assert!(
        disagreement(&got, &hair) < 0.08,
        "{}",
        disagreement(&got, &hair)
    );
    // class 0 is the background: the complement
    let mut background = OnnxSegmenter::new(
        OnnxSegmenterOptions {
            hair_class: 0,
            ..seg_options()
        },
        &model_dir(),
    )
    .unwrap();
    let bg = background.segment(&obs).unwrap();
    assert!(bg.data().iter().zip(hair.data()).all(|(a, b)| a != b));
}

#[test]
fn onnx_segmenter_refuses_a_class_the_model_lacks_and_says_when_it_finds_no_hair() {
    let (rgb, _) = portrait();
    let mut seg = OnnxSegmenter::new(
        OnnxSegmenterOptions {
            hair_class: 17,
            ..seg_options()
        },
        &model_dir(),
    )
    .unwrap();
    match seg.segment(&observation(rgb)) {
        Err(StageError::Options { key, message }) => {
            assert_eq!(key, "hair_class");
            assert!(message.contains("2 class channel"), "{message}");
        }
        other => panic!("{other:?}"),
    }
    let mut seg = OnnxSegmenter::new(seg_options(), &model_dir()).unwrap();
    let e = seg
        .segment(&observation(Grid::new(32, 32, [230, 230, 230])))
        .unwrap_err();
    assert!(e.to_string().contains("no pixel reached"), "{e}");
    let e = OnnxSegmenter::new(
        OnnxSegmenterOptions {
            model: "wrong_input.onnx".into(),
            ..seg_options()
        },
        &model_dir(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("1xCxHxW"), "{e}");
    let bad: toml::Table = toml::from_str("model = \"m.onnx\"\nscores = \"logits\"").unwrap();
    let plugins = hairloop_onnx::plugins();
    match (plugins[1].validate)(&bad) {
        Err(StageError::Options { key, .. }) => assert_eq!(key, "scores"),
        other => panic!("{other:?}"),
    }
}

const DOTS: [(&str, [u8; 3]); 3] = [
    ("left_eye", [230, 20, 20]),
    ("right_eye", [20, 230, 20]),
    ("nose_tip", [20, 20, 230]),
];

/// Grey with a red, a green and a blue spot (radius 4) at `at`.
fn dots(at: [(f64, f64); 3]) -> RgbImage {
    Grid::from_fn(128, 128, |x, y| {
        for (k, (cx, cy)) in at.iter().enumerate() {
            if (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2) < 16.0 {
                return DOTS[k].1;
            }
        }
        [128, 128, 128]
    })
}

fn landmark_options() -> OnnxLandmarkOptions {
    OnnxLandmarkOptions {
        model: "dot_landmarks.onnx".into(),
        points: DOTS.iter().map(|d| d.0.to_string()).collect(),
        ..OnnxLandmarkOptions::default()
    }
}

#[test]
fn onnx_landmarks_finds_the_points_and_fits_the_similarity_between_frames() {
    let mut aligner = OnnxLandmarks::new(landmark_options(), &model_dir()).unwrap();
    let target_at = [(44.0, 50.0), (84.0, 52.0), (64.0, 76.0)];
    let found = aligner.landmarks(&dots(target_at), "target").unwrap();
    for (k, (name, _)) in DOTS.iter().enumerate() {
        let p = found.get(name).unwrap();
        let err = (p - Vector2::new(target_at[k].0, target_at[k].1)).norm();
        assert!(err < 1.0, "{name} found {err:.2} px off");
    }
    let truth = Similarity::new(Vector2::new(9.0, -6.0), 0.3, 0.9);
    let moved = target_at.map(|(x, y)| {
        let q = truth.transform_point(&Point2::new(x, y));
        (q.x, q.y)
    });
    let fit = aligner
        .align(&observation(dots(target_at)), &observation(dots(moved)))
        .unwrap();
    for (x, y) in target_at {
        let p = Point2::new(x, y);
        let err = (fit.transform_point(&p) - truth.transform_point(&p)).norm();
        assert!(err < 1.5, "a point lands {err:.2} px off");
    }
    assert!(
        (fit.scaling() - 0.9).abs() < 0.02,
        "scale {}",
        fit.scaling()
    );
}

#[test]
fn onnx_landmarks_refuses_points_that_do_not_match_the_output() {
    let e = OnnxLandmarks::new(
        OnnxLandmarkOptions {
            points: vec!["left_eye".into(), "right_eye".into()],
            ..landmark_options()
        },
        &model_dir(),
    )
    .unwrap()
    .landmarks(&dots([(40.0, 40.0), (80.0, 40.0), (60.0, 70.0)]), "target")
    .unwrap_err();
    assert!(e.to_string().contains("names 2 points"), "{e}");
    let plugins = hairloop_onnx::plugins();
    let one: toml::Table =
        toml::from_str("model = \"m.onnx\"\npoints = [\"left_eye\", \"\"]").unwrap();
    match (plugins[2].validate)(&one) {
        Err(StageError::Options { key, .. }) => assert_eq!(key, "points"),
        other => panic!("{other:?}"),
    }
    // a model with symbolic sizes needs them given
    let e = OnnxLandmarks::new(
        OnnxLandmarkOptions {
            model: "hair_seg.onnx".into(),
            ..landmark_options()
        },
        &model_dir(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("fixed input size"), "{e}");
}

/// ONNX Runtime's library for engine "onnxruntime": `ORT_DYLIB_PATH`, which scripts/test.sh
/// sets after installing the PyPI wheel (scripts/setup.sh).
fn onnxruntime_library() -> PathBuf {
    let path = std::env::var_os("ORT_DYLIB_PATH").map(PathBuf::from);
    match path {
        Some(p) if p.is_file() => p,
        _ => panic!(
            "ORT_DYLIB_PATH does not name ONNX Runtime's library: run the tests through \
             scripts/test.sh, which installs it (pip install onnxruntime) and sets it"
        ),
    }
}

/// One test, in this order: a process loads one ONNX Runtime library, so the refusals of a
/// missing or broken library must come before the first good load.
#[test]
fn onnxruntime_engine_refuses_a_bad_library_then_gives_tracts_field() {
    let with = |engine: &str, library: &str| OnnxOptions {
        engine: engine.into(),
        onnxruntime_library: library.into(),
        ..options("strands.onnx")
    };
    let err = OnnxExtractor::new(
        with("onnxruntime", "/nonexistent/libonnxruntime.so"),
        &model_dir(),
    )
    .unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("onnxruntime_library") && text.contains("/nonexistent/libonnxruntime.so"),
        "{text}"
    );
    // a file that is not the library: refused with the loader's reason, no panic
    let not_a_library = model_dir().join("strands.onnx");
    let err = OnnxExtractor::new(
        with("onnxruntime", not_a_library.to_str().unwrap()),
        &model_dir(),
    )
    .unwrap_err();
    assert!(
        err.to_string().contains("cannot load ONNX Runtime"),
        "{err}"
    );
    let err = OnnxExtractor::new(with("openvino", ""), &model_dir()).unwrap_err();
    assert!(
        err.to_string().contains("\"tract\" or \"onnxruntime\""),
        "{err}"
    );
    onnxruntime_gives_tracts_field_on_the_strand_network();
}

/// The strand network through both engines: the same field.
fn onnxruntime_gives_tracts_field_on_the_strand_network() {
    // the network paper-table1 runs, on a strand texture at its input size
    let model = model_dir().join("strand_net/strand_net.onnx");
    let engine = |engine: &str, threads: usize| OnnxOptions {
        model: model.clone(),
        engine: engine.into(),
        onnxruntime_library: onnxruntime_library(),
        threads,
        ..OnnxOptions::default()
    };
    let rgb = Grid::from_fn(512, 512, |x, y| {
        let phi = 0.5 + 0.003 * x as f32 + 0.001 * y as f32; // slowly turning strands
        let across = -(x as f32) * phi.sin() + y as f32 * phi.cos();
        let v = 110.0 + 70.0 * (2.0 * PI * across / 5.0).sin();
        [v as u8, (v * 0.75) as u8, (v * 0.5) as u8]
    });
    let mask = Mask::from_fn(512, 512, |x, y| {
        (100..420).contains(&x) && (60..400).contains(&y)
    });
    let tract = OnnxExtractor::new(engine("tract", 1), &model_dir())
        .unwrap()
        .field(&rgb, &mask)
        .unwrap();
    for threads in [1, 2] {
        let mut ort = OnnxExtractor::new(engine("onnxruntime", threads), &model_dir()).unwrap();
        let field = ort.field(&rgb, &mask).unwrap();
        assert!(field.directed);
        let (mut compared, mut worst, mut worst_confidence) = (0, 0.0f32, 0.0f32);
        for y in 0..512 {
            for x in 0..512 {
                let (c, c_tract) = (field.confidence[(x, y)], tract.confidence[(x, y)]);
                worst_confidence = worst_confidence.max((c - c_tract).abs());
                if !mask[(x, y)] {
                    assert_eq!(c, 0.0, "outside the mask at ({x},{y})");
                } else if c_tract > 0.05 {
                    let d = angular_distance(field.angle[(x, y)], tract.angle[(x, y)], true);
                    worst = worst.max(d.to_degrees());
                    compared += 1;
                }
            }
        }
        assert!(compared > 50_000, "{compared} pixels with a direction");
        assert!(
            worst < 0.1,
            "{threads} thread(s): directions differ by up to {worst}°"
        );
        assert!(
            worst_confidence < 1e-3,
            "confidence differs by {worst_confidence}"
        );
    }
}

#[test]
fn the_crop_window_grows_the_masks_box_by_the_margin_to_multiples_within_the_image() {
    use hairloop_onnx::crop_window;
    let mask_of = |w: usize, h: usize, x0: usize, y0: usize, x1: usize, y1: usize| {
        Mask::from_fn(w, h, |x, y| (x0..x1).contains(&x) && (y0..y1).contains(&y))
    };
    // in the middle: [100, 200) x [150, 180) grown by 48, rounded out to 32
    let mask = mask_of(512, 512, 100, 150, 200, 180);
    assert_eq!(crop_window(&mask, 48, 32), Some((32, 96, 256, 256)));
    // at the edges the window stops at the image, keeping its remainder (520 = 16 * 32 + 8)
    let mask = mask_of(520, 376, 400, 0, 520, 10);
    assert_eq!(crop_window(&mask, 48, 32), Some((352, 0, 520, 64)));
    // every mask pixel keeps at least the margin inside the window, except at the image edges
    let (x0, y0, x1, y1) = crop_window(&mask_of(512, 512, 101, 149, 203, 181), 40, 8).unwrap();
    assert!(x0 + 40 <= 101 && y0 + 40 <= 149 && 203 + 40 <= x1 && 181 + 40 <= y1);
    assert!([x0, y0, x1, y1].iter().all(|v| v % 8 == 0));
    // the whole image, an empty mask, no margin: no window
    assert_eq!(
        crop_window(&mask_of(512, 512, 10, 10, 500, 500), 48, 32),
        None
    );
    assert_eq!(crop_window(&mask_of(64, 64, 0, 0, 0, 0), 48, 32), None);
    assert_eq!(
        crop_window(&mask_of(512, 512, 100, 150, 200, 180), 0, 32),
        None
    );
}
