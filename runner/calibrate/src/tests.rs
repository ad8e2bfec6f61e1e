//! Calibration on synthetic views rendered at known poses.

use super::*;
use hairloop_api::Intrinsics;
use nalgebra::{Translation3, UnitQuaternion, Vector3};

fn camera() -> Intrinsics {
    Intrinsics {
        fx: 610.0,
        fy: 605.0,
        cx: 318.0,
        cy: 243.0,
        width: 640,
        height: 480,
    }
}

fn board() -> Board {
    Board::new(9, 6, 0.025).unwrap()
}

/// The board's centre at `at` (camera frame, metres), turned by `rpy` degrees.
fn view(rpy: [f64; 3], at: [f64; 3]) -> Pose {
    let r = UnitQuaternion::from_euler_angles(
        rpy[0].to_radians(),
        rpy[1].to_radians(),
        rpy[2].to_radians(),
    );
    Pose::from_parts(Translation3::new(at[0], at[1], at[2]), r)
        * Pose::from_parts((-board().centre()).into(), UnitQuaternion::identity())
}

/// Tilts of 15–35° about different axes, at 0.35–0.5 m.
fn views() -> Vec<Pose> {
    [
        ([0.0, 0.0, 0.0], [0.0, 0.0, 0.40]),
        ([25.0, 0.0, 5.0], [0.02, -0.01, 0.42]),
        ([-25.0, 5.0, -5.0], [-0.02, 0.01, 0.45]),
        ([0.0, 30.0, 10.0], [0.03, 0.0, 0.40]),
        ([5.0, -30.0, -10.0], [-0.03, 0.02, 0.38]),
        ([20.0, 20.0, 30.0], [0.0, 0.02, 0.50]),
        ([-20.0, -20.0, -30.0], [0.01, -0.02, 0.47]),
        ([15.0, -25.0, 180.0], [-0.01, 0.0, 0.36]),
        ([-30.0, 15.0, 90.0], [0.02, 0.01, 0.44]),
        ([10.0, 35.0, -90.0], [0.0, -0.01, 0.41]),
    ]
    .iter()
    .map(|(r, t)| view(*r, *t))
    .collect()
}

fn corners_of(pose: &Pose) -> Detection {
    let (img, _) = board().render(pose, &camera());
    Target::Chessboard(board()).detect(&img).unwrap()
}

#[test]
fn corners_are_found_in_the_board_frames_order_whichever_way_it_is_turned() {
    for pose in views() {
        let found = corners_of(&pose).image;
        for (k, p) in board().corners().iter().enumerate() {
            let seen = pose * nalgebra::Point3::from(*p);
            let px = camera().project(&seen.coords);
            let err = ((found[k][0] - px.x).powi(2) + (found[k][1] - px.y).powi(2)).sqrt();
            assert!(
                err < 0.3,
                "corner {k} is {err:.2} px from where it was drawn"
            );
        }
    }
}

#[test]
fn camera_calibration_recovers_the_intrinsics_it_rendered_with() {
    let views: Vec<_> = views().iter().map(corners_of).collect();
    let cal = calibrate_camera(&views, 640, 480).unwrap();
    let (k, truth) = (cal.model.intrinsics, camera());
    assert!((k.fx - truth.fx).abs() / truth.fx < 0.005, "fx {}", k.fx);
    assert!((k.fy - truth.fy).abs() / truth.fy < 0.005, "fy {}", k.fy);
    assert!((k.cx - truth.cx).abs() < 2.0, "cx {}", k.cx);
    assert!((k.cy - truth.cy).abs() < 2.0, "cy {}", k.cy);
    assert!(cal.rms_px < 0.2, "rms {}", cal.rms_px);
    // k2 and k3 trade off against each other; what matters is how far the fitted lens moves
    // a pixel: at the image's corners, under half a pixel
    let [k1, k2, p1, p2, k3] = cal.model.distortion;
    for (u, v) in [(0.0, 0.0), (640.0, 0.0), (0.0, 480.0), (640.0, 480.0)] {
        let (x, y) = ((u - k.cx) / k.fx, (v - k.cy) / k.fy);
        let r2 = x * x + y * y;
        let radial = k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
        let dx = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let dy = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        let moved = ((dx * k.fx).powi(2) + (dy * k.fy).powi(2)).sqrt();
        assert!(
            moved < 0.5,
            "the fitted distortion moves ({u}, {v}) by {moved:.2} px"
        );
    }
    assert_eq!(cal.view_rms_px.len(), views.len());
}

#[test]
fn camera_calibration_refuses_too_few_views_and_boards_that_all_face_one_way() {
    let few: Vec<_> = views()[..3].iter().map(corners_of).collect();
    let e = calibrate_camera(&few, 640, 480).unwrap_err();
    assert!(e.contains("at least 4"), "{e}");
    let flat: Vec<_> = [0.40, 0.45, 0.5, 0.55, 0.42]
        .iter()
        .enumerate()
        .map(|(i, z)| corners_of(&view([0.0, 0.0, 20.0 * i as f64], [0.0, 0.0, *z])))
        .collect();
    let e = calibrate_camera(&flat, 640, 480).unwrap_err();
    assert!(e.contains("faces the same way"), "{e}");
}

#[test]
fn a_frame_without_the_board_is_refused_with_a_reason() {
    let blank = hairloop_api::Grid::new(640, 480, [120u8; 3]);
    let e = find_corners(&blank, &board()).unwrap_err();
    assert!(e.contains("no 9×6 chessboard"), "{e}");
    // the wrong size is not found either
    let (img, _) = board().render(&views()[1], &camera());
    assert!(find_corners(&img, &Board::new(7, 4, 0.025).unwrap()).is_err());
}

/// The camera's pose in the base frame, and the board's on the flange.
fn truth() -> (Pose, Pose) {
    let camera_to_base = Pose::from_parts(
        Translation3::new(-0.15, 0.02, 0.13),
        UnitQuaternion::from_euler_angles(
            (-90.0f64 + 3.0).to_radians(),
            2.0f64.to_radians(),
            (-90.0f64 - 4.0).to_radians(),
        ),
    );
    let board_in_flange = Pose::from_parts(
        Translation3::new(-0.1, -0.06, 0.03),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.2),
    );
    (camera_to_base, board_in_flange)
}

/// A pair per view: the flange where the chain puts it, the board's pose as the view shows it.
fn pairs(views: &[Pose]) -> Vec<Pair> {
    let (x, b) = truth();
    views
        .iter()
        .map(|t| {
            let corners = corners_of(t);
            let (seen, rms) = board_pose(&corners, &CameraModel::pinhole(camera())).unwrap();
            assert!(rms < 0.3, "reprojection {rms}");
            Pair {
                flange_in_base: x * t * b.inverse(),
                board_in_camera: seen,
            }
        })
        .collect()
}

#[test]
fn hand_eye_recovers_the_camera_pose_within_a_millimetre_and_half_a_degree() {
    let result = hand_eye::solve(&pairs(&views())).unwrap();
    let (x, b) = truth();
    let off = x.inverse() * result.camera_to_base;
    let mm = off.translation.vector.norm() * 1000.0;
    let deg = off.rotation.angle().to_degrees();
    assert!(mm < 1.0 && deg < 0.5, "camera off by {mm:.3} mm, {deg:.3}°");
    let off_b = b.inverse() * result.board_in_flange;
    assert!(
        off_b.translation.vector.norm() < 0.002,
        "board on the flange off"
    );
    let (mean_mm, _, worst_mm, _, _) = result.summary();
    assert!(
        mean_mm < 1.0 && worst_mm < 3.0,
        "residuals {mean_mm} {worst_mm}"
    );
}

#[test]
fn hand_eye_refuses_too_few_pairs_and_turns_about_one_axis() {
    let e = hand_eye::solve(&pairs(&views()[..2])).unwrap_err();
    assert!(e.contains("at least 3"), "{e}");
    // the board only spun about its normal: every flange turn is about one axis
    let spun: Vec<Pose> = (0..5)
        .map(|i| view([0.0, 0.0, 15.0 * i as f64], [0.0, 0.0, 0.42]))
        .collect();
    let e = hand_eye::solve(&pairs(&spun)).unwrap_err();
    assert!(e.contains("about one axis"), "{e}");
    let still: Vec<Pose> = (0..4)
        .map(|i| view([0.0, 0.0, 0.0], [0.01 * i as f64, 0.0, 0.42]))
        .collect();
    let e = hand_eye::solve(&pairs(&still)).unwrap_err();
    assert!(e.contains("less than 5°"), "{e}");
}

#[test]
fn the_fragment_reads_back_as_the_same_transform() {
    let (x, b) = truth();
    let result = HandEye {
        camera_to_base: x,
        board_in_flange: b,
        residual_mm: vec![0.1],
        residual_deg: vec![0.01],
    };
    let text = hand_eye_fragment(&result, &["from a test".into()]);
    assert!(text.starts_with("# from a test\n[trajectory.camera_to_base]\n"));
    let v: toml::Table = toml::from_str(&text).unwrap();
    let t = &v["trajectory"]["camera_to_base"];
    let num = |k: &str, i: usize| t[k][i].as_float().unwrap();
    let back = Pose::from_parts(
        Translation3::new(num("xyz", 0), num("xyz", 1), num("xyz", 2)),
        UnitQuaternion::from_euler_angles(
            num("rpy", 0).to_radians(),
            num("rpy", 1).to_radians(),
            num("rpy", 2).to_radians(),
        ),
    );
    let off = x.inverse() * back;
    assert!(off.translation.vector.norm() < 1e-6 && off.rotation.angle() < 1e-6);
    let _ = Vector3::<f64>::zeros();
}

fn charuco() -> Charuco {
    Charuco::new(7, 5, 0.03, 0.022, "4x4_50").unwrap()
}

/// The ChArUco board's centre at `at`, turned by `rpy` degrees.
fn charuco_view(rpy: [f64; 3], at: [f64; 3]) -> Pose {
    let c = charuco();
    let centre = Vector3::new(
        c.squares_x as f64 * c.square_m / 2.0,
        c.squares_y as f64 * c.square_m / 2.0,
        0.0,
    );
    let r = UnitQuaternion::from_euler_angles(
        rpy[0].to_radians(),
        rpy[1].to_radians(),
        rpy[2].to_radians(),
    );
    Pose::from_parts(Translation3::new(at[0], at[1], at[2]), r)
        * Pose::from_parts((-centre).into(), UnitQuaternion::identity())
}

#[test]
fn charuco_corners_are_found_by_id_and_give_the_pose_they_were_drawn_at() {
    let target = Target::Charuco(charuco());
    let pose = charuco_view([20.0, -15.0, 10.0], [0.01, 0.0, 0.45]);
    let (img, _) = charuco().render(&pose, &camera()).unwrap();
    let found = target.detect(&img).unwrap();
    assert_eq!(found.image.len(), 24, "every inner corner of a 7×5 board");
    for (px, p) in found.image.iter().zip(&found.object) {
        let seen = camera().project(&(pose * nalgebra::Point3::from(*p)).coords);
        let err = ((px[0] - seen.x).powi(2) + (px[1] - seen.y).powi(2)).sqrt();
        assert!(err < 0.3, "a corner is {err:.2} px from where it was drawn");
    }
    let (got, rms) = board_pose(&found, &CameraModel::pinhole(camera())).unwrap();
    let off = pose.inverse() * got;
    assert!(
        rms < 0.3 && off.translation.vector.norm() < 0.001,
        "{rms} {off:?}"
    );
    // half the board out of view: the corners that remain still place it
    let (img, _) = charuco()
        .render(
            &charuco_view([0.0, 10.0, 0.0], [0.16, 0.0, 0.40]),
            &camera(),
        )
        .unwrap();
    let part = target.detect(&img).unwrap();
    assert!(
        part.image.len() >= 6 && part.image.len() < 24,
        "{} corners",
        part.image.len()
    );
}

#[test]
fn camera_calibration_from_charuco_views() {
    let target = Target::Charuco(charuco());
    let views: Vec<Detection> = [
        ([0.0, 0.0, 0.0], [0.0, 0.0, 0.45]),
        ([25.0, 0.0, 5.0], [0.02, -0.01, 0.47]),
        ([-25.0, 5.0, -5.0], [-0.02, 0.01, 0.50]),
        ([0.0, 30.0, 10.0], [0.03, 0.0, 0.45]),
        ([5.0, -30.0, -10.0], [-0.03, 0.02, 0.43]),
        ([20.0, 20.0, 30.0], [0.0, 0.02, 0.55]),
        ([-20.0, -20.0, 150.0], [0.01, -0.02, 0.52]),
    ]
    .iter()
    .map(|(r, t)| {
        target
            .detect(
                &charuco()
                    .render(&charuco_view(*r, *t), &camera())
                    .unwrap()
                    .0,
            )
            .unwrap()
    })
    .collect();
    let cal = calibrate_camera(&views, 640, 480).unwrap();
    let (k, truth) = (cal.model.intrinsics, camera());
    assert!((k.fx - truth.fx).abs() / truth.fx < 0.01, "fx {}", k.fx);
    assert!(
        (k.cx - truth.cx).abs() < 3.0 && (k.cy - truth.cy).abs() < 3.0,
        "{k:?}"
    );
    assert!(cal.rms_px < 0.3, "rms {}", cal.rms_px);
}

#[test]
fn charuco_boards_that_cannot_be_read_are_refused() {
    assert!(Charuco::new(7, 5, 0.03, 0.03, "4x4_50")
        .unwrap_err()
        .contains("smaller"));
    assert!(Charuco::new(7, 5, 0.03, 0.02, "9x9_5")
        .unwrap_err()
        .contains("unknown ArUco dictionary"));
    assert!(Charuco::new(12, 10, 0.03, 0.02, "4x4_50")
        .unwrap_err()
        .contains("60 markers"));
    let blank = hairloop_api::Grid::new(640, 480, [120u8; 3]);
    let e = Target::Charuco(charuco()).detect(&blank).unwrap_err();
    assert!(e.contains("no ChArUco corners"), "{e}");
}
