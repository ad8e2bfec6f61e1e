//! `hairloop orient` as a whole process — what a single-shot command pays: start-up, reading
//! the photo and the mask, building the extractor, the kernel spectra computed cold, the field
//! (the bank's passes and smoothing), writing the picture and the `.npy` — against the
//! straightforward OpenCV bank alone (`bench/gabor_reference.py`: getGaborKernel + filter2D +
//! argmax, in a warm Python process), at 32 and 180 orientations, 17×17 kernels, on a 512²
//! synthetic hair photo with a full-frame mask.
//!
//!     pip install "opencv-python-headless<5" numpy
//!     cargo bench -p hairloop --bench orient_process
//!
//! `HAIRLOOP_PYTHON` names the interpreter (default `python3`); `HAIRLOOP_ORIENT_BINARIES`, a
//! colon-separated list of `hairloop` executables, times each of them in turn against the same
//! reference (e.g. the builds before and after a change; default: this build's). The argmax
//! agreement with the reference is `cargo bench -p hairloop-gabor --bench vs_opencv`'s (the
//! same bank in process).

use hairloop::image_io;
use hairloop_api::Grid;
use hairloop_gabor::synthetic::synthetic_hair;
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

const SIZE: usize = 512;
const REPEAT: usize = 7;

fn main() {
    let dir = std::env::temp_dir().join(format!("hairloop-orient-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let hair = synthetic_hair(SIZE, SIZE, 2024);
    let (photo, mask) = (dir.join("photo.png"), dir.join("mask.png"));
    image_io::write_rgb(&photo, &hair.rgb).expect("write the photo");
    image_io::write_gray(&mask, &Grid::new(SIZE, SIZE, 255u8)).expect("write the mask");
    let gray = dir.join("gray.f32");
    let bytes: Vec<u8> = hair
        .rgb
        .to_gray()
        .data()
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    std::fs::write(&gray, bytes).expect("write the grey image");
    let python = std::env::var("HAIRLOOP_PYTHON").unwrap_or_else(|_| "python3".into());
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../bench/gabor_reference.py");
    let binaries: Vec<String> = match std::env::var("HAIRLOOP_ORIENT_BINARIES") {
        Ok(list) => list.split(':').map(str::to_string).collect(),
        Err(_) => vec![env!("CARGO_BIN_EXE_hairloop").to_string()],
    };
    let cores = hairloop_api::parallel::threads(0);
    println!(
        "{SIZE}x{SIZE} synthetic hair photo, full-frame mask, kernel 17, {cores} cores; \
         best (median) of {REPEAT}"
    );
    for n in [32usize, 180] {
        let out = Command::new(&python)
            .arg(&script)
            .args(["--input", gray.to_str().unwrap()])
            .args(["--width", &SIZE.to_string(), "--height", &SIZE.to_string()])
            .args(["--orientations", &n.to_string(), "--repeat", "5"])
            .args(["--output", dir.join("bins.u16").to_str().unwrap()])
            .output()
            .unwrap_or_else(|e| panic!("cannot run {python}: {e}"));
        assert!(
            out.status.success(),
            "{}: {}\n(pip install \"opencv-python-headless<5\" numpy)",
            script.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        let report: serde_json::Value = serde_json::from_slice(&out.stdout)
            .expect("the reference script prints one JSON object");
        let reference = report["best_s"].as_f64().expect("best_s");
        let run = |binary: &str| {
            let start = Instant::now();
            let o = Command::new(binary)
                .arg("orient")
                .arg(&photo)
                .arg("--mask")
                .arg(&mask)
                .args(["--erosion", "1", "--orientation", "gabor"])
                .args(["--set", &format!("orientation.orientations={n}")])
                .args(["--set", "orientation.kernel_size=17"])
                .arg("--out")
                .arg(dir.join("orient.png"))
                .output()
                .unwrap_or_else(|e| panic!("cannot run {binary}: {e}"));
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            start.elapsed().as_secs_f64()
        };
        // the binaries take turns, so a drift in the machine's speed reaches each alike
        let mut times = vec![Vec::new(); binaries.len()];
        for _ in 0..REPEAT {
            for (binary, t) in binaries.iter().zip(&mut times) {
                t.push(run(binary));
            }
        }
        for (binary, mut times) in binaries.iter().zip(times) {
            times.sort_by(f64::total_cmp);
            let (best, median) = (times[0], times[REPEAT / 2]);
            let which = if binaries.len() > 1 {
                format!(" [{binary}]")
            } else {
                String::new()
            };
            println!(
                "N = {n:3}: OpenCV bank alone {:.0} ms; hairloop orient (process) {:.0} ms \
                 ({:.0}); {:.1}x (best), {:.1}x (median){which}",
                reference * 1e3,
                best * 1e3,
                median * 1e3,
                reference / best,
                reference / median
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
