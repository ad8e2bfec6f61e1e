//! Orientation `onnx` against onnxruntime's CPU session (Python) on a network with HairStep's
//! strand-map layout at 512×512 (`bench/onnx_reference.py` makes it, with seeded random
//! weights, and times onnxruntime on every core): the extractor with engine "tract" (one thread
//! and every core) and with engine "onnxruntime" (the wheel's own library, every core, the
//! whole extractor: input tensor, run, decoding); prints the times, their ratios, and how far
//! the decoded directions agree per pixel.
//!
//!     pip install onnx onnxruntime numpy
//!     cargo bench -p hairloop-onnx --bench vs_onnxruntime
//!
//! `HAIRLOOP_PYTHON` names the interpreter (default `python3`).

use hairloop_api::{angular_distance, Grid, Mask, RgbImage};
use hairloop_onnx::{OnnxExtractor, OnnxOptions};
use std::f32::consts::PI;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const SIZE: usize = 512;
const REPEAT: usize = 5;

fn python(args: &[&str]) -> String {
    let python = std::env::var("HAIRLOOP_PYTHON").unwrap_or_else(|_| "python3".into());
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../bench/onnx_reference.py");
    let out = Command::new(&python)
        .arg(&script)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {python}: {e}"));
    if !out.status.success() {
        panic!(
            "{} {}: {}\n(pip install onnx onnxruntime numpy)",
            script.display(),
            args[0],
            String::from_utf8_lossy(&out.stderr)
        );
    }
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Field `key` of the reference script's JSON line `report`.
fn field<'a>(report: &'a serde_json::Value, key: &str) -> &'a serde_json::Value {
    report
        .get(key)
        .unwrap_or_else(|| panic!("the reference's report has no {key}: {report}"))
}

/// Hair-like texture: strands along a slowly turning direction, with noise.
fn image() -> RgbImage {
    Grid::from_fn(SIZE, SIZE, |x, y| {
        let (xf, yf) = (x as f32, y as f32);
        let phi = 0.6 + 0.002 * xf + 0.001 * yf;
        let across = -xf * phi.sin() + yf * phi.cos();
        let noise = ((x * 7919 + y * 104729) % 97) as f32 / 97.0;
        let v = 90.0 + 80.0 * (2.0 * PI * across / 5.0).sin() + 30.0 * noise;
        [v as u8, (v * 0.8) as u8, (v * 0.6) as u8]
    })
}

/// Best and median seconds of REPEAT runs after one warm-up.
fn time(mut f: impl FnMut()) -> (f64, f64) {
    f();
    let mut t: Vec<f64> = (0..REPEAT)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    (t[0], t[REPEAT / 2])
}

fn main() {
    let dir = std::env::temp_dir().join(format!("hairloop-onnx-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let model = dir.join("hairstep_layout.onnx");
    let made = python(&["make", model.to_str().unwrap()]);
    let rgb = image();
    let mask = Mask::new(SIZE, SIZE, true);
    // the extractor's input for a full mask: RGB / 255, channel-major
    let mut input = Vec::with_capacity(3 * SIZE * SIZE * 4);
    for c in 0..3 {
        for p in rgb.data() {
            input.extend_from_slice(&(p[c] as f32 / 255.0).to_le_bytes());
        }
    }
    let (input_path, output_path) = (dir.join("in.f32"), dir.join("out.f32"));
    std::fs::write(&input_path, input).expect("write the input");
    let reference = python(&[
        "run",
        model.to_str().unwrap(),
        input_path.to_str().unwrap(),
        output_path.to_str().unwrap(),
    ]);
    let reference: serde_json::Value =
        serde_json::from_str(&reference).expect("the reference prints one JSON line");
    let seconds = |key| field(&reference, key).as_f64().expect("seconds");
    let (ort_best, ort_median) = (seconds("best_s"), seconds("median_s"));
    let cores = hairloop_api::parallel::threads(0);
    let extractor = |engine: &str, threads: usize| {
        OnnxExtractor::new(
            OnnxOptions {
                model: model.clone(),
                threads,
                engine: engine.into(),
                onnxruntime_library: field(&reference, "library")
                    .as_str()
                    .expect("a path")
                    .into(),
                ..OnnxOptions::default()
            },
            Path::new("."),
        )
        .expect("load the bench model")
    };
    let mut one = extractor("tract", 1);
    let mut all = extractor("tract", 0); // every core
    let mut ort = extractor("onnxruntime", 0);
    let (one_best, one_median) = time(|| {
        one.field(&rgb, &mask).unwrap();
    });
    let (all_best, all_median) = time(|| {
        all.field(&rgb, &mask).unwrap();
    });
    let (engine_best, engine_median) = time(|| {
        ort.field(&rgb, &mask).unwrap();
    });
    // agreement: the reference's output decoded as the extractor decodes it
    let field = all.field(&rgb, &mask).unwrap();
    assert_eq!(
        field,
        one.field(&rgb, &mask).unwrap(),
        "threads change the field"
    );
    let out: Vec<f32> = std::fs::read(&output_path)
        .expect("the reference's output")
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let ort_field = ort.field(&rgb, &mask).unwrap();
    let mut engine_worst = 0.0f32;
    for (i, (&a, &b)) in field
        .angle
        .data()
        .iter()
        .zip(ort_field.angle.data())
        .enumerate()
    {
        if field.confidence.data()[i] >= 0.05 {
            engine_worst = engine_worst.max(angular_distance(a, b, true).to_degrees());
        }
    }
    let mut errors: Vec<f32> = Vec::new();
    for y in 0..SIZE {
        for x in 0..SIZE {
            let dx = 2.0 * out[y * SIZE + x] - 1.0;
            let dy = 2.0 * out[SIZE * SIZE + y * SIZE + x] - 1.0;
            if (dx * dx + dy * dy).sqrt() < 0.05 {
                continue; // no direction to compare
            }
            let a = dy.atan2(dx).rem_euclid(2.0 * PI);
            errors.push(angular_distance(field.angle[(x, y)], a, true).to_degrees());
        }
    }
    errors.sort_by(f32::total_cmp);
    let within = errors.iter().filter(|e| **e <= 0.1).count() as f64 / errors.len() as f64;
    println!(
        "{}network {}; 512x512, {cores} cores, best (median) of {REPEAT} after a warm-up",
        made.trim_end().to_string() + "\n",
        model.display()
    );
    println!("onnxruntime, {cores} threads: {ort_best:.3} s ({ort_median:.3})");
    println!("tract, 1 thread:             {one_best:.3} s ({one_median:.3})");
    println!("tract, {cores} threads:             {all_best:.3} s ({all_median:.3})");
    println!("engine onnxruntime, {cores} threads: {engine_best:.3} s ({engine_median:.3})");
    println!(
        "tract ({cores} threads) / onnxruntime: {:.2}x (best), {:.2}x (median)",
        all_best / ort_best,
        all_median / ort_median
    );
    println!(
        "engine onnxruntime / onnxruntime: {:.2}x (best), {:.2}x (median); its directions \
         within {engine_worst:.4} deg of tract's",
        engine_best / ort_best,
        engine_median / ort_median
    );
    println!(
        "direction agreement over {} pixels with |d| >= 0.05: {:.3}% within 0.1 deg, 99.9th \
         percentile {:.4} deg, max {:.4} deg",
        errors.len(),
        100.0 * within,
        errors[(errors.len() as f64 * 0.999) as usize],
        errors.last().copied().unwrap_or(0.0)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
