//! `haar` on a real photograph (scikit-image's public-domain astronaut sample, see data/README.md).

use hairloop_api::nalgebra::{Point2, Vector2};
use hairloop_api::{
    Aligner, Grid, Intrinsics, Observation, RgbImage, RootHint, Similarity, StageContext,
    StageError,
};
use hairloop_haar::{
    similarity_from_pairs, HaarAligner, HaarDetector, HaarOptions, DEBIAN_CASCADES,
};
use std::path::{Path, PathBuf};

fn photo() -> RgbImage {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/astronaut_face.png");
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let (w, h) = (info.width as usize, info.height as usize);
    let pixels = buf[..w * h * 3]
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    Grid::from_vec(w, h, pixels).unwrap()
}

fn observation(rgb: RgbImage) -> Observation {
    let (w, h) = (rgb.width(), rgb.height());
    Observation {
        depth: Grid::new(w, h, 0.0),
        intrinsics: Intrinsics {
            fx: 300.0,
            fy: 300.0,
            cx: w as f64 / 2.0,
            cy: h as f64 / 2.0,
            width: w,
            height: h,
        },
        rgb,
        landmarks: None,
        supplied_mask: None,
        ground_truth: None,
        root_hint: RootHint::Up,
    }
}

fn cascades_present() -> bool {
    Path::new(DEBIAN_CASCADES)
        .join("haarcascade_eye.xml")
        .is_file()
}

#[test]
fn finds_the_face_and_both_eyes_in_the_photo() {
    assert!(
        cascades_present(),
        "install Debian's opencv-data for {DEBIAN_CASCADES}"
    );
    let mut d = HaarDetector::new(HaarOptions::default(), Path::new(".")).unwrap();
    let found = d.detect(&photo(), "test").unwrap();
    // eye centres read off the photo by hand: about (106, 100) and (150, 104)
    assert!(
        (found.left_eye - Vector2::new(106.0, 100.5)).norm() < 6.0,
        "{:?}",
        found.left_eye
    );
    assert!(
        (found.right_eye - Vector2::new(150.0, 104.0)).norm() < 6.0,
        "{:?}",
        found.right_eye
    );
    assert!(found.left_eye.x < found.right_eye.x);
}

#[test]
fn aligns_a_shifted_rotated_scaled_copy() {
    let target = photo();
    // the "current" frame: the same face moved by a known similarity
    let truth = Similarity::new(Vector2::new(-18.0, 12.0), 6f64.to_radians(), 1.12);
    let current = target.warp(&truth, 256, 256, [200, 200, 200], |g, x, y| {
        g.bilinear_rgb(x, y)
    });
    let mut aligner = HaarAligner::new(HaarOptions::default(), &StageContext::detached(0)).unwrap();
    let fit = aligner
        .align(&observation(target.clone()), &observation(current))
        .unwrap();
    // compare where the target's eyes land
    let mut d = HaarDetector::new(HaarOptions::default(), Path::new(".")).unwrap();
    let eyes = d.detect(&target, "target").unwrap();
    for e in [eyes.left_eye, eyes.right_eye] {
        let p = Point2::from(e);
        let err = (fit.transform_point(&p) - truth.transform_point(&p)).norm();
        assert!(err < 5.0, "eye {e:?} lands {err:.2} px from the truth");
    }
    assert!(
        (fit.scaling() - 1.12).abs() < 0.08,
        "scale {}",
        fit.scaling()
    );
}

#[test]
fn no_face_is_a_clear_error() {
    let mut aligner = HaarAligner::new(HaarOptions::default(), &StageContext::detached(0)).unwrap();
    let blank = observation(Grid::new(128, 128, [180, 170, 160]));
    match aligner.align(&blank, &observation(photo())) {
        Err(StageError::Input(m)) => assert!(m.contains("no face") && m.contains("target"), "{m}"),
        other => panic!("{other:?}"),
    }
    match aligner.align(&observation(photo()), &blank) {
        Err(StageError::Input(m)) => assert!(m.contains("current"), "{m}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn missing_cascade_and_bad_options_name_their_key() {
    let o = HaarOptions {
        face_cascade: "nowhere/face.xml".into(),
        ..HaarOptions::default()
    };
    match HaarDetector::new(o, Path::new("/tmp")) {
        Err(StageError::Options { key, message }) => {
            assert_eq!(key, "face_cascade");
            assert!(message.contains("/tmp/nowhere/face.xml"), "{message}");
        }
        other => panic!("{other:?}"),
    }
    let p = hairloop_haar::plugins();
    let t: toml::Table = toml::from_str("scale_factor = 1.0").unwrap();
    match (p[0].validate)(&t) {
        Err(StageError::Options { key, .. }) => assert_eq!(key, "scale_factor"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn two_point_similarity_is_exact() {
    let t = Similarity::new(Vector2::new(3.0, -2.0), 0.4, 0.9);
    let (a0, a1) = (Vector2::new(10.0, 20.0), Vector2::new(50.0, 25.0));
    let map = |v: Vector2<f64>| t.transform_point(&Point2::from(v)).coords;
    let s = similarity_from_pairs(a0, a1, map(a0), map(a1)).unwrap();
    let p = Point2::new(-7.0, 33.0);
    assert!((s.transform_point(&p) - t.transform_point(&p)).norm() < 1e-9);
    assert!(similarity_from_pairs(a0, a0, a0, a1).is_none());
}
