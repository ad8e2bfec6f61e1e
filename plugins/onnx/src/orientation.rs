//! Orientation extractor `onnx`: an ONNX model in HairStep's strand-map format.
//!
//! Contract: input 1×3×H×W, RGB in [0, 1] multiplied by the hair mask (then optionally
//! normalised, `(x − mean) / std` per channel); output 1×2×H×W in [0, 1] encoding the 2D
//! growth direction: `d = sign · (2·out − 1)` per axis, so the field is directed, θ in [0, 2π).
//! Which output channel is the x axis and the sign of each axis are options. Confidence is
//! |d| capped at 1 (a HairStep map has |d| ≈ 1 on hair, ≈ 0 where it saw none).
//!
//! The image is resized (bilinear) to the model's input size and the decoded direction resized
//! back; `input_width = input_height = 0` feeds the image at its own size (for fully
//! convolutional models), with one optimised plan kept per size. Then `crop_margin` runs the
//! model only on the window around the mask (its corners on multiples of `crop_multiple`, so a
//! run sees few sizes): a margin of at least the model's receptive radius gives the same field on
//! the mask as the whole image (bit for bit with tract, which sums every pixel alike), at a
//! cost that follows the hair's area rather than the frame's.
//!
//! `engine` picks what runs the model: tract (built in; the field does not depend on `threads`)
//! or ONNX Runtime (`engine = "onnxruntime"`, its C library from the PyPI wheel named by
//! `onnxruntime_library` or `ORT_DYLIB_PATH`): 3–4× faster on this project's machine, the
//! directions within about 0.001° of tract's.

use crate::network::{image_tensor, Engine, Network, Normalise};
use crate::onnxruntime;
use hairloop_api::options::{above, within, Accepts};
use hairloop_api::orientation::wrap;
use hairloop_api::{Grid, Mask, OrientationExtractor, OrientationField, RgbImage, StageError};
use std::f32::consts::PI;
use std::path::{Path, PathBuf};

hairloop_api::options! {
    /// Options of orientation extractor `onnx`.
    pub struct OnnxOptions {
        /// path of the .onnx model (required; relative: from the experiment's folder)
        model: PathBuf = PathBuf::new(), REQUIRED_PATH;
        /// model input width; 0 with input_height 0 = the image's own size
        input_width: usize = 512, within(0.0, 8192.0);
        /// model input height
        input_height: usize = 512, within(0.0, 8192.0);
        /// px of context around the mask's bounding box when the model runs on that window of the image instead of all of it (input_width = input_height = 0 only); 0 = the whole image. With a fully convolutional model and a margin at least its receptive field's radius, the field on the mask is the whole image's
        crop_margin: usize = 0, within(0.0, 8192.0);
        /// the window's corners lie on multiples of this many px (a model that halves its input k times needs a multiple of 2^k), so its size takes few values and its strides line up with the whole image's; at the image's right and bottom edges the window ends with the image, so the image's own size must suit the model, as without a window
        crop_multiple: usize = 32, within(1.0, 4096.0);
        /// per-channel mean subtracted after masking: (x − mean) / std
        mean: [f32; 3] = [0.0; 3], within(-1e6, 1e6);
        /// per-channel divisor after the mean
        std: [f32; 3] = [1.0; 3], above(0.0, 1e6);
        /// threads the engine uses (0 = every core; with tract the results do not depend on it): 1 suits runs whose trials already fill the cores, 0 a single trial or a photo
        threads: usize = 1, within(0.0, 1024.0);
        /// what runs the model: "tract" (built in) or "onnxruntime" (ONNX Runtime's CPU library, loaded at run time: several times faster; directions agree with tract's within about 0.001 degrees, not bit for bit)
        engine: String = "tract".into(), ENGINE;
        /// ONNX Runtime's shared library for engine "onnxruntime" (after `pip install onnxruntime`: the libonnxruntime.so.* in the package's capi folder; relative: from the experiment's folder); empty = the ORT_DYLIB_PATH environment variable
        onnxruntime_library: PathBuf = PathBuf::new();
        /// also run the model on the left–right mirrored image (the crop window, with crop_margin) and average the two directions (the mirrored one with its x component turned back): twice the model's time, for a field that no longer leans the way the model's receptive field does
        mirror_average: bool = false;
        /// output channel holding the x (rightward) component (the other holds y)
        x_channel: usize = 0, within(0.0, 1.0);
        /// sign of the decoded x component (-1 if the model's x points left)
        x_sign: f32 = 1.0, SIGN;
        /// sign of the decoded y component: 1 = pointing down the image (as rows do), -1 = up
        y_sign: f32 = 1.0, SIGN;
    }
    check_together = |o: &OnnxOptions| {
        if (o.input_width == 0) != (o.input_height == 0) {
            return Err(StageError::option(
                "input_width",
                "input_width and input_height must both be 0 (image size) or both be set",
            ));
        }
        if o.crop_margin > 0 && o.input_width > 0 {
            return Err(StageError::option(
                "crop_margin",
                "a crop window runs the model at the image's own scale: set input_width = input_height = 0 with it",
            ));
        }
        Ok(())
    };
}

pub(crate) const SIGN: Accepts = Accepts::Rule {
    check: |v| match v.as_float() {
        Some(x) if x == 1.0 || x == -1.0 => Ok(()),
        _ => Err(format!("must be 1 or -1, got {v}")),
    },
    describe: "1 or -1",
};

const ENGINE: Accepts = Accepts::Rule {
    check: |v| match v.as_str() {
        Some("tract" | "onnxruntime") => Ok(()),
        _ => Err(format!("must be \"tract\" or \"onnxruntime\", got {v}")),
    },
    describe: "\"tract\" or \"onnxruntime\"",
};

impl OnnxOptions {
    /// The engine these options choose; a relative library path resolves against `base_dir`.
    fn engine(&self, base_dir: &Path) -> Result<Engine, StageError> {
        let threads = self.threads;
        Ok(match self.engine.as_str() {
            "onnxruntime" => Engine::OnnxRuntime {
                library: base_dir.join(onnxruntime::library_path(&self.onnxruntime_library)?),
                threads,
            },
            _ => Engine::Tract { threads },
        })
    }
}

pub(crate) const REQUIRED_PATH: Accepts = Accepts::Rule {
    check: |v| match v.as_str() {
        Some(p) if !p.is_empty() => Ok(()),
        _ => Err("is required: the path of the .onnx model".into()),
    },
    describe: "required",
};

const CONTRACT: &str = "a HairStep-format model takes 1x3xHxW and returns 1x2xHxW";

/// A loaded strand-map model.
#[derive(Debug)]
pub struct OnnxExtractor {
    options: OnnxOptions,
    net: Network,
}

impl OnnxExtractor {
    /// Loads the model; a relative path resolves against `base_dir`. Checks its declared input
    /// shape, and builds the plan for a fixed input size at once, so a bad model fails here.
    pub fn new(options: OnnxOptions, base_dir: &Path) -> Result<Self, StageError> {
        hairloop_api::Options::validate(&options)?;
        let mut net = Network::load(
            "orientation `onnx`",
            CONTRACT,
            &options.model,
            base_dir,
            &options.engine(base_dir)?,
        )?;
        if options.input_width > 0 {
            net.prepare((options.input_width, options.input_height))?;
        }
        Ok(OnnxExtractor { options, net })
    }

    /// Runs the model on the masked image and decodes the directed field (see crate docs).
    pub fn field(&mut self, rgb: &RgbImage, mask: &Mask) -> Result<OrientationField, StageError> {
        if !rgb.same_size(mask) {
            return Err(StageError::input(format!(
                "orientation `onnx`: image is {}x{} but the mask is {}x{}",
                rgb.width(),
                rgb.height(),
                mask.width(),
                mask.height()
            )));
        }
        let (w, h) = (rgb.width(), rgb.height());
        if w == 0 || h == 0 {
            return Err(StageError::input("orientation `onnx`: the image is empty"));
        }
        if mask.bounding_box().is_none() {
            // no hair, no field: not worth a network run (perception then says what is wrong)
            return Ok(OrientationField::empty(w, h, true));
        }
        let (margin, multiple) = (self.options.crop_margin, self.options.crop_multiple);
        let Some((x0, y0, x1, y1)) = crop_window(mask, margin, multiple) else {
            return self.field_of(rgb, mask);
        };
        let (cw, ch) = (x1 - x0, y1 - y0);
        let inside = self.field_of(
            &Grid::from_fn(cw, ch, |x, y| rgb[(x0 + x, y0 + y)]),
            &Grid::from_fn(cw, ch, |x, y| mask[(x0 + x, y0 + y)]),
        )?;
        let mut field = OrientationField::empty(w, h, true);
        for y in 0..ch {
            let row = (y0 + y) * w + x0..(y0 + y) * w + x1;
            let from = y * cw..(y + 1) * cw;
            field.angle.data_mut()[row.clone()].copy_from_slice(&inside.angle.data()[from.clone()]);
            field.confidence.data_mut()[row].copy_from_slice(&inside.confidence.data()[from]);
        }
        Ok(field)
    }

    /// The field of the whole of `rgb` (the model's input size, or the image's own).
    fn field_of(&mut self, rgb: &RgbImage, mask: &Mask) -> Result<OrientationField, StageError> {
        let (w, h) = (rgb.width(), rgb.height());
        let (mw, mh) = match (self.options.input_width, self.options.input_height) {
            (0, 0) => (w, h),
            size => size,
        };
        let normalise = Normalise {
            mean: self.options.mean,
            std: self.options.std,
        };
        let (mut dx, mut dy) = self.directions(rgb, mask, (mw, mh), normalise)?;
        if self.options.mirror_average {
            let mirrored = |x: usize| w - 1 - x;
            let (mx, my) = self.directions(
                &Grid::from_fn(w, h, |x, y| rgb[(mirrored(x), y)]),
                &Grid::from_fn(w, h, |x, y| mask[(mirrored(x), y)]),
                (mw, mh),
                normalise,
            )?;
            for y in 0..mh {
                for x in 0..mw {
                    // the mirrored image's pixel mw − 1 − x, its x component pointing back
                    dx[(x, y)] = 0.5 * (dx[(x, y)] - mx[(mw - 1 - x, y)]);
                    dy[(x, y)] = 0.5 * (dy[(x, y)] + my[(mw - 1 - x, y)]);
                }
            }
        }
        let mut field = OrientationField::empty(w, h, true);
        let (sx, sy) = (mw as f64 / w as f64, mh as f64 / h as f64);
        for y in 0..h {
            for x in 0..w {
                if !mask[(x, y)] {
                    continue;
                }
                // pixel-centre mapping between the two grids
                let (u, v) = ((x as f64 + 0.5) * sx - 0.5, (y as f64 + 0.5) * sy - 0.5);
                let (u, v) = (u.clamp(0.0, (mw - 1) as f64), v.clamp(0.0, (mh - 1) as f64));
                let (vx, vy) = (
                    dx.bilinear(u, v).unwrap_or(0.0),
                    dy.bilinear(u, v).unwrap_or(0.0),
                );
                field.angle[(x, y)] = wrap(vy.atan2(vx), 2.0 * PI);
                field.confidence[(x, y)] = (vx * vx + vy * vy).sqrt().min(1.0);
            }
        }
        Ok(field)
    }

    /// The model's decoded direction components (x, y) on its input grid of `size`.
    fn directions(
        &mut self,
        rgb: &RgbImage,
        mask: &Mask,
        (mw, mh): (usize, usize),
        normalise: Normalise,
    ) -> Result<(Grid<f32>, Grid<f32>), StageError> {
        let input = image_tensor(rgb, Some(mask), mw, mh, normalise);
        let out = self.net.run(input, (mw, mh))?;
        if out.shape() != [1, 2, mh, mw] {
            return Err(self.net.shape_error(format!(
                "returned shape {:?} for a 1x3x{mh}x{mw} input",
                out.shape()
            )));
        }
        let xc = self.options.x_channel;
        let decode = |c: usize, sign: f32| {
            Grid::from_fn(mw, mh, |x, y| sign * (2.0 * out[[0, c, y, x]] - 1.0))
        };
        Ok((
            decode(xc, self.options.x_sign),
            decode(1 - xc, self.options.y_sign),
        ))
    }
}

/// The window [x0, x1) × [y0, y1) that `crop_margin` runs a model on: the mask's bounding box
/// grown by `margin`, its corners rounded out to multiples of `multiple` (clipped at the image's
/// edges, where the window keeps the image's remainder); `None` for the whole image (no margin,
/// an empty mask, or a window that would cover the image anyway).
pub fn crop_window(
    mask: &Mask,
    margin: usize,
    multiple: usize,
) -> Option<(usize, usize, usize, usize)> {
    if margin == 0 {
        return None;
    }
    let (x0, y0, x1, y1) = mask.bounding_box()?;
    let start = |v: usize| v.saturating_sub(margin) / multiple * multiple;
    let end = |v: usize, size: usize| ((v + margin).div_ceil(multiple) * multiple).min(size);
    let window = (
        start(x0),
        start(y0),
        end(x1, mask.width()),
        end(y1, mask.height()),
    );
    (window != (0, 0, mask.width(), mask.height())).then_some(window)
}

impl OrientationExtractor for OnnxExtractor {
    fn extract(&mut self, rgb: &RgbImage, mask: &Mask) -> Result<OrientationField, StageError> {
        self.field(rgb, mask)
    }
}
