//! Orientation accuracy and speed on simulator renders: the Gabor bank (paper-table1's
//! parameters) and the committed strand-map network (`plugins/onnx/model/strand_net/`), each
//! against the simulator's ground truth over all eroded hair pixels (the mask perception gives
//! the extractor on paper-table1: the `sim` segmenter's mask closed by 9 px, eroded 15 × 15), the
//! network on the whole frame and on the window around the hair as paper-table1 runs it (the
//! same field, so the same error; the time differs).
//!
//! `cargo bench -p hairloop --bench orientation_accuracy`
//!
//! Frames: every style in the mannequin's look and in the target's look and pose, for world
//! seeds 1–3 (camera noise and initial brushing). The network never saw this mannequin's root
//! layout, nor `part-7-3` or `swept-right`, in training.

use hairloop_api::{Mask, Observation, OrientationExtractor, World};
use hairloop_gabor::{GaborExtractor, GaborOptions};
use hairloop_onnx::{OnnxExtractor, OnnxOptions};
use hairloop_sim::{SimWorld, WorldOptions};
use std::time::Instant;

const STYLES: [&str; 5] = [
    "natural",
    "part-5-5",
    "part-7-3",
    "swept-left",
    "swept-right",
];

struct Tally {
    name: &'static str,
    extractor: Box<dyn OrientationExtractor>,
    undirected: Vec<f64>,
    directed: Vec<f64>,
    seconds: Vec<f64>,
}

impl Tally {
    fn new(name: &'static str, extractor: Box<dyn OrientationExtractor>) -> Tally {
        Tally {
            name,
            extractor,
            undirected: Vec::new(),
            directed: Vec::new(),
            seconds: Vec::new(),
        }
    }
}

fn frames() -> Vec<(String, Observation)> {
    let mut out = Vec::new();
    for seed in 1..=3 {
        for style in STYLES {
            let o = WorldOptions {
                initial: style.into(),
                target: style.into(),
                ..WorldOptions::default()
            };
            let mut w = SimWorld::new(o, seed).expect("world");
            out.push((
                format!("{style} seed {seed}"),
                w.capture().expect("capture"),
            ));
            let target = w.target(None).expect("target");
            out.push((format!("{style} seed {seed} (target look)"), target));
        }
    }
    out
}

fn main() {
    let root = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    // at the frame's own size; `crop_margin` 0 = the whole frame, 48 = paper-table1's window
    let strand_net = |crop_margin: usize, mirror_average: bool| {
        let options = OnnxOptions {
            model: "plugins/onnx/model/strand_net/strand_net.onnx".into(),
            input_width: 0,
            input_height: 0,
            crop_margin,
            mirror_average,
            ..OnnxOptions::default()
        };
        OnnxExtractor::new(options, root).expect("strand_net.onnx")
    };
    let gabor = GaborExtractor::new(GaborOptions {
        kernel_size: 17,
        sigma: 2.0,
        lambda: 4.0,
        gamma: 0.4,
        ..GaborOptions::default()
    })
    .expect("gabor");
    let mut tallies = [
        Tally::new("gabor (paper-table1-gabor)", Box::new(gabor)),
        Tally::new(
            "onnx strand_net, whole frame",
            Box::new(strand_net(0, false)),
        ),
        Tally::new(
            "onnx strand_net, window (paper-table1)",
            Box::new(strand_net(48, false)),
        ),
        Tally::new(
            "onnx strand_net, window, mirror-averaged",
            Box::new(strand_net(48, true)),
        ),
    ];
    let names: Vec<&str> = tallies.iter().map(|t| t.name).collect();
    println!("| frame | {} |", names.join(" | "));
    println!("|---|{}", "---|".repeat(tallies.len()));
    for (what, obs) in frames() {
        let truth = obs.ground_truth.as_ref().expect("sim gives ground truth");
        let mask = hairloop_segment::close(&truth.hair_mask, 9).erode(15);
        let scored = Mask::from_fn(mask.width(), mask.height(), |x, y| {
            mask[(x, y)] && truth.hair_mask[(x, y)]
        });
        let mut cells = Vec::new();
        for t in tallies.iter_mut() {
            // timed the second time on the frame: tract makes its plan for a new input size
            // (a window's) on first use, once per size in a run
            t.extractor.extract(&obs.rgb, &mask).expect("extract");
            let start = Instant::now();
            let field = t.extractor.extract(&obs.rgb, &mask).expect("extract");
            t.seconds.push(start.elapsed().as_secs_f64());
            let u = field
                .mean_error(&truth.orientation, &scored, false)
                .expect("hair pixels")
                .to_degrees();
            t.undirected.push(u);
            if field.directed {
                let d = field
                    .mean_error(&truth.orientation, &scored, true)
                    .expect("hair pixels")
                    .to_degrees();
                t.directed.push(d);
                cells.push(format!("{u:.1}° ({d:.1}° directed)"));
            } else {
                cells.push(format!("{u:.1}°"));
            }
        }
        println!("| {what} | {} |", cells.join(" | "));
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let max = |v: &[f64]| v.iter().copied().fold(f64::NAN, f64::max);
    println!();
    for t in &tallies {
        println!(
            "{}: mean {:.2}°, worst frame {:.2}° (undirected){}; {:.0} ms per 512² frame",
            t.name,
            mean(&t.undirected),
            max(&t.undirected),
            if t.directed.is_empty() {
                String::new()
            } else {
                format!("; directed mean {:.2}°", mean(&t.directed))
            },
            1000.0 * mean(&t.seconds),
        );
    }
}
