//! The stages that use OpenCV: aligner `haar`, segmenters `face-grabcut` (`hair.rs`) and
//! `color` (`color.rs`), built as a plugin library that the runner loads when it first builds
//! one of them; their options and declarations are `hairloop-opencv-options`', which the
//! runner links instead of this crate (so that it links no OpenCV).
//!
//! Aligner `haar`: OpenCV Haar cascades find the face and its two eyes in the target and in the
//! current frame; the similarity taking the target's eye centres onto the current ones is the
//! alignment (paper eq. 1). A frame where the face or an eye is not found is an error naming
//! which frame and what was missing, never a silent identity.
//!
//! Cascade files default to those Debian's `opencv-data` installs under
//! `/usr/share/opencv4/haarcascades`; relative paths resolve against the experiment's folder.

mod color;
mod grabcut;
mod hair;
mod refine;

pub use color::{segment_color, ColorSegmenter};
pub use hair::FaceGrabCut;
pub use hairloop_opencv_options::{
    declarations, ColorOptions, FaceGrabCutOptions, HaarOptions, DEBIAN_CASCADES,
};

use hairloop_api::nalgebra::Point2;
use hairloop_api::{
    Aligner, Landmarks, Observation, Plugin, RgbImage, Similarity, StageContext, StageError, Vec2,
};
use opencv::core::{Mat, Rect, Size, Vector};
use opencv::objdetect::{CascadeClassifier, CascadeClassifierTrait};
use opencv::prelude::*;
use std::path::Path;

/// A face found in an image: its box (x, y, width, height) and eye centres, in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaceEyes {
    pub face: [i32; 4],
    /// The eye with the smaller x (`Landmarks::LEFT_EYE`).
    pub left_eye: Vec2,
    pub right_eye: Vec2,
}

impl FaceEyes {
    /// As landmarks (`left_eye`, `right_eye`).
    pub fn landmarks(&self) -> Landmarks {
        let mut l = Landmarks::default();
        l.insert(Landmarks::LEFT_EYE, self.left_eye);
        l.insert(Landmarks::RIGHT_EYE, self.right_eye);
        l
    }
}

/// Both cascades, loaded.
pub struct HaarDetector {
    options: HaarOptions,
    face: CascadeClassifier,
    eye: CascadeClassifier,
}

impl std::fmt::Debug for HaarDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HaarDetector")
            .field("options", &self.options)
            .finish()
    }
}

fn cv(what: &str) -> impl Fn(opencv::Error) -> StageError + '_ {
    move |e| StageError::runtime(format!("aligner `haar`: OpenCV failed to {what}: {e}"))
}

fn load_cascade(key: &str, path: &Path) -> Result<CascadeClassifier, StageError> {
    if !path.is_file() {
        return Err(StageError::option(
            key,
            format!(
                "cascade file {} does not exist (Debian's opencv-data installs them under {})",
                path.display(),
                DEBIAN_CASCADES
            ),
        ));
    }
    let text = path.to_str().ok_or_else(|| {
        StageError::option(key, format!("path {} is not valid UTF-8", path.display()))
    })?;
    // the file is the option's: its error names it (the stage may be either one using it)
    let unreadable = |e: opencv::Error| {
        StageError::option(
            key,
            format!(
                "{}: OpenCV cannot read it as a cascade: {e}",
                path.display()
            ),
        )
    };
    let c = CascadeClassifier::new(text).map_err(unreadable)?;
    if c.empty().map_err(unreadable)? {
        return Err(StageError::option(
            key,
            format!("{} is not a cascade OpenCV can read", path.display()),
        ));
    }
    Ok(c)
}

impl HaarDetector {
    /// Loads the cascades; relative paths resolve against `base_dir`.
    pub fn new(options: HaarOptions, base_dir: &Path) -> Result<Self, StageError> {
        hairloop_api::Options::validate(&options)?;
        let face = load_cascade("face_cascade", &base_dir.join(&options.face_cascade))?;
        let eye = load_cascade("eye_cascade", &base_dir.join(&options.eye_cascade))?;
        Ok(HaarDetector { options, face, eye })
    }

    /// The largest face of `rgb`: its box (x, y, width, height) and the equalised grey image
    /// it was found in. `which` names the frame in errors ("the target image").
    pub fn find_face(
        &mut self,
        rgb: &RgbImage,
        which: &str,
    ) -> Result<(Rect, Vec<u8>), StageError> {
        let (w, h) = (rgb.width() as i32, rgb.height() as i32);
        if w < 24 || h < 24 {
            return Err(StageError::input(format!(
                "{which} is {w}x{h}, too small to find a face in"
            )));
        }
        let gray: Vec<u8> = rgb
            .data()
            .iter()
            .map(|p| {
                (0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32).round() as u8
            })
            .collect();
        let equalized = equalize(&gray, w, h)?;
        let min_side = (self.options.min_face_fraction * w.min(h) as f64) as i32;
        let faces = detect(
            &mut self.face,
            &equalized,
            w,
            h,
            self.options.scale_factor,
            self.options.face_min_neighbors,
            min_side.max(24),
        )?;
        let face = faces
            .into_iter()
            .max_by_key(|r| r.width * r.height)
            .ok_or_else(|| {
                StageError::input(format!(
                    "no face found in {which} ({w}x{h}); the face must be frontal \
                     and at least {min_side} px wide (option min_face_fraction)"
                ))
            })?;
        Ok((face, equalized))
    }

    /// The largest face of `rgb` and its eyes. `which` names the frame in errors.
    ///
    /// The cascades find upright faces only (within about ±10°), so a head that is not found
    /// upright is looked for again in copies of the image turned by ±12°, ±24° and ±36°,
    /// nearest first; the eyes found there are turned back.
    pub fn detect(&mut self, rgb: &RgbImage, which: &str) -> Result<FaceEyes, StageError> {
        let first = match self.detect_upright(rgb, which) {
            Ok(found) => return Ok(found),
            Err(StageError::Input(m)) => m,
            Err(other) => return Err(other),
        };
        let centre = Vec2::new(rgb.width() as f64 / 2.0, rgb.height() as f64 / 2.0);
        for deg in [12.0, -12.0, 24.0, -24.0, 36.0, -36.0] {
            let turn = turn_about(centre, f64::to_radians(deg));
            let turned = rgb.warp(
                &turn,
                rgb.width(),
                rgb.height(),
                [128, 128, 128],
                |g, x, y| g.bilinear_rgb(x, y),
            );
            if let Ok(found) = self.detect_upright(&turned, which) {
                let back = turn.inverse();
                let un = |p: Vec2| back.transform_point(&Point2::from(p)).coords;
                let (a, b) = (un(found.left_eye), un(found.right_eye));
                let (left_eye, right_eye) = if a.x <= b.x { (a, b) } else { (b, a) };
                let corners = [(0, 0), (1, 0), (0, 1), (1, 1)].map(|(i, j)| {
                    let [x, y, w, h] = found.face;
                    un(Vec2::new((x + i * w) as f64, (y + j * h) as f64))
                });
                let lo = corners.iter().fold(Vec2::repeat(f64::MAX), |m, c| m.inf(c));
                let hi = corners.iter().fold(Vec2::repeat(f64::MIN), |m, c| m.sup(c));
                return Ok(FaceEyes {
                    face: [
                        lo.x as i32,
                        lo.y as i32,
                        (hi.x - lo.x) as i32,
                        (hi.y - lo.y) as i32,
                    ],
                    left_eye,
                    right_eye,
                });
            }
        }
        Err(StageError::input(format!(
            "{first} (also looked for with the image turned by up to ±36°)"
        )))
    }

    /// [`HaarDetector::detect`] for an upright face.
    fn detect_upright(&mut self, rgb: &RgbImage, which: &str) -> Result<FaceEyes, StageError> {
        let w = rgb.width() as i32;
        let (face, equalized) =
            self.find_face(rgb, &format!("the {which} image"))
                .map_err(|e| match e {
                    StageError::Input(m) => StageError::input(format!("aligner `haar`: {m}")),
                    other => other,
                })?;
        // Eyes lie in the upper part of the face box: search there only, enlarged so that the
        // eyes of a small face reach the eye cascade's 20 px window.
        let band_h = (face.height * 6 / 10).max(1);
        let mut band = Vec::with_capacity((face.width * band_h) as usize);
        for y in face.y..face.y + band_h {
            let row = (y * w + face.x) as usize;
            band.extend_from_slice(&equalized[row..row + face.width as usize]);
        }
        let zoom = (EYE_SEARCH_WIDTH_PX / face.width as f64).max(1.0);
        let (band, bw, bh) = enlarge(&band, face.width, band_h, zoom)?;
        let eyes = detect(
            &mut self.eye,
            &band,
            bw,
            bh,
            self.options.scale_factor,
            self.options.eye_min_neighbors,
            (bw / 10).max(8),
        )?;
        let centre = |r: &Rect| {
            Vec2::new(
                face.x as f64 + (r.x as f64 + r.width as f64 / 2.0) / zoom - 0.5,
                face.y as f64 + (r.y as f64 + r.height as f64 / 2.0) / zoom - 0.5,
            )
        };
        let mid = face.x as f64 + face.width as f64 / 2.0;
        // The largest detection on each side of the face's midline.
        let pick = |left: bool| {
            eyes.iter()
                .filter(|r| (centre(r).x < mid) == left)
                .max_by_key(|r| r.width * r.height)
                .map(centre)
        };
        let face_box = [face.x, face.y, face.width, face.height];
        match (pick(true), pick(false)) {
            (Some(left_eye), Some(right_eye)) => Ok(FaceEyes {
                face: face_box,
                left_eye,
                right_eye,
            }),
            (l, r) => Err(StageError::input(format!(
                "aligner `haar`: found a face at {face_box:?} in the {which} image but not {}; \
                 try a lower eye_min_neighbors, or aligner `landmarks`",
                match (l, r) {
                    (None, None) => "its eyes",
                    (None, _) => "its left eye",
                    _ => "its right eye",
                }
            ))),
        }
    }
}

/// The eye band of a face narrower than this is enlarged to it before the eye cascade runs.
const EYE_SEARCH_WIDTH_PX: f64 = 160.0;

/// `gray` (w × h) scaled by `zoom` (bilinear), with its new size.
fn enlarge(gray: &[u8], w: i32, h: i32, zoom: f64) -> Result<(Vec<u8>, i32, i32), StageError> {
    if zoom <= 1.0 {
        return Ok((gray.to_vec(), w, h));
    }
    let (nw, nh) = (
        (w as f64 * zoom).round() as i32,
        (h as f64 * zoom).round() as i32,
    );
    let src = Mat::new_rows_cols_with_data(h, w, gray).map_err(cv("wrap an image"))?;
    let mut dst = Mat::default();
    opencv::imgproc::resize(
        &src,
        &mut dst,
        Size::new(nw, nh),
        0.0,
        0.0,
        opencv::imgproc::INTER_LINEAR,
    )
    .map_err(cv("enlarge the eye band"))?;
    Ok((
        dst.data_bytes().map_err(cv("read an image"))?.to_vec(),
        nw,
        nh,
    ))
}

/// The rotation by `angle` (radians) about `centre`.
fn turn_about(centre: Vec2, angle: f64) -> Similarity {
    let r = hairloop_api::nalgebra::Rotation2::new(angle);
    Similarity::new(centre - r * centre, angle, 1.0)
}

fn equalize(gray: &[u8], w: i32, h: i32) -> Result<Vec<u8>, StageError> {
    let src = Mat::new_rows_cols_with_data(h, w, gray).map_err(cv("wrap an image"))?;
    let mut dst = Mat::default();
    opencv::imgproc::equalize_hist(&src, &mut dst).map_err(cv("equalise a histogram"))?;
    Ok(dst.data_bytes().map_err(cv("read an image"))?.to_vec())
}

fn detect(
    cascade: &mut CascadeClassifier,
    gray: &[u8],
    w: i32,
    h: i32,
    scale_factor: f64,
    min_neighbors: i32,
    min_side: i32,
) -> Result<Vec<Rect>, StageError> {
    let src = Mat::new_rows_cols_with_data(h, w, gray).map_err(cv("wrap an image"))?;
    let mut found = Vector::<Rect>::new();
    cascade
        .detect_multi_scale(
            &src,
            &mut found,
            scale_factor,
            min_neighbors,
            0,
            Size::new(min_side, min_side),
            Size::new(0, 0),
        )
        .map_err(cv("run a cascade"))?;
    Ok(found.to_vec())
}

/// The similarity taking segment (a0, a1) onto (b0, b1) exactly.
pub fn similarity_from_pairs(a0: Vec2, a1: Vec2, b0: Vec2, b1: Vec2) -> Option<Similarity> {
    let (va, vb) = (a1 - a0, b1 - b0);
    if va.norm() < 1e-9 || vb.norm() < 1e-9 {
        return None;
    }
    let scale = vb.norm() / va.norm();
    let angle = vb.y.atan2(vb.x) - va.y.atan2(va.x);
    let rotation = hairloop_api::nalgebra::Rotation2::new(angle);
    let translation = b0 - scale * (rotation * a0);
    Some(Similarity::new(translation, angle, scale))
}

/// Aligner `haar`.
#[derive(Debug)]
pub struct HaarAligner {
    detector: HaarDetector,
    /// The last target seen, its face and eyes and what the refinement reads of it: a run's
    /// target is the same image every iteration, so it is detected and blurred once.
    target: Option<(RgbImage, FaceEyes, refine::Blurred)>,
}

impl HaarAligner {
    pub fn new(options: HaarOptions, ctx: &StageContext) -> Result<Self, StageError> {
        Ok(HaarAligner {
            detector: HaarDetector::new(options, &ctx.base_dir)?,
            target: None,
        })
    }
}

impl Aligner for HaarAligner {
    fn align(
        &mut self,
        target: &Observation,
        current: &Observation,
    ) -> Result<Similarity, StageError> {
        let (_, t, t_blurred) = match self.target.take() {
            Some(known) if known.0 == target.rgb => self.target.insert(known),
            _ => {
                let t = self.detector.detect(&target.rgb, "target")?;
                let blurred = refine::Blurred::of(&target.rgb);
                self.target.insert((target.rgb.clone(), t, blurred))
            }
        };
        let (t, t_blurred) = (*t, &*t_blurred);
        let c = self.detector.detect(&current.rgb, "current")?;
        let eyes = similarity_from_pairs(t.left_eye, t.right_eye, c.left_eye, c.right_eye)
            .ok_or_else(|| {
                StageError::input("aligner `haar`: the two eye centres coincide in one frame")
            })?;
        let refined = refine::refine(t_blurred, &refine::Blurred::of(&current.rgb), t.face, &eyes);
        Ok(refined.unwrap_or(eyes))
    }
}

/// The plugins of this crate: aligner `haar`, segmenters `face-grabcut` and `color`.
pub fn plugins() -> Vec<Plugin> {
    hairloop_opencv_options::listed(
        |o, ctx| Ok(Box::new(HaarAligner::new(o, ctx)?)),
        |o, ctx| Ok(Box::new(FaceGrabCut::new(o, ctx)?)),
        |o, _| Ok(Box::new(ColorSegmenter::new(o))),
    )
}

hairloop_api::export_plugins!(plugins);
