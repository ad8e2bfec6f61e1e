//! Columns: the reference's best of 5; our first call (kernel spectra computed), our best of
//! 5 after it (spectra cached, as in every later iteration of a run), our best of 5 with a
//! full-frame mask; ratios reference / ours (steady and first call); filters per pass.
//!
//! Side-by-side timing of `hairloop-gabor` against the straightforward OpenCV bank in
//! `bench/gabor_reference.py`, on the same 512×512 synthetic hair image, for 32 and 180
//! orientations; prints both times, their ratio, and the share of hair pixels whose bin is
//! within one bin of the reference's.
//!
//!     cargo bench -p hairloop-gabor --bench vs_opencv
//!
//! Needs `python3` with `opencv-python-headless<5` and numpy (`HAIRLOOP_PYTHON` overrides the
//! interpreter). Without them it still times this crate and says why the reference is missing.

use hairloop_api::Mask;
use hairloop_gabor::naive::bin_distance;
use hairloop_gabor::synthetic::synthetic_hair;
use hairloop_gabor::{GaborBank, GaborOptions};
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

const SIZE: usize = 512;
const REPEAT: usize = 5;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// (best, median) seconds of `f` over REPEAT runs.
fn time(mut f: impl FnMut()) -> (f64, f64) {
    let mut t = Vec::new();
    for _ in 0..REPEAT {
        let start = Instant::now();
        f();
        t.push(start.elapsed().as_secs_f64());
    }
    (t.iter().cloned().fold(f64::INFINITY, f64::min), median(t))
}

fn main() {
    let hair = synthetic_hair(SIZE, SIZE, 2024);
    let gray = hair.rgb.to_gray();
    let full = Mask::new(SIZE, SIZE, true);
    let dir = std::env::temp_dir().join(format!("hairloop-gabor-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let input = dir.join("gray.f32");
    let bytes: Vec<u8> = gray.data().iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(&input, bytes).expect("write gray image");
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../bench/gabor_reference.py");
    let python = std::env::var("HAIRLOOP_PYTHON").unwrap_or_else(|_| "python3".into());
    let threads = hairloop_api::parallel::threads(0);
    println!(
        "image {SIZE}x{SIZE}, hair pixels {} ({:.0}%), kernel 17, sigma 1.8, lambda 4, gamma 0.75, \
         {threads} cores, best of {REPEAT}",
        hair.mask.count(),
        100.0 * hair.mask.count() as f64 / (SIZE * SIZE) as f64
    );
    println!(
        "{:>5} {:>11} {:>11} {:>11} {:>11} {:>7} {:>7} {:>8} {:>9}",
        "N", "opencv s", "ours 1st s", "ours s", "frame s", "ratio", "1st", "filters", "within 1"
    );
    for n in [32usize, 180] {
        let defaults = GaborOptions::default();
        let options = GaborOptions {
            orientations: n,
            // HAIRLOOP_GABOR_TOLERANCE overrides the decomposition tolerance, to study its cost
            tolerance: std::env::var("HAIRLOOP_GABOR_TOLERANCE")
                .ok()
                .and_then(|t| t.parse().ok())
                .unwrap_or(defaults.tolerance),
            ..defaults
        };
        let output = dir.join(format!("bins{n}.u16"));
        let reference = Command::new(&python)
            .arg(&script)
            .args(["--input", input.to_str().unwrap()])
            .args(["--width", &SIZE.to_string(), "--height", &SIZE.to_string()])
            .args([
                "--orientations",
                &n.to_string(),
                "--repeat",
                &REPEAT.to_string(),
            ])
            .args(["--output", output.to_str().unwrap()])
            .output();
        let reference = match reference {
            Ok(out) if out.status.success() => {
                let line = String::from_utf8_lossy(&out.stdout).to_string();
                let report: serde_json::Value =
                    serde_json::from_str(&line).expect("the reference prints one JSON line");
                let best = report["best_s"].as_f64().expect("reference timing");
                let raw = std::fs::read(&output).expect("reference bins");
                let bins: Vec<u16> = raw
                    .chunks_exact(2)
                    .map(|b| u16::from_le_bytes([b[0], b[1]]))
                    .collect();
                Some((best, bins))
            }
            Ok(out) => {
                eprintln!("reference failed: {}", String::from_utf8_lossy(&out.stderr));
                None
            }
            Err(e) => {
                eprintln!("cannot run {python}: {e}");
                None
            }
        };
        // first call: kernel spectra computed (cold); later calls find them in the cache
        let start = Instant::now();
        let ours = GaborBank::new(options.clone())
            .unwrap()
            .respond(&gray, &hair.mask);
        let cold = start.elapsed().as_secs_f64();
        let (warm, _) = time(|| {
            GaborBank::new(options.clone())
                .unwrap()
                .respond(&gray, &hair.mask);
        });
        GaborBank::new(options.clone())
            .unwrap()
            .respond(&gray, &full);
        let (frame, _) = time(|| {
            GaborBank::new(options.clone())
                .unwrap()
                .respond(&gray, &full);
        });
        let filters = GaborBank::new(options.clone()).unwrap().filters();
        match reference {
            Some((best, bins)) => {
                let close = hair
                    .mask
                    .data()
                    .iter()
                    .zip(ours.bin.data().iter().zip(&bins))
                    .filter(|(&m, (&a, &b))| m && bin_distance(a, b, n) <= 1)
                    .count();
                println!(
                    "{n:>5} {best:>11.4} {cold:>11.4} {warm:>11.4} {frame:>11.4} {:>6.1}x {:>6.1}x {filters:>8} {:>8.2}%",
                    best / warm,
                    best / cold,
                    100.0 * close as f64 / hair.mask.count() as f64
                );
            }
            None => println!(
                "{n:>5} {:>11} {cold:>11.4} {warm:>11.4} {frame:>11.4} {:>7} {:>7} {filters:>8} {:>9}",
                "-", "-", "-", "-"
            ),
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
