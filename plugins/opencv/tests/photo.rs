//! `haar` on a real photograph (scikit-image's public-domain astronaut sample, see data/README.md).

use hairloop_api::nalgebra::{Point2, Vector2};
use hairloop_api::{
    Aligner, Grid, Intrinsics, Observation, RgbImage, RootHint, Similarity, StageContext,
    StageError,
};
use hairloop_opencv::{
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
    let p = hairloop_opencv::plugins();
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

/// The astronaut's hair traced by hand on the photo (outer outline clockwise from the lower
/// left, then the hairline back across the forehead), good to a few pixels.
const HAIR_OUTLINE: [(f64, f64); 28] = [
    (76.0, 120.0),
    (66.0, 105.0),
    (58.0, 85.0),
    (58.0, 65.0),
    (65.0, 50.0),
    (80.0, 38.0),
    (95.0, 28.0),
    (110.0, 20.0),
    (135.0, 15.0),
    (160.0, 18.0),
    (180.0, 28.0),
    (195.0, 42.0),
    (203.0, 60.0),
    (206.0, 80.0),
    (200.0, 100.0),
    (192.0, 118.0),
    (183.0, 128.0),
    (178.0, 112.0),
    (174.0, 90.0),
    (165.0, 75.0),
    (150.0, 74.0),
    (133.0, 78.0),
    (115.0, 74.0),
    (100.0, 70.0),
    (90.0, 78.0),
    (84.0, 90.0),
    (81.0, 108.0),
    (79.0, 120.0),
];

/// Even–odd rule.
fn inside(poly: &[(f64, f64)], x: f64, y: f64) -> bool {
    let mut c = false;
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        if (a.1 > y) != (b.1 > y) && x < a.0 + (y - a.1) / (b.1 - a.1) * (b.0 - a.0) {
            c = !c;
        }
    }
    c
}

fn hair_truth(map: &Similarity) -> hairloop_api::Mask {
    let inv = map.inverse();
    hairloop_api::Mask::from_fn(256, 256, |x, y| {
        let p = inv.transform_point(&Point2::new(x as f64, y as f64));
        inside(&HAIR_OUTLINE, p.x, p.y)
    })
}

fn iou(a: &hairloop_api::Mask, b: &hairloop_api::Mask) -> f64 {
    let both = a
        .data()
        .iter()
        .zip(b.data())
        .filter(|(a, b)| **a && **b)
        .count();
    let either = a
        .data()
        .iter()
        .zip(b.data())
        .filter(|(a, b)| **a || **b)
        .count();
    both as f64 / either as f64
}

#[test]
fn face_grabcut_finds_the_hair_of_the_portrait_and_of_moved_copies() {
    use hairloop_opencv::{FaceGrabCut, FaceGrabCutOptions};
    let mut seg =
        FaceGrabCut::new(FaceGrabCutOptions::default(), &StageContext::detached(0)).unwrap();
    for truth_map in [
        Similarity::identity(),
        Similarity::new(Vector2::new(-18.0, 12.0), 6f64.to_radians(), 1.12),
        Similarity::new(Vector2::new(25.0, 20.0), -8f64.to_radians(), 0.85),
    ] {
        let moved = photo().warp(&truth_map, 256, 256, [200, 200, 200], |g, x, y| {
            g.bilinear_rgb(x, y)
        });
        let (mask, _) = seg.segment_rgb(&moved).unwrap();
        let truth = hair_truth(&truth_map);
        let score = iou(&mask, &truth);
        // 0.85 for all three when written
        assert!(score > 0.75, "IoU with the traced hair {score:.3}");
    }
}

/// Copies of the photo turned by up to 35°, scaled by 0.7–1.3 and shifted: the face is found
/// (in a turned search when it is not upright) and the similarity comes back exactly enough
/// to put the eyes within a pixel of the truth.
#[test]
fn haar_recovers_rotation_and_scale_of_transformed_copies() {
    let target = photo();
    let mut aligner = HaarAligner::new(HaarOptions::default(), &StageContext::detached(0)).unwrap();
    let mut d = HaarDetector::new(HaarOptions::default(), Path::new(".")).unwrap();
    let eyes = d.detect(&target, "target").unwrap();
    for (deg, scale, tx, ty) in [
        (10.0, 0.9, 10.0, 5.0),
        (15.0, 1.1, -10.0, 10.0),
        (-20.0, 0.8, 30.0, 20.0),
        (25.0, 1.0, 0.0, 0.0),
        (30.0, 0.9, 10.0, 10.0),
        (-35.0, 1.0, 0.0, 10.0),
        (0.0, 0.7, 40.0, 40.0),
        (0.0, 1.3, -30.0, -20.0),
    ] {
        let truth = Similarity::new(Vector2::new(tx, ty), f64::to_radians(deg), scale);
        let current = target.warp(&truth, 256, 256, [200, 200, 200], |g, x, y| {
            g.bilinear_rgb(x, y)
        });
        let fit = aligner
            .align(&observation(target.clone()), &observation(current))
            .unwrap_or_else(|e| panic!("turned {deg}°, scaled {scale}: {e}"));
        for e in [eyes.left_eye, eyes.right_eye] {
            let p = Point2::from(e);
            let err = (fit.transform_point(&p) - truth.transform_point(&p)).norm();
            assert!(
                err < 1.0,
                "turned {deg}°, scaled {scale}: an eye lands {err:.2} px off"
            );
        }
        assert!(
            (fit.scaling() / scale - 1.0).abs() < 0.01,
            "scale {} for {scale}",
            fit.scaling()
        );
        let angle = fit.isometry.rotation.angle().to_degrees();
        assert!((angle - deg).abs() < 0.5, "angle {angle:.2}° for {deg}°");
    }
    // the aligner keeps the target's detection between calls: it fits as a fresh one does
    let truth = Similarity::new(Vector2::new(10.0, 5.0), f64::to_radians(10.0), 0.9);
    let current = target.warp(&truth, 256, 256, [200, 200, 200], |g, x, y| {
        g.bilinear_rgb(x, y)
    });
    let kept = aligner
        .align(&observation(target.clone()), &observation(current.clone()))
        .unwrap();
    let mut fresh = HaarAligner::new(HaarOptions::default(), &StageContext::detached(0)).unwrap();
    let first = fresh
        .align(&observation(target.clone()), &observation(current))
        .unwrap();
    assert_eq!(kept, first);
}
