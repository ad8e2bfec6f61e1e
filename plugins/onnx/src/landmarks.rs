//! Aligner `onnx-landmarks`: face landmarks from a landmark network in the target and in the
//! current image, and the least-squares similarity between the points both name (as aligner
//! `landmarks` fits the landmarks a frame comes with).
//!
//! Contract: input 1×3×H×W, RGB in [0, 1] (then `(x − mean) / std` per channel), the whole
//! image resized to the model's input; output the K points as 1×K×2 or 1×2K, each (x, y) —
//! `coordinates = "normalized"`: fractions of the input's width and height (0 and 1 at its
//! edges), `"pixels"`: pixels of the model's input. `points` names the K outputs in order,
//! with the names the other stages use: `left_eye`, `right_eye` (the eye with the smaller x),
//! `left_brow`, `right_brow`, `nose_tip`, `mouth_left`, `mouth_right`; "" skips an output
//! (e.g. the jaw points of a 68-point model). A model that expects a face crop rather than the
//! whole image needs the crop done before it (a capture script writing `landmarks.json`, and
//! aligner `landmarks`).

use crate::network::{image_tensor, Network, Normalise};
use crate::orientation::REQUIRED_PATH;
use hairloop_api::options::{above, within, Accepts};
use hairloop_api::similarity::{fit_similarity, rms_residual};
use hairloop_api::{Aligner, Landmarks, Observation, RgbImage, Similarity, StageError, Vec2};
use std::path::{Path, PathBuf};

hairloop_api::options! {
    /// Options of aligner `onnx-landmarks`.
    pub struct OnnxLandmarkOptions {
        /// path of the .onnx model (required; relative: from the experiment's folder)
        model: PathBuf = PathBuf::new(), REQUIRED_PATH;
        /// model input width; 0 = the width the model declares
        input_width: usize = 0, within(0.0, 8192.0);
        /// model input height; 0 = the height the model declares
        input_height: usize = 0, within(0.0, 8192.0);
        /// per-channel mean subtracted from RGB in [0, 1]: (x − mean) / std
        mean: [f32; 3] = [0.0; 3], within(-1e6, 1e6);
        /// per-channel divisor after the mean
        std: [f32; 3] = [1.0; 3], above(0.0, 1e6);
        /// threads tract's matrix products use (0 = every core; the results do not depend on it): 1 suits runs whose trials already fill the cores, 0 a single trial or a photo
        threads: usize = 1, within(0.0, 1024.0);
        /// the name of each output point in order (left_eye, right_eye, left_brow, right_brow, nose_tip, mouth_left, mouth_right; "" = unused); required
        points: Vec<String> = Vec::new(), POINTS;
        /// "normalized" (fractions of the input's size) or "pixels" (of the model's input)
        coordinates: String = "normalized".into(), COORDINATES;
        /// largest accepted RMS fit residual in current-image pixels; 0 = no limit
        max_rms_px: f64 = 0.0, within(0.0, 1e6);
    }
    check_together = |o: &OnnxLandmarkOptions| {
        if (o.input_width == 0) != (o.input_height == 0) {
            return Err(StageError::option(
                "input_width",
                "input_width and input_height must both be 0 (the model's size) or both be set",
            ));
        }
        Ok(())
    };
}

const POINTS: Accepts = Accepts::Rule {
    check: |v| {
        let names: Vec<String> = hairloop_api::options::decode(v)?;
        let used: Vec<&String> = names.iter().filter(|n| !n.is_empty()).collect();
        if used.len() < 2 {
            return Err("is required: name at least two of the model's output points (a similarity needs two pairs)".into());
        }
        for (i, n) in used.iter().enumerate() {
            if used[..i].contains(n) {
                return Err(format!("names `{n}` twice"));
            }
        }
        Ok(())
    },
    describe: "required: at least two names",
};

const COORDINATES: Accepts = Accepts::Rule {
    check: |v| match v.as_str() {
        Some("normalized" | "pixels") => Ok(()),
        _ => Err(format!("must be \"normalized\" or \"pixels\", got {v}")),
    },
    describe: "\"normalized\" or \"pixels\"",
};

const CONTRACT: &str =
    "a landmark model takes 1x3xHxW and returns its K points as 1xKx2 or 1x2K (x, y)";

/// A loaded landmark model.
#[derive(Debug)]
pub struct OnnxLandmarks {
    options: OnnxLandmarkOptions,
    net: Network,
    size: (usize, usize),
}

impl OnnxLandmarks {
    pub fn new(options: OnnxLandmarkOptions, base_dir: &Path) -> Result<Self, StageError> {
        hairloop_api::Options::validate(&options)?;
        let mut net = Network::load_tract(
            "aligner `onnx-landmarks`",
            CONTRACT,
            &options.model,
            base_dir,
            options.threads,
        )?;
        let size = match (options.input_width, options.input_height) {
            (0, 0) => net.declared_size().ok_or_else(|| {
                StageError::option(
                    "input_width",
                    format!(
                        "{} does not declare a fixed input size: set input_width and input_height",
                        net.path.display()
                    ),
                )
            })?,
            size => size,
        };
        net.prepare(size)?;
        Ok(OnnxLandmarks { options, net, size })
    }

    /// The named points the model finds in `rgb`, in its pixels.
    pub fn landmarks(&mut self, rgb: &RgbImage, which: &str) -> Result<Landmarks, StageError> {
        let (w, h) = (rgb.width(), rgb.height());
        if w == 0 || h == 0 {
            return Err(StageError::input(format!(
                "aligner `onnx-landmarks`: the {which} image is empty"
            )));
        }
        let (mw, mh) = self.size;
        let o = &self.options;
        let input = image_tensor(
            rgb,
            None,
            mw,
            mh,
            Normalise {
                mean: o.mean,
                std: o.std,
            },
        );
        let out = self.net.run(input, (mw, mh))?;
        let k = self.options.points.len();
        let shape = out.shape().to_vec();
        if !(shape == [1, k, 2] || shape == [1, 2 * k]) {
            return Err(self.net.shape_error(format!(
                "returned shape {shape:?}, but `points` names {k} points (1x{k}x2 or 1x{} expected)",
                2 * k
            )));
        }
        let flat: Vec<f32> = out.iter().copied().collect();
        let mut found = Landmarks::default();
        for (i, name) in self.options.points.iter().enumerate() {
            if name.is_empty() {
                continue;
            }
            let (x, y) = (flat[2 * i] as f64, flat[2 * i + 1] as f64);
            // pixel centres: fraction f of the input is pixel f·size − 0.5 of the image
            let (fx, fy) = match self.options.coordinates.as_str() {
                "normalized" => (x, y),
                _ => ((x + 0.5) / mw as f64, (y + 0.5) / mh as f64),
            };
            found.insert(name, Vec2::new(fx * w as f64 - 0.5, fy * h as f64 - 0.5));
        }
        Ok(found)
    }
}

impl Aligner for OnnxLandmarks {
    fn align(
        &mut self,
        target: &Observation,
        current: &Observation,
    ) -> Result<Similarity, StageError> {
        let t = self.landmarks(&target.rgb, "target")?;
        let c = self.landmarks(&current.rgb, "current")?;
        let pairs: Vec<(Vec2, Vec2)> = t
            .correspondences(&c)
            .into_iter()
            .map(|(_, a, b)| (a, b))
            .collect();
        let fit = fit_similarity(&pairs).ok_or_else(|| {
            StageError::input(format!(
                "aligner `onnx-landmarks`: the target's points coincide, so no similarity fits \
                 them ({} finds no face there?)",
                self.net.path.display()
            ))
        })?;
        let rms = rms_residual(&fit, &pairs);
        if self.options.max_rms_px > 0.0 && rms > self.options.max_rms_px {
            return Err(StageError::input(format!(
                "aligner `onnx-landmarks`: the best similarity leaves an RMS residual of \
                 {rms:.2} px, above max_rms_px = {}; the points found do not correspond",
                self.options.max_rms_px
            )));
        }
        Ok(fit)
    }
}
