//! Benchmarks of world `sim` at its defaults (512², 600 strands × 24 particles):
//! one capture (render, noise, ground truth) and one stroke's execution (comb, plasticity,
//! settling). `cargo bench -p hairloop-sim`; prints the median and the range of the runs.

use hairloop_api::{Arm, World};
use hairloop_sim::{script, SimArm, SimWorld, Style, WorldOptions};
use std::time::{Duration, Instant};

/// CPU seconds this process has used (user + system), from /proc (Linux); the machine is
/// shared, so wall-clock times include waiting for a core and CPU time is reported beside them.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // fields after the parenthesised command name; utime and stime are the 12th and 13th
    let rest = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

/// Runs `f` `runs` times; prints wall-clock median/min/max and mean CPU time per run.
fn bench<T>(name: &str, runs: usize, mut f: impl FnMut() -> T) {
    let cpu0 = cpu_seconds();
    let mut times = Vec::with_capacity(runs);
    for _ in 0..runs {
        let t = Instant::now();
        std::hint::black_box(f());
        times.push(t.elapsed());
    }
    let cpu = (cpu_seconds() - cpu0) / runs as f64;
    report(name, times);
    println!("{:<32} cpu mean {:8.3} ms", "", cpu * 1e3);
}

fn report(name: &str, mut times: Vec<Duration>) {
    times.sort();
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    println!(
        "{name:<32} median {:8.3} ms   min {:8.3} ms   max {:8.3} ms   ({} runs)",
        ms(times[times.len() / 2]),
        ms(times[0]),
        ms(times[times.len() - 1]),
        times.len()
    );
}

fn main() {
    let mut world = SimWorld::new(WorldOptions::default(), 1).expect("default world");
    // warm up, then time captures
    world.capture().expect("capture");
    bench("capture 512x512 (render+truth)", 100, || {
        world.capture().expect("capture")
    });

    // its parts: the hair raster and the noise/quantisation pass
    let o = WorldOptions::default();
    let k = hairloop_sim::intrinsics(&o);
    let look = hairloop_sim::render::Appearance {
        hair: [92.0, 62.0, 40.0],
        skin: [228.0, 186.0, 158.0],
        light: hairloop_api::Vec3::new(-0.35, -0.6, -1.0).normalize(),
        hairline: 0.0,
        cuticle_tilt: 0.0,
    };
    let (hair, pose) = {
        let scene = world.scene();
        let s = scene.lock().unwrap();
        (s.hair.clone(), s.pose.clone())
    };
    let face = hairloop_sim::render::render_face(&k, &pose, &look);
    bench("  hair raster", 100, || {
        hairloop_sim::render::render_hair(&k, &pose, &look, &hair, &face, 2.0, true)
    });
    bench("  hair raster, truth only", 100, || {
        hairloop_sim::render::render_hair(&k, &pose, &look, &hair, &face, 2.0, false)
    });
    let frame = hairloop_sim::render::render_hair(&k, &pose, &look, &hair, &face, 2.0, true);
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
    bench("  noise + quantise", 100, || {
        hairloop_sim::render::finish(&frame, 3.0, 0.0005, &mut rng)
    });

    let (target, pose) = {
        let scene = world.scene();
        let s = scene.lock().unwrap();
        (
            s.style_hair(Style::parse("part-5-5").unwrap()),
            s.pose.clone(),
        )
    };
    let strokes = script::target_strokes(&target, &pose, 40, 0.01, 0.004);
    let mut arm = SimArm::new(world.shared_state(), 2).expect("arm");
    let mut length = 0.0;
    let mut next = strokes.iter().cycle();
    bench("one stroke (comb+settle)", 80, || {
        let t = next.next().expect("strokes");
        arm.execute(t).expect("stroke");
        length += arm.last.as_ref().map(|r| r.path_length).unwrap_or(0.0);
    });
    println!(
        "  mean comb path per stroke {:.1} cm (approach and retreat included)",
        100.0 * length / 80.0
    );

    bench("world construction", 5, || {
        SimWorld::new(WorldOptions::default(), 1).expect("world")
    });
}
