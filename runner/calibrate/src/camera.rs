//! Intrinsics and lens distortion from views of the board (`cv::calibrateCamera`), and the
//! board's pose in one view (`cv::solvePnP`).

use crate::cv;
use crate::Detection;
use hairloop_api::{Intrinsics, Pose};
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use opencv::core::{Mat, Point2f, Point3f, Size, TermCriteria, Vector};
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

/// Fewest views a camera calibration takes: fewer leave the focal length and the principal
/// point poorly separated from the board's poses.
pub const MIN_VIEWS: usize = 4;
/// The views' boards must differ in tilt by at least this much, degrees: boards all facing
/// one way leave the focal length and the distance to the board confounded.
pub const MIN_TILT_SPREAD_DEG: f64 = 10.0;

/// The camera's pinhole intrinsics (the frame layout's `intrinsics.json` keys) and the
/// lens's distortion, as `hairloop calibrate camera` writes them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraModel {
    #[serde(flatten)]
    pub intrinsics: Intrinsics,
    /// OpenCV's k1, k2, p1, p2, k3 (k3 is held at 0 by the calibration).
    pub distortion: [f64; 5],
}

impl CameraModel {
    /// A distortion-free camera.
    pub fn pinhole(intrinsics: Intrinsics) -> CameraModel {
        CameraModel {
            intrinsics,
            distortion: [0.0; 5],
        }
    }

    fn matrix(&self) -> Result<Mat, String> {
        let k = &self.intrinsics;
        Mat::from_slice_2d(&[[k.fx, 0.0, k.cx], [0.0, k.fy, k.cy], [0.0, 0.0, 1.0]])
            .map_err(cv("make a camera matrix"))
    }

    fn distortion_mat(&self) -> Result<Mat, String> {
        Mat::from_slice_2d(&[self.distortion]).map_err(cv("make distortion coefficients"))
    }
}

/// What a camera calibration found.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CameraCalibration {
    pub model: CameraModel,
    /// Root-mean-square reprojection error over all corners, pixels.
    pub rms_px: f64,
    /// The same, per view.
    pub view_rms_px: Vec<f64>,
    /// The board's pose in each view.
    pub board_in_camera: Vec<Pose>,
}

fn object_points(points: &[hairloop_api::Vec3]) -> Vector<Point3f> {
    points
        .iter()
        .map(|p| Point3f::new(p.x as f32, p.y as f32, p.z as f32))
        .collect()
}

fn image_points(corners: &[[f64; 2]]) -> Vector<Point2f> {
    corners
        .iter()
        .map(|c| Point2f::new(c[0] as f32, c[1] as f32))
        .collect()
}

/// Intrinsics and distortion from the corners of `views` (each [`crate::Target::detect`]'s)
/// in images of `width` × `height`.
pub fn calibrate_camera(
    views: &[Detection],
    width: usize,
    height: usize,
) -> Result<CameraCalibration, String> {
    if views.len() < MIN_VIEWS {
        return Err(format!(
            "{} view(s) with the board found; a camera calibration needs at least {MIN_VIEWS} \
             (10–20 recommended), the board tilted differently in each",
            views.len()
        ));
    }
    let objects: Vector<Vector<Point3f>> = views.iter().map(|v| object_points(&v.object)).collect();
    let images: Vector<Vector<Point2f>> = views.iter().map(|v| image_points(&v.image)).collect();
    let mut k = Mat::default();
    let mut d = Mat::default();
    let (mut rvecs, mut tvecs) = (Vector::<Mat>::new(), Vector::<Mat>::new());
    let (mut sd_in, mut sd_ex, mut per_view) = (Mat::default(), Mat::default(), Mat::default());
    let criteria = TermCriteria::new(3, 100, 1e-12).map_err(cv("set a termination rule"))?;
    let rms = opencv::calib3d::calibrate_camera_extended(
        &objects,
        &images,
        Size::new(width as i32, height as i32),
        &mut k,
        &mut d,
        &mut rvecs,
        &mut tvecs,
        &mut sd_in,
        &mut sd_ex,
        &mut per_view,
        // k3 only helps wide-angle lenses and, with the board seen mostly mid-image, trades
        // off against k2 into distortion that is wrong at the edges (OpenCV's own advice)
        opencv::calib3d::CALIB_FIX_K3,
        criteria,
    )
    .map_err(cv("calibrate the camera"))?;
    let at = |m: &Mat, r: i32, c: i32| m.at_2d::<f64>(r, c).copied().map_err(cv("read a result"));
    let intrinsics = Intrinsics {
        fx: at(&k, 0, 0)?,
        fy: at(&k, 1, 1)?,
        cx: at(&k, 0, 2)?,
        cy: at(&k, 1, 2)?,
        width,
        height,
    };
    let mut distortion = [0.0; 5];
    for (i, v) in distortion.iter_mut().enumerate() {
        *v = *d.at::<f64>(i as i32).map_err(cv("read a result"))?;
    }
    let board_in_camera = rvecs
        .iter()
        .zip(tvecs.iter())
        .map(|(r, t)| pose_from_vectors(&r, &t))
        .collect::<Result<Vec<_>, _>>()?;
    let view_rms_px = (0..views.len())
        .map(|i| {
            per_view
                .at::<f64>(i as i32)
                .copied()
                .map_err(cv("read a result"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    check_tilt_spread(&board_in_camera)?;
    Ok(CameraCalibration {
        model: CameraModel {
            intrinsics,
            distortion,
        },
        rms_px: rms,
        view_rms_px,
        board_in_camera,
    })
}

/// Refuses views whose boards all face (nearly) the same way.
fn check_tilt_spread(poses: &[Pose]) -> Result<(), String> {
    let normals: Vec<Vector3<f64>> = poses.iter().map(|p| p.rotation * Vector3::z()).collect();
    let spread = normals
        .iter()
        .flat_map(|a| normals.iter().map(move |b| a.angle(b).to_degrees()))
        .fold(0.0, f64::max);
    if spread < MIN_TILT_SPREAD_DEG {
        return Err(format!(
            "the board faces the same way in every view (its tilts differ by {spread:.1}° at \
             most, fewer than {MIN_TILT_SPREAD_DEG}°): the focal length cannot be told from the \
             distance; tilt the board by 20–40° in different directions"
        ));
    }
    Ok(())
}

/// The board's pose in the camera frame from one view's corners; with the reprojection
/// error's root mean square in pixels.
pub fn board_pose(view: &Detection, camera: &CameraModel) -> Result<(Pose, f64), String> {
    let objects = object_points(&view.object);
    let images = image_points(&view.image);
    let (k, d) = (camera.matrix()?, camera.distortion_mat()?);
    let (mut r, mut t) = (Mat::default(), Mat::default());
    let ok = opencv::calib3d::solve_pnp(
        &objects,
        &images,
        &k,
        &d,
        &mut r,
        &mut t,
        false,
        opencv::calib3d::SOLVEPNP_IPPE,
    )
    .map_err(cv("find the board's pose"))?;
    if !ok {
        return Err("the board's pose could not be found from its corners".into());
    }
    opencv::calib3d::solve_pnp_refine_lm_def(&objects, &images, &k, &d, &mut r, &mut t)
        .map_err(cv("refine the board's pose"))?;
    let mut projected: Vector<Point2f> = Vector::new();
    opencv::calib3d::project_points_def(&objects, &r, &t, &k, &d, &mut projected)
        .map_err(cv("project the board"))?;
    let sq: f64 = projected
        .iter()
        .zip(images.iter())
        .map(|(p, q)| ((p.x - q.x) as f64).powi(2) + ((p.y - q.y) as f64).powi(2))
        .sum();
    let rms = (sq / images.len() as f64).sqrt();
    Ok((pose_from_vectors(&r, &t)?, rms))
}

/// A pose from OpenCV's rotation vector and translation.
fn pose_from_vectors(r: &Mat, t: &Mat) -> Result<Pose, String> {
    let mut m = Mat::default();
    opencv::calib3d::rodrigues_def(r, &mut m).map_err(cv("turn a rotation vector"))?;
    pose_from_mats(&m, t)
}

/// OpenCV's rotation matrix and translation of a pose.
pub(crate) fn pose_to_mats(p: &Pose) -> Result<(Mat, Mat), String> {
    let r = p.rotation.to_rotation_matrix();
    let m = r.matrix();
    let rows: [[f64; 3]; 3] = [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ];
    let t = p.translation.vector;
    Ok((
        Mat::from_slice_2d(&rows).map_err(cv("make a rotation"))?,
        Mat::from_slice_2d(&[[t.x], [t.y], [t.z]]).map_err(cv("make a translation"))?,
    ))
}

/// A pose from OpenCV's rotation matrix and translation (3 × 1).
pub(crate) fn pose_from_mats(r: &Mat, t: &Mat) -> Result<Pose, String> {
    let e = |i: i32, j: i32| r.at_2d::<f64>(i, j).copied().map_err(cv("read a pose"));
    let mut rot = Matrix3::zeros();
    for i in 0..3 {
        for j in 0..3 {
            rot[(i, j)] = e(i as i32, j as i32)?;
        }
    }
    let tv = |i: i32| t.at::<f64>(i).copied().map_err(cv("read a pose"));
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rot));
    Ok(Pose::from_parts(
        Translation3::new(tv(0)?, tv(1)?, tv(2)?),
        rotation,
    ))
}
