//! The example set of the README: the full capture files of the natural state in
//! `DIR/natural/`, and `DIR/styles.png`, a contact sheet (each panel downsampled to half size):
//! natural, part-5-5, part-7-3 / swept-left, the part-5-5 target as the world shows it (own
//! colours and head pose), and the natural head after 30 scripted strokes towards part-5-5.
//! `cargo run --release -p hairloop-sim --example render_styles -- [DIR]`

use hairloop_api::{Arm, Observation, RgbImage, World};
use hairloop_sim::{script, SimArm, SimWorld, Style, WorldOptions};
use std::path::PathBuf;

fn capture_in(style: &str) -> Observation {
    let o = WorldOptions {
        initial: style.into(),
        ..Default::default()
    };
    SimWorld::new(o, 1)
        .expect("world")
        .capture()
        .expect("capture")
}

/// 2 × 2 box filter.
fn half(img: &RgbImage) -> RgbImage {
    RgbImage::from_fn(img.width() / 2, img.height() / 2, |x, y| {
        let mut acc = [0u32; 3];
        for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            let p = &img[(2 * x + dx, 2 * y + dy)];
            for k in 0..3 {
                acc[k] += p[k] as u32;
            }
        }
        acc.map(|v| ((v + 2) / 4) as u8)
    })
}

fn main() {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "reports/examples/sim".into()),
    );
    let natural = capture_in("natural");
    hairloop_sim::output::write_observation(&natural, &dir.join("natural")).expect("write");

    let mut world = SimWorld::new(WorldOptions::default(), 1).expect("world");
    let target = world.target(None).expect("target");
    let scene = world.scene();
    let (hair, pose) = {
        let s = scene.lock().unwrap();
        (
            s.style_hair(Style::parse("part-5-5").unwrap()),
            s.pose.clone(),
        )
    };
    let mut arm = SimArm::new(world.shared_state(), 1).expect("arm");
    for t in script::target_strokes(&hair, &pose, 30, 0.01, 0.004) {
        arm.execute(&t).expect("stroke");
    }
    let combed = world.capture().expect("capture");

    let panels = [
        half(&natural.rgb),
        half(&capture_in("part-5-5").rgb),
        half(&capture_in("part-7-3").rgb),
        half(&capture_in("swept-left").rgb),
        half(&target.rgb),
        half(&combed.rgb),
    ];
    let (pw, ph) = (panels[0].width(), panels[0].height());
    let sheet = RgbImage::from_fn(pw * 3, ph * 2, |x, y| {
        panels[(y / ph) * 3 + x / pw][(x % pw, y % ph)]
    });
    let file = std::fs::File::create(dir.join("styles.png")).expect("create styles.png");
    let mut enc = png::Encoder::new(
        std::io::BufWriter::new(file),
        sheet.width() as u32,
        sheet.height() as u32,
    );
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let data: Vec<u8> = sheet.data().iter().flatten().copied().collect();
    enc.write_header()
        .and_then(|mut w| w.write_image_data(&data))
        .expect("write styles.png");
    println!(
        "wrote {} and {}",
        dir.join("natural").display(),
        dir.join("styles.png").display()
    );
}
