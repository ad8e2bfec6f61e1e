//! One planning step on a 512² frame of world `sim` (goal ≤ 20 ms in release; `predictive`,
//! 64 candidate strokes: ≤ 200 ms):
//! `cargo bench -p hairloop-plan --bench plan_step`.

#[path = "../tests/support/sim_frame.rs"]
mod sim_frame;

use hairloop_api::StrandSelector;
use hairloop_plan::{draw_overlay, plan_avoiding, PlanningConfig};
use std::time::{Duration, Instant};

const REPEATS: usize = 40;

fn measure(
    name: &str,
    frame: &sim_frame::SimFrame,
    selector: &mut dyn StrandSelector,
    cfg: &PlanningConfig,
) {
    let mut times: Vec<Duration> = Vec::with_capacity(REPEATS);
    let mut strokes = 0;
    let cpu_before = cpu_seconds();
    for i in 0..REPEATS {
        let start = Instant::now();
        let p = plan_avoiding(&frame.input(i as u64), Some(&frame.keep_out), selector, cfg)
            .expect("planning");
        times.push(start.elapsed());
        strokes += p.strokes.len();
    }
    let cpu_ms =
        cpu_seconds().map(|after| (after - cpu_before.unwrap_or(after)) * 1e3 / REPEATS as f64);
    times.sort();
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let mean = times.iter().map(|d| ms(*d)).sum::<f64>() / REPEATS as f64;
    println!(
        "plan step, selector {name:<12} strokes/iteration {}: CPU {} ms/step; wall median {:.2} ms, mean {:.2} ms, min {:.2} ms, max {:.2} ms ({} strokes over {REPEATS} runs)",
        cfg.strokes_per_iteration,
        cpu_ms.map_or("?".into(), |v| format!("{v:.2}")),
        ms(times[REPEATS / 2]),
        mean,
        ms(times[0]),
        ms(times[REPEATS - 1]),
        strokes
    );
}

/// This process's user + system CPU time (Linux /proc), which other work on a shared
/// machine does not inflate the way it inflates wall time.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // fields after the parenthesised command name; utime and stime are the 14th and 15th
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0) // USER_HZ is 100 on Linux
}

fn main() {
    // `cargo test --benches` passes --bench too; only time when asked to bench
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    for (close, erosion) in [(1, 15), (1, 0), (9, 15)] {
        bench_frame(close, erosion);
    }
}

fn bench_frame(close: usize, erosion: usize) {
    // (9, 15) is the experiments' setting: segmenter `sim` closes the mask by 9 px first
    let frame = sim_frame::SimFrame::segmented(1, close, erosion);
    println!(
        "frame {}×{}, closing {close} px, erosion {erosion} px, score {:.4} rad, current mask {} px",
        frame.current.width(),
        frame.current.height(),
        frame.difference.score,
        frame.current_mask.count()
    );
    for strokes in [1, 3] {
        let cfg = PlanningConfig {
            strokes_per_iteration: strokes,
            ..PlanningConfig::default()
        };
        let mut rc = hairloop_root_centric::RootCentric::new(Default::default());
        measure("root-centric", &frame, &mut rc, &cfg);
        let mut random = hairloop_random::RandomSelector::new(
            hairloop_random::Variant::Anywhere,
            Default::default(),
        );
        measure("random", &frame, &mut random, &cfg);
        // 64 candidate strokes (pool, built by the pipeline, judged by the model), greedy
        let mut predictive = hairloop_predictive::Predictive::new(Default::default());
        measure("predictive", &frame, &mut predictive, &cfg);
        // the same on one thread: the footprints' cost without the cores sharing it
        predictive.options.threads = 1;
        measure("predictive/1", &frame, &mut predictive, &cfg);
        // the effect model alone (`learned = false`): footprints over less of the hair
        let mut effect =
            hairloop_predictive::Predictive::new(hairloop_predictive::PredictiveOptions {
                learned: false,
                ..Default::default()
            });
        measure("predictive/e", &frame, &mut effect, &cfg);
    }
    // the experiments' setting: both fields averaged before tracing
    let cfg = PlanningConfig {
        trace_smoothing: 3.0,
        ..PlanningConfig::default()
    };
    println!("trace_smoothing {} px:", cfg.trace_smoothing);
    let mut rc = hairloop_root_centric::RootCentric::new(Default::default());
    measure("root-centric", &frame, &mut rc, &cfg);
    let mut random = hairloop_random::RandomSelector::new(
        hairloop_random::Variant::Anywhere,
        Default::default(),
    );
    measure("random", &frame, &mut random, &cfg);
    let mut predictive = hairloop_predictive::Predictive::new(Default::default());
    measure("predictive", &frame, &mut predictive, &cfg);
    let cfg = PlanningConfig::default();
    let mut rc = hairloop_root_centric::RootCentric::new(Default::default());
    let p = plan_avoiding(&frame.input(0), Some(&frame.keep_out), &mut rc, &cfg).expect("planning");
    let start = Instant::now();
    let img = draw_overlay(&frame.observation.rgb, &p, &frame.difference);
    println!(
        "overlay {}×{}: {:.2} ms",
        img.width(),
        img.height(),
        start.elapsed().as_secs_f64() * 1e3
    );
}
