//! Varied mannequins and looks for the strand-map network's data
//! (`plugins/onnx/model/strand_net/`): the simulator examples `orientation_data` and the runner's
//! `loop_orientation_data` draw their worlds here, so both splits of both recipes come from one
//! distribution. The training draws never use the held-out styles (`part-7-3`, i.e. a parting
//! at 62–78 % of the hairline, and `swept-right`) nor layout seeds below 1000 (the experiments'
//! mannequin is layout seed 1); the held-out draws use layout seeds below 1000 and the styles
//! `part-7-3`, `swept-right`, `natural` and `part-5-5`.

use crate::WorldOptions;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::ops::Range;

/// A training style: natural, swept-left, or a parting away from the held-out 62–78 %.
pub fn train_style(rng: &mut ChaCha8Rng) -> String {
    match rng.gen_range(0..4) {
        0 => "natural".into(),
        1 => "swept-left".into(),
        _ => loop {
            let f: f64 = rng.gen_range(0.15..0.85);
            if !(0.62..=0.78).contains(&f) {
                break format!("part:{f:.3}");
            }
        },
    }
}

pub fn held_out_style(rng: &mut ChaCha8Rng) -> String {
    ["part-7-3", "swept-right", "natural", "part-5-5"][rng.gen_range(0..4)].into()
}

/// The layout seeds of a split's heads.
pub fn layout_seeds(held_out: bool) -> Range<u64> {
    if held_out {
        1..1000
    } else {
        1000..1_000_000
    }
}

fn color(rng: &mut ChaCha8Rng, lo: [u8; 3], hi: [u8; 3]) -> [u8; 3] {
    // one brightness along the lo → hi line, plus a small tint per channel
    let t: f64 = rng.gen();
    let mut c = [0u8; 3];
    for k in 0..3 {
        let v = lo[k] as f64 + t * (hi[k] as f64 - lo[k] as f64) + rng.gen_range(-8.0..8.0);
        c[k] = v.clamp(0.0, 255.0) as u8;
    }
    c
}

fn light(rng: &mut ChaCha8Rng) -> [f64; 3] {
    [
        rng.gen_range(-0.8..0.8),
        rng.gen_range(-0.9..-0.1),
        rng.gen_range(-1.2..-0.6),
    ]
}

/// A mannequin and its look: initial and target style, root layout, strand count, lengths and
/// width, initial-style noise, colours, light, head pose and camera noise.
pub fn world(rng: &mut ChaCha8Rng, held_out: bool) -> WorldOptions {
    let mut o = WorldOptions::default();
    let style = |rng: &mut ChaCha8Rng| {
        if held_out {
            held_out_style(rng)
        } else {
            train_style(rng)
        }
    };
    o.initial = style(rng);
    o.target = style(rng);
    o.hair.layout_seed = rng.gen_range(layout_seeds(held_out));
    o.hair.strands = rng.gen_range(350..1000);
    o.hair.length_min = rng.gen_range(0.035..0.07);
    o.hair.length_max = o.hair.length_min + rng.gen_range(0.02..0.06);
    o.hair.width_px = rng.gen_range(1.5..3.0);
    o.hair.initial_noise_deg = rng.gen_range(0.0..12.0);
    o.hair.color_variation = rng.gen_range(0.1..0.4);
    o.noise.rgb = rng.gen_range(1.0..6.0);
    o.view.hair_color = color(rng, [20, 14, 10], [170, 130, 80]);
    o.view.skin_color = color(rng, [150, 105, 80], [240, 205, 180]);
    o.view.light = light(rng);
    o.view.shift = [
        rng.gen_range(-0.015..0.015),
        rng.gen_range(-0.015..0.015),
        rng.gen_range(-0.02..0.04),
    ];
    o.view.rotation_deg = [
        rng.gen_range(-8.0..8.0),
        rng.gen_range(-8.0..8.0),
        rng.gen_range(-5.0..5.0),
    ];
    o.view.scale = rng.gen_range(0.9..1.1);
    o
}

/// The hairline of `o` raised or lowered, and a target head of its own (its layout from
/// `seeds`, strand count, lengths and hairline), shown as the mannequin's own hair with
/// probability `same_head`.
pub fn another_head(rng: &mut ChaCha8Rng, o: &mut WorldOptions, seeds: Range<u64>, same_head: f64) {
    o.hair.hairline = rng.gen_range(-0.02..0.06);
    let t = &mut o.target_view;
    t.same_head = rng.gen_bool(same_head);
    t.layout_seed = rng.gen_range(seeds);
    t.strands = rng.gen_range(350..1000);
    t.length_min = rng.gen_range(0.035..0.08);
    t.length_max = t.length_min + rng.gen_range(0.02..0.06);
    t.hairline = rng.gen_range(-0.02..0.06);
}
