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

use crate::grabcut::{self, GC_BGD, GC_FGD, GC_PR_BGD, GC_PR_FGD};
use crate::{FaceGrabCutOptions, HaarDetector, HaarOptions};
use hairloop_api::morphology::{close, keep_largest_component};
use hairloop_api::{Mask, Observation, RgbImage, Segmenter, StageContext, StageError};
use opencv::core::Rect;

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
        let mask = grabcut::run(
            rgb,
            seeds,
            self.options.iterations,
            "segmenter `face-grabcut`",
        )?;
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
