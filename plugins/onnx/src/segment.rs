//! Segmenter `onnx`: a hair-segmentation or face-parsing network.
//!
//! Contract: input 1×3×H×W, RGB in [0, 1] (then `(x − mean) / std` per channel; the whole
//! image, not masked); output 1×C×H×W of per-class scores at the input's size. The hair
//! probability is the softmax over the C classes taken at `hair_class` (`scores = "softmax"`,
//! for logits: face-parsing networks, MediaPipe's two-class hair model), the logistic of that
//! channel (`"sigmoid"`, one-channel hair logits), or the channel itself (`"probability"`).
//! It is resized back to the image (bilinear) and thresholded.

use crate::network::{image_tensor, resample, Network, Normalise};
use crate::orientation::REQUIRED_PATH;
use hairloop_api::morphology::close;
use hairloop_api::options::{above, odd, within, Accepts};
use hairloop_api::{Grid, Mask, Observation, Segmenter, StageError};
use std::path::{Path, PathBuf};

hairloop_api::options! {
    /// Options of segmenter `onnx`.
    pub struct OnnxSegmenterOptions {
        /// path of the .onnx model (required; relative: from the experiment's folder)
        model: PathBuf = PathBuf::new(), REQUIRED_PATH;
        /// model input width; 0 with input_height 0 = the image's own size
        input_width: usize = 512, within(0.0, 8192.0);
        /// model input height
        input_height: usize = 512, within(0.0, 8192.0);
        /// per-channel mean subtracted from RGB in [0, 1]: (x − mean) / std
        mean: [f32; 3] = [0.0; 3], within(-1e6, 1e6);
        /// per-channel divisor after the mean
        std: [f32; 3] = [1.0; 3], above(0.0, 1e6);
        /// threads tract's matrix products use (0 = every core; the results do not depend on it): 1 suits runs whose trials already fill the cores, 0 a single trial or a photo
        threads: usize = 1, within(0.0, 1024.0);
        /// output channel of the hair class (face-parsing networks: e.g. 17 of 19 in CelebAMask-HQ's labels; MediaPipe's hair model: 1)
        hair_class: usize = 1, within(0.0, 1000.0);
        /// what the output holds: "softmax" (logits over the classes), "sigmoid" (logits of hair alone), "probability"
        scores: String = "softmax".into(), SCORES;
        /// a pixel is hair where its hair probability is at least this
        threshold: f32 = 0.5, within(0.0, 1.0);
        /// square closing of the mask, px; 1 = none
        close: usize = 1, odd(1, 63);
    }
    check_together = |o: &OnnxSegmenterOptions| {
        if (o.input_width == 0) != (o.input_height == 0) {
            return Err(StageError::option(
                "input_width",
                "input_width and input_height must both be 0 (image size) or both be set",
            ));
        }
        Ok(())
    };
}

const SCORES: Accepts = Accepts::Rule {
    check: |v| match v.as_str() {
        Some("softmax" | "sigmoid" | "probability") => Ok(()),
        _ => Err(format!(
            "must be \"softmax\", \"sigmoid\" or \"probability\", got {v}"
        )),
    },
    describe: "\"softmax\", \"sigmoid\" or \"probability\"",
};

const CONTRACT: &str = "a segmentation model takes 1x3xHxW and returns 1xCxHxW class scores";

/// A loaded segmentation model.
#[derive(Debug)]
pub struct OnnxSegmenter {
    options: OnnxSegmenterOptions,
    net: Network,
}

impl OnnxSegmenter {
    pub fn new(options: OnnxSegmenterOptions, base_dir: &Path) -> Result<Self, StageError> {
        hairloop_api::Options::validate(&options)?;
        let mut net = Network::load_tract(
            "segmenter `onnx`",
            CONTRACT,
            &options.model,
            base_dir,
            options.threads,
        )?;
        if options.input_width > 0 {
            net.prepare((options.input_width, options.input_height))?;
        }
        Ok(OnnxSegmenter { options, net })
    }

    /// The hair probability of every pixel of `rgb`.
    pub fn probability(&mut self, rgb: &hairloop_api::RgbImage) -> Result<Grid<f32>, StageError> {
        let (w, h) = (rgb.width(), rgb.height());
        if w == 0 || h == 0 {
            return Err(StageError::input("segmenter `onnx`: the image is empty"));
        }
        let (mw, mh) = match (self.options.input_width, self.options.input_height) {
            (0, 0) => (w, h),
            size => size,
        };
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
        let shape = out.shape().to_vec();
        if shape.len() != 4 || shape[0] != 1 || shape[2] != mh || shape[3] != mw {
            return Err(self.net.shape_error(format!(
                "returned shape {shape:?} for a 1x3x{mh}x{mw} input"
            )));
        }
        let classes = shape[1];
        let o = &self.options;
        if o.hair_class >= classes || (o.scores == "softmax" && classes < 2) {
            return Err(StageError::option(
                "hair_class",
                format!(
                    "the model returns {classes} class channel(s), so hair_class = {} with scores = \"{}\" cannot be read",
                    o.hair_class, o.scores
                ),
            ));
        }
        let p = Grid::from_fn(mw, mh, |x, y| {
            let s = |c: usize| out[[0, c, y, x]];
            match o.scores.as_str() {
                "softmax" => {
                    let top = (0..classes).map(s).fold(f32::MIN, f32::max);
                    let sum: f32 = (0..classes).map(|c| (s(c) - top).exp()).sum();
                    (s(o.hair_class) - top).exp() / sum
                }
                "sigmoid" => 1.0 / (1.0 + (-s(o.hair_class)).exp()),
                _ => s(o.hair_class).clamp(0.0, 1.0),
            }
        });
        Ok(if (mw, mh) == (w, h) {
            p
        } else {
            resample(&p, w, h)
        })
    }
}

impl Segmenter for OnnxSegmenter {
    fn segment(&mut self, observation: &Observation) -> Result<Mask, StageError> {
        let p = self.probability(&observation.rgb)?;
        let mask: Mask = p.map(|&v| v >= self.options.threshold);
        let mask = close(&mask, self.options.close);
        if mask.count() == 0 {
            return Err(StageError::input(format!(
                "segmenter `onnx`: no pixel reached the hair threshold {} ({} finds no hair in \
                 this image)",
                self.options.threshold,
                self.net.path.display()
            )));
        }
        Ok(mask)
    }
}
