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
    ] {
        let t: toml::Table = toml::from_str(text).unwrap();
        match (p[0].validate)(&t) {
            Err(StageError::Options { key: k, .. }) => assert_eq!(k, key, "{text}"),
            other => panic!("{text}: {other:?}"),
        }
    }
}
