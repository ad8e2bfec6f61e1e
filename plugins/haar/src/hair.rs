//! Segmenter `face-grabcut`: the hair of an ordinary portrait, without a model. The Haar face
//! box says where hair can be — above the face and beside it, never inside its lower part
//! (skin) or far from the head — and GrabCut learns the hair's and the rest's colours from
//! those seeds and draws the boundary.
//!
//! Seeds, in units of the face box (x, y, w, h): a strip just above the box's top centre is
//! sure hair (the fringe's root line: a head with hair has hair there); the box below the
//! brows, the neck below the box and everything beyond `above` face heights over it or
//! `beside` face widths to its sides is sure background; the band around the top of the head
//! is probably hair, the rest probably background.

use crate::{cv, HaarDetector, HaarOptions, DEBIAN_CASCADES};
use hairloop_api::morphology::{close, keep_largest_component};
use hairloop_api::options::{odd, within};
use hairloop_api::{Mask, Observation, RgbImage, Segmenter, StageContext, StageError};
use opencv::core::{Mat, Rect, Vec3b};
use opencv::imgproc::{grab_cut, GC_BGD, GC_FGD, GC_INIT_WITH_MASK, GC_PR_BGD, GC_PR_FGD};
use opencv::prelude::*;
use std::path::{Path, PathBuf};

hairloop_api::options! {
    /// Options of segmenter `face-grabcut`.
    pub struct FaceGrabCutOptions {
        /// face cascade XML (relative paths: from the experiment file's folder)
        face_cascade: PathBuf = Path::new(DEBIAN_CASCADES).join("haarcascade_frontalface_default.xml");
        /// detector pyramid step
        scale_factor: f64 = 1.1, within(1.01, 2.0);
        /// neighbouring detections a face needs
        face_min_neighbors: i32 = 5, within(0.0, 50.0);
        /// smallest face, as a fraction of the image's shorter side
        min_face_fraction: f64 = 0.15, within(0.01, 1.0);
        /// how far above the face box's top hair may reach, in face heights
        above: f64 = 0.8, within(0.1, 3.0);
        /// how far beside the face box hair may reach, in face widths
        beside: f64 = 0.45, within(0.0, 2.0);
        /// how far below the face box's bottom hair may reach, in face heights
        below: f64 = 0.2, within(0.0, 3.0);
        /// GrabCut iterations
        iterations: usize = 5, within(1.0, 50.0);
        /// square closing of the result, px (fills gaps between strands); 1 = none
        close: usize = 5, odd(1, 63);
    }
}

/// Segmenter `face-grabcut`.
pub struct FaceGrabCut {
    options: FaceGrabCutOptions,
    detector: HaarDetector,
}

impl std::fmt::Debug for FaceGrabCut {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FaceGrabCut")
            .field("options", &self.options)
            .finish()
    }
}

impl FaceGrabCut {
    pub fn new(options: FaceGrabCutOptions, ctx: &StageContext) -> Result<Self, StageError> {
        hairloop_api::Options::validate(&options)?;
        let haar = HaarOptions {
            face_cascade: options.face_cascade.clone(),
            scale_factor: options.scale_factor,
            face_min_neighbors: options.face_min_neighbors,
            min_face_fraction: options.min_face_fraction,
            ..HaarOptions::default()
        };
        Ok(FaceGrabCut {
            detector: HaarDetector::new(haar, &ctx.base_dir)?,
            options,
        })
    }

    /// The hair mask of `rgb` and the face box it was seeded from.
    pub fn segment_rgb(&mut self, rgb: &RgbImage) -> Result<(Mask, [i32; 4]), StageError> {
        let (face, _) = self
            .detector
            .find_face(rgb, "the image")
            .map_err(|e| match e {
                StageError::Input(m) => StageError::input(format!(
                "segmenter `face-grabcut`: {m}; for an image without a face use segmenter `color`"
            )),
                other => other,
            })?;
        let seeds = seeds(rgb.width(), rgb.height(), &face, &self.options);
        let mask = grabcut(rgb, seeds, self.options.iterations)?;
        let mask = close(&keep_largest_component(&mask), self.options.close);
        if mask.count() == 0 {
            return Err(StageError::input(
                "segmenter `face-grabcut`: no hair found around the face",
            ));
        }
        Ok((mask, [face.x, face.y, face.width, face.height]))
    }
}

impl Segmenter for FaceGrabCut {
    fn segment(&mut self, observation: &Observation) -> Result<Mask, StageError> {
        self.segment_rgb(&observation.rgb).map(|(m, _)| m)
    }
}

/// GrabCut's label per pixel, from the face box (see the module's text).
fn seeds(w: usize, h: usize, face: &Rect, o: &FaceGrabCutOptions) -> Vec<u8> {
    let (fx, fy, fw, fh) = (
        face.x as f64,
        face.y as f64,
        face.width as f64,
        face.height as f64,
    );
    let inside = |x: f64, y: f64, x0: f64, x1: f64, y0: f64, y1: f64| {
        x >= fx + x0 * fw && x < fx + x1 * fw && y >= fy + y0 * fh && y < fy + y1 * fh
    };
    let mut labels = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let (x, y) = (x as f64 + 0.5, y as f64 + 0.5);
            let reach = inside(x, y, -o.beside, 1.0 + o.beside, -o.above, 1.0 + o.below);
            let label = if !reach {
                GC_BGD
            } else if inside(x, y, 0.3, 0.7, -0.22, -0.08) {
                GC_FGD // the fringe's root line above the forehead
            } else if inside(x, y, 0.2, 0.8, 0.3, 1.0)
                || inside(x, y, 0.15, 0.85, 1.0, 1.0 + o.below + 1.0)
            {
                GC_BGD // the face below the brows, the neck and chin
            } else if inside(x, y, -o.beside, 1.0 + o.beside, -o.above, 0.25) {
                GC_PR_FGD // around the top of the head
            } else {
                GC_PR_BGD
            };
            labels.push(label as u8);
        }
    }
    labels
}

fn grabcut(rgb: &RgbImage, seeds: Vec<u8>, iterations: usize) -> Result<Mask, StageError> {
    let (w, h) = (rgb.width() as i32, rgb.height() as i32);
    let fail = |what| cv(what);
    // OpenCV wants BGR
    let bgr: Vec<u8> = rgb.data().iter().flat_map(|p| [p[2], p[1], p[0]]).collect();
    let image =
        Mat::new_rows_cols_with_bytes::<Vec3b>(h, w, &bgr).map_err(fail("wrap an image"))?;
    let mut labels = Mat::new_rows_cols_with_data(h, w, &seeds)
        .map_err(fail("wrap the seeds"))?
        .try_clone()
        .map_err(fail("copy the seeds"))?;
    let (mut bgd, mut fgd) = (Mat::default(), Mat::default());
    grab_cut(
        &image,
        &mut labels,
        Rect::default(),
        &mut bgd,
        &mut fgd,
        iterations as i32,
        GC_INIT_WITH_MASK,
    )
    .map_err(fail("run GrabCut"))?;
    let out = labels.data_bytes().map_err(fail("read GrabCut's labels"))?;
    Mask::from_vec(
        w as usize,
        h as usize,
        out.iter()
            .map(|&l| l as i32 == GC_FGD || l as i32 == GC_PR_FGD)
            .collect(),
    )
    .ok_or_else(|| {
        StageError::runtime("segmenter `face-grabcut`: GrabCut returned a wrong-size mask")
    })
}
