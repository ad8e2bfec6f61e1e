//! Varied mannequins and looks for the strand-map network's data
//! (`plugins/onnx/model/strand_net/`): the simulator examples `orientation_data` and the runner's
//! `loop_orientation_data` draw their worlds here, so both splits of both recipes come from one
//! distribution. The training draws never use the held-out styles (`part-7-3`, i.e. a parting
//! at 62–78 % of the hairline, and `swept-right`) nor layout seeds below 1000 (the experiments'
//! mannequin is layout seed 1); the held-out draws use layout seeds below 1000 and the styles
//! `part-7-3`, `swept-right`, `natural` and `part-5-5`.

use crate::WorldOptions;
use hairloop_api::{GroundTruth, RgbImage};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::ops::Range;
use std::path::{Path, PathBuf};

/// The layout seeds of the held-out heads once the frame's hair and its target are both
/// drawn: 1 is the experiments' mannequin and 2 its default target head, so neither is held out.
pub const HELD_OUT_HEADS: Range<u64> = 3..1000;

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

/// The layout seeds a split's [`world`] draws from. The held-out range starts at 1 (so the
/// first draws of `orientation_data`'s splits stay what they were); recipes that draw a target
/// head too redraw the mannequin's from [`HELD_OUT_HEADS`].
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

/// The frames of a data split, written as the training script reads them: `DIR/rgb.u8`
/// (N×H×W×3), `DIR/mask.u8` (N×H×W, 1 = hair), `DIR/angle.f32` (N×H×W, little-endian, the root →
/// tip direction in image axes, 0 off the hair) and, on [`finish`](Self::finish),
/// `DIR/meta.json` (the split, the size and each frame's description).
pub struct FrameWriter {
    dir: PathBuf,
    rgb: BufWriter<File>,
    mask: BufWriter<File>,
    angle: BufWriter<File>,
    size: (usize, usize),
    frames: Vec<serde_json::Value>,
}

impl FrameWriter {
    pub fn create(dir: &Path) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let open = |name: &str| File::create(dir.join(name)).map(BufWriter::new);
        Ok(FrameWriter {
            dir: dir.to_path_buf(),
            rgb: open("rgb.u8")?,
            mask: open("mask.u8")?,
            angle: open("angle.f32")?,
            size: (0, 0),
            frames: Vec::new(),
        })
    }

    /// One frame: its image, the truth's hair mask and directed orientation, and `meta`.
    pub fn push(
        &mut self,
        rgb: &RgbImage,
        truth: &GroundTruth,
        meta: serde_json::Value,
    ) -> std::io::Result<()> {
        self.size = (rgb.width(), rgb.height());
        for p in rgb.data() {
            self.rgb.write_all(p)?;
        }
        let mask: Vec<u8> = truth.hair_mask.data().iter().map(|&m| m as u8).collect();
        self.mask.write_all(&mask)?;
        for (a, &m) in truth.orientation.angle.data().iter().zip(&mask) {
            let a = if m == 1 { *a } else { 0.0 };
            self.angle.write_all(&a.to_le_bytes())?;
        }
        self.frames.push(meta);
        Ok(())
    }

    /// Flushes the frames and writes `meta.json` with `extra`'s fields beside them.
    pub fn finish(mut self, split: &str, extra: serde_json::Value) -> std::io::Result<()> {
        self.rgb.flush()?;
        self.mask.flush()?;
        self.angle.flush()?;
        let mut meta = serde_json::json!({
            "split": split, "count": self.frames.len(), "width": self.size.0,
            "height": self.size.1, "frames": self.frames,
        });
        if let (Some(m), serde_json::Value::Object(e)) = (meta.as_object_mut(), extra) {
            m.extend(e);
        }
        let text = serde_json::to_string_pretty(&meta).map_err(std::io::Error::other)?;
        std::fs::write(self.dir.join("meta.json"), text)
    }
}
