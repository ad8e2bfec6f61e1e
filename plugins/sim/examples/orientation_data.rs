//! Training and held-out data for the strand-map network (`plugins/onnx/model/strand_net/`):
//! simulator captures with their ground-truth hair mask and directed orientation.
//!
//! `cargo run --release -p hairloop-sim --example orientation_data -- SPLIT COUNT DIR`
//!
//! SPLIT is `train`, `held-out` or `combed` (below). Every frame draws its own mannequin and look: root layout
//! (`hair.layout_seed`), strand count, lengths and width, initial style and its noise, a number
//! of scripted strokes towards a second style (combed states), hair and skin colour, light, head
//! pose and camera noise. The training split never uses the held-out styles (`part-7-3`, i.e. a
//! parting at 62–78 % of the hairline, and `swept-right`) nor layout seeds below 1000 (the
//! experiments' mannequin is layout seed 1); the held-out split draws layout seeds below 1000
//! and the styles `part-7-3`, `swept-right`, `natural` and `part-5-5`.
//!
//! SPLIT `combed` draws as `held-out` does (layout seeds 3–999 for both heads), then combs as a
//! closed loop's late iterations leave hair: a raised or lowered hairline, and log-uniform 1–150
//! strokes (a quarter of the frames none), each along a strand picked at random of the second
//! style laid out on this head (40 %) or on another head (60 %: its own layout, strand count,
//! lengths and hairline), from 4–16 mm before its root, pressed 2–6 mm in. Crossing strands
//! are common there; `plugins/onnx/model/strand_net/crossings.py` measures on it.
//!
//! Writes `DIR/rgb.u8` (N×H×W×3), `DIR/mask.u8` (N×H×W, 1 = hair), `DIR/angle.f32` (N×H×W,
//! little-endian, the root → tip direction in image axes, 0 off the hair) and `DIR/meta.json`
//! (the size and each frame's parameters).

use hairloop_api::{Arm, World};
use hairloop_sim::{script, variety, SimArm, SimWorld, Style, WorldOptions};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

/// A frame's world and its number of strokes. `combed` (implies `held_out`) draws the loop-like
/// combing after everything else, so `train` and `held-out` frames stay what they were.
fn options(rng: &mut ChaCha8Rng, held_out: bool, combed: bool) -> (WorldOptions, usize) {
    let mut o = variety::world(rng, held_out);
    let strokes = if rng.gen_bool(0.3) {
        0
    } else {
        rng.gen_range(1..40)
    };
    if !combed {
        return (o, strokes);
    }
    o.hair.layout_seed = rng.gen_range(variety::HELD_OUT_HEADS);
    variety::another_head(rng, &mut o, variety::HELD_OUT_HEADS, 0.4);
    let strokes = if rng.gen_bool(0.25) {
        0
    } else {
        150f64.powf(rng.gen::<f64>()).round() as usize
    };
    (o, strokes)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: orientation_data train|held-out|combed COUNT DIR [CUTICLE_TILT_DEG]";
    let (split, count, dir, tilt) = match args.as_slice() {
        [s, n, d, tilt @ ..]
            if ["train", "held-out", "combed"].contains(&s.as_str()) && tilt.len() <= 1 =>
        {
            (
                s.clone(),
                n.parse::<usize>().expect(usage),
                PathBuf::from(d),
                // every frame's `hair.cuticle_tilt_deg` (0, the worlds' default, unless given)
                tilt.first().map_or(0.0, |t| t.parse::<f64>().expect(usage)),
            )
        }
        _ => panic!("{usage}"),
    };
    let combed = split == "combed";
    let held_out = combed || split == "held-out";
    let mut out = variety::FrameWriter::create(&dir).expect("create DIR and its files");
    // a stream per split, so no frame repeats across them
    let mut rng = ChaCha8Rng::seed_from_u64(match split.as_str() {
        "train" => 1,
        "held-out" => 2,
        _ => 3,
    });
    for i in 0..count {
        let (mut o, strokes) = options(&mut rng, held_out, combed);
        o.hair.cuticle_tilt_deg = tilt;
        let mut note = format!(
            "initial {} combed {strokes} strokes towards {}",
            o.initial, o.target
        );
        if combed && strokes > 0 && !o.target_view.same_head {
            note += " on another head";
        }
        let seed = rng.gen_range(0..u64::MAX / 2);
        let mut world = SimWorld::new(o.clone(), seed).expect("world");
        if strokes > 0 {
            let scene = world.scene();
            let style = Style::parse(&o.target).unwrap();
            let (hair, pose) = {
                let s = scene.lock().unwrap();
                let hair = match combed {
                    true => s.target_hair(style),
                    false => s.style_hair(style),
                };
                (hair, s.pose.clone())
            };
            let mut arm = SimArm::new(world.shared_state(), seed).expect("arm");
            if combed {
                // strands in random order, as a selector picks them; past the count they repeat
                let mut order: Vec<usize> = (0..hair.strands).collect();
                order.shuffle(&mut rng);
                for k in 0..strokes {
                    let (lead, press) = (rng.gen_range(0.004..0.016), rng.gen_range(0.002..0.006));
                    let (path, inward) =
                        script::strand_path(&hair, order[k % order.len()], &pose, lead);
                    arm.execute(&script::trajectory_along(&path, &inward, press, 0.025, k))
                        .expect("stroke");
                }
            } else {
                for t in script::target_strokes(&hair, &pose, strokes, 0.01, 0.004) {
                    arm.execute(&t).expect("stroke");
                }
            }
        }
        let obs = world.capture().expect("capture");
        let truth = obs.ground_truth.expect("the simulator gives ground truth");
        let meta = serde_json::json!({
            "seed": seed,
            "layout_seed": o.hair.layout_seed,
            "strands": o.hair.strands,
            "what": note,
        });
        out.push(&obs.rgb, &truth, meta).expect("write a frame");
        eprintln!("{split} {}/{count}: {note}", i + 1);
    }
    out.finish(&split, serde_json::json!({}))
        .expect("write meta.json");
}
