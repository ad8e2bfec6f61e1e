use super::*;
use crate::naive::{argmax_bins, bin_distance};
use crate::synthetic::synthetic_hair;
use hairloop_api::angular_distance;

fn options(orientations: usize) -> GaborOptions {
    GaborOptions {
        orientations,
        ..GaborOptions::default()
    }
}

/// Share of mask pixels whose fast bin is within one bin of the straightforward bank's.
fn agreement(n: usize, tolerance: f64) -> f64 {
    // 2 × 2 tiles of 112 px
    let hair = synthetic_hair(150, 140, 3);
    let gray = hair.rgb.to_gray();
    let o = GaborOptions {
        tolerance,
        ..options(n)
    };
    let fast = GaborBank::new(o.clone())
        .unwrap()
        .respond(&gray, &hair.mask);
    let slow = argmax_bins(&gray, &hair.mask, &o.bank_params());
    let mut close = 0;
    for i in 0..hair.mask.len() {
        if hair.mask.data()[i] && bin_distance(fast.bin.data()[i], slow.data()[i], n) <= 1 {
            close += 1;
        }
    }
    close as f64 / hair.mask.count() as f64
}

#[test]
fn fast_bank_agrees_with_the_straightforward_one() {
    for n in [32, 64] {
        let a = agreement(n, 1e-6);
        assert!(a >= 0.99, "{n} orientations: {a}");
    }
    // the exact path (every kernel filtered) too
    let a = agreement(32, 0.0);
    assert!(a >= 0.999, "exact path: {a}");
}

#[test]
fn stripes_give_their_orientation_on_and_between_lines() {
    for deg in [0.0f64, 30.0, 90.0, 135.0] {
        let phi = deg.to_radians();
        let (s, c) = phi.sin_cos();
        // thin bright lines along direction phi, 4 px apart, like strands
        let offset = |x: usize, y: usize| {
            let across = -(x as f64) * s + y as f64 * c;
            (across / 4.0 - (across / 4.0).round()) * 4.0
        };
        let gray = Grid::from_fn(64, 64, |x, y| {
            let d = offset(x, y);
            (0.1 + 0.8 * (-d * d / (2.0 * 0.6 * 0.6)).exp()) as f32
        });
        let mask = Mask::new(64, 64, true);
        let field = GaborBank::new(options(36))
            .unwrap()
            .field_of_gray(&gray, &mask)
            .unwrap();
        let mut checked = 0;
        for y in 10..54 {
            for x in 10..54 {
                // An even (cosine) Gabor kernel answers at a line's centre and half-way between
                // lines; a quarter period off it sees the lines at its zero crossings.
                let d = offset(x, y).abs();
                if d > 0.5 && d < 1.5 {
                    continue;
                }
                checked += 1;
                let a = field.angle[(x, y)];
                let err = angular_distance(a, phi as f32, false);
                assert!(
                    err <= (5.0f32 + 1e-3).to_radians(),
                    "{deg}° at ({x},{y}): {a}"
                );
                assert!(field.confidence[(x, y)] > 0.2, "{deg}° at ({x},{y})");
            }
        }
        assert!(checked > 44 * 44 / 3);
    }
}

/// Pixels at or above this confidence count as confident in the accuracy tests.
const CONFIDENT: f32 = 0.1;

#[test]
fn synthetic_hair_error_against_truth_is_bounded() {
    let hair = synthetic_hair(256, 256, 11);
    let field = gabor_field(&hair.rgb, &hair.mask, &options(32)).unwrap();
    let (mut sum, mut count) = (0.0f64, 0usize);
    let eroded = hair.mask.erode(9);
    for i in 0..hair.mask.len() {
        if eroded.data()[i] && field.confidence.data()[i] >= CONFIDENT {
            sum += angular_distance(field.angle.data()[i], hair.truth.data()[i], false) as f64;
            count += 1;
        }
    }
    let mean = (sum / count as f64).to_degrees();
    let (mut all, mut n_all) = (0.0f64, 0usize);
    let mut confs: Vec<f32> = Vec::new();
    for i in 0..hair.mask.len() {
        if eroded.data()[i] {
            all += angular_distance(field.angle.data()[i], hair.truth.data()[i], false) as f64;
            n_all += 1;
            confs.push(field.confidence.data()[i]);
        }
    }
    confs.sort_by(f32::total_cmp);
    eprintln!(
        "confident {count}/{n_all}: {mean:.2}°, all {:.2}°, conf quartiles {:?}",
        (all / n_all as f64).to_degrees(),
        [confs[n_all / 4], confs[n_all / 2], confs[3 * n_all / 4]]
    );
    assert!(
        count as f64 > 0.5 * eroded.count() as f64,
        "{count} confident pixels"
    );
    assert!(mean <= 10.0, "mean error {mean:.2}°");
}

#[test]
fn refinement_keeps_accuracy_and_raises_confidence() {
    let hair = synthetic_hair(128, 128, 5);
    let plain = gabor_field(&hair.rgb, &hair.mask, &options(32)).unwrap();
    let refined = gabor_field(
        &hair.rgb,
        &hair.mask,
        &GaborOptions {
            iterations: 2,
            ..options(32)
        },
    )
    .unwrap();
    let mean_conf = |f: &OrientationField| {
        f.confidence.data().iter().map(|&c| c as f64).sum::<f64>() / hair.mask.count() as f64
    };
    assert!(mean_conf(&refined) >= mean_conf(&plain));
    let err = |f: &OrientationField| {
        let mut s = 0.0;
        for i in 0..hair.mask.len() {
            if hair.mask.data()[i] {
                s += angular_distance(f.angle.data()[i], hair.truth.data()[i], false) as f64;
            }
        }
        (s / hair.mask.count() as f64).to_degrees()
    };
    assert!(
        err(&refined) <= err(&plain) + 2.0,
        "{} vs {}",
        err(&refined),
        err(&plain)
    );
}

#[test]
fn field_is_undirected_and_zero_off_mask() {
    let hair = synthetic_hair(64, 64, 1);
    let field = gabor_field(&hair.rgb, &hair.mask, &options(16)).unwrap();
    assert!(!field.directed);
    for i in 0..hair.mask.len() {
        let (a, c) = (field.angle.data()[i], field.confidence.data()[i]);
        assert!((0.0..PI).contains(&a));
        assert!((0.0..=1.0).contains(&c));
        if !hair.mask.data()[i] {
            assert_eq!((a, c), (0.0, 0.0));
        }
    }
    let empty = gabor_field(&hair.rgb, &Mask::new(64, 64, false), &options(16)).unwrap();
    assert!(empty.confidence.data().iter().all(|&c| c == 0.0));
}

#[test]
fn bad_input_and_options_are_errors() {
    let rgb = Grid::new(10, 10, [0u8; 3]);
    assert!(matches!(
        gabor_field(&rgb, &Mask::new(12, 10, true), &GaborOptions::default()),
        Err(StageError::Input(_))
    ));
    let mut gray = Grid::new(20, 20, 0.0f32);
    gray[(3, 3)] = f32::NAN;
    let bank = GaborBank::new(GaborOptions::default()).unwrap();
    assert!(bank.field_of_gray(&gray, &Mask::new(20, 20, true)).is_err());
    // an image smaller than the kernel has no orientation at its scale
    match bank.field_of_gray(&Grid::new(16, 40, 0.5f32), &Mask::new(16, 40, true)) {
        Err(StageError::Input(m)) => assert!(m.contains("smaller than the 17x17 kernel"), "{m}"),
        other => panic!("{other:?}"),
    }
    assert!(bank
        .field_of_gray(&Grid::new(17, 17, 0.5f32), &Mask::new(17, 17, true))
        .is_ok());

    let p = plugins();
    for (text, key) in [
        ("kernel_size = 16", "kernel_size"),
        ("orientations = 1", "orientations"),
        ("sigma = -1.0", "sigma"),
        ("lambda = 0.0", "lambda"),
        ("gamma = 0.0", "gamma"),
        ("iterations = 99", "iterations"),
    ] {
        let t: toml::Table = toml::from_str(text).unwrap();
        match (p[0].validate)(&t) {
            Err(StageError::Options { key: k, .. }) => assert_eq!(k, key, "{text}"),
            other => panic!("{text}: {other:?}"),
        }
    }
    let t: toml::Table = toml::from_str("sigmaa = 2.0").unwrap();
    assert!((p[0].validate)(&t).is_err());
    let t: toml::Table = toml::from_str("orientations = 180\nkernel_size = 21").unwrap();
    assert!((p[0].validate)(&t).is_ok());
}

#[test]
fn reflect101_matches_opencv() {
    let got: Vec<usize> = (-3..8).map(|i| reflect101(i, 5)).collect();
    assert_eq!(got, [3, 2, 1, 0, 1, 2, 3, 4, 3, 2, 1]);
    assert_eq!(reflect101(-4, 1), 0);
}

#[test]
fn tiles_give_the_field_of_one_window_over_the_whole_box() {
    // 300 × 260 of hair: 3 × 3 tiles of 112 px inner part, the last ones cut short
    let hair = synthetic_hair(300, 260, 11);
    let gray = hair.rgb.to_gray();
    for n in [32, 180] {
        let bank = GaborBank::new(options(n)).unwrap();
        let tiled = bank.respond_in_tiles(&gray, &hair.mask, 128);
        let whole = bank.respond_in_tiles(&gray, &hair.mask, 1024);
        let (mut same, mut worst) = (0, 0.0f32);
        for i in 0..hair.mask.len() {
            if hair.mask.data()[i] {
                same += (tiled.bin.data()[i] == whole.bin.data()[i]) as usize;
                worst = worst.max((tiled.coherence.data()[i] - whole.coherence.data()[i]).abs());
            } else {
                assert_eq!(tiled.bin.data()[i], 0);
                assert_eq!(tiled.contrast.data()[i], 0.0);
            }
        }
        let share = same as f64 / hair.mask.count() as f64;
        assert!(
            share >= 0.999,
            "{n} orientations: {share} of the bins equal"
        );
        assert!(worst < 1e-3, "{n} orientations: coherence off by {worst}");
    }
}
