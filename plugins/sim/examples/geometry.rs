//! Prints where the mannequin and its hair are (camera frame and pixels), for hand–eye and
//! workspace defaults: `cargo run -p hairloop-sim --example geometry`.

fn main() {
    let world = hairloop_sim::SimWorld::new(Default::default(), 1).expect("world");
    let k = world.intrinsics();
    let scene = world.scene();
    let s = scene.lock().unwrap();
    let (mut lo, mut hi) = (
        hairloop_api::Vec3::repeat(f64::MAX),
        hairloop_api::Vec3::repeat(f64::MIN),
    );
    let (mut plo, mut phi) = (
        hairloop_api::Vec2::repeat(f64::MAX),
        hairloop_api::Vec2::repeat(f64::MIN),
    );
    for p in &s.hair.pos {
        let c = s.pose.to_camera(p);
        lo = lo.inf(&c);
        hi = hi.sup(&c);
        let px = k.project(&c);
        plo = plo.inf(&px);
        phi = phi.sup(&px);
    }
    println!("intrinsics {k:?}");
    println!(
        "head centre {:?} radii {:?}",
        s.pose.centre.as_slice(),
        hairloop_sim::head::RADII
    );
    println!(
        "hair particles, camera frame: min {:?} max {:?}",
        lo.as_slice(),
        hi.as_slice()
    );
    println!(
        "hair particles, pixels: min {:?} max {:?}",
        plo.as_slice(),
        phi.as_slice()
    );
}
