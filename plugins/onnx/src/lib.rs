//! Orientation extractor `onnx`: an ONNX model in HairStep's strand-map format, run with tract.
//!
//! Contract: input 1×3×H×W, RGB in [0, 1] multiplied by the hair mask (then optionally
//! normalised, `(x − mean) / std` per channel); output 1×2×H×W in [0, 1] encoding the 2D
//! growth direction: `d = sign · (2·out − 1)` per axis, so the field is directed, θ in [0, 2π).
//! Which output channel is the x axis and the sign of each axis are options. Confidence is
//! |d| capped at 1 (a HairStep map has |d| ≈ 1 on hair, ≈ 0 where it saw none).
//!
//! The image is resized (bilinear) to the model's input size and the decoded direction resized
//! back; `input_width = input_height = 0` feeds the image at its own size (for fully
//! convolutional models), with one optimised plan kept per size.

use hairloop_api::options::{above, within, Accepts};
use hairloop_api::orientation::wrap;
use hairloop_api::{
    Factory, Grid, Mask, OrientationExtractor, OrientationField, Plugin, PluginInfo, RgbImage,
    StageContext, StageError, StageKind,
};
use std::collections::HashMap;
use std::f32::consts::PI;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;

hairloop_api::options! {
    /// Options of orientation extractor `onnx`.
    pub struct OnnxOptions {
        /// path of the .onnx model (required; relative: from the experiment's folder)
        model: PathBuf = PathBuf::new(), REQUIRED_PATH;
        /// model input width; 0 with input_height 0 = the image's own size
        input_width: usize = 512, within(0.0, 8192.0);
        /// model input height
        input_height: usize = 512, within(0.0, 8192.0);
        /// per-channel mean subtracted after masking: (x − mean) / std
        mean: [f32; 3] = [0.0; 3], within(-1e6, 1e6);
        /// per-channel divisor after the mean
        std: [f32; 3] = [1.0; 3], above(0.0, 1e6);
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
        Ok(())
    };
}

const SIGN: Accepts = Accepts::Rule {
    check: |v| match v.as_float() {
        Some(x) if x == 1.0 || x == -1.0 => Ok(()),
        _ => Err(format!("must be 1 or -1, got {v}")),
    },
    describe: "1 or -1",
};

const REQUIRED_PATH: Accepts = Accepts::Rule {
    check: |v| match v.as_str() {
        Some(p) if !p.is_empty() => Ok(()),
        _ => Err("is required: the path of a HairStep-format .onnx strand-map model".into()),
    },
    describe: "required",
};

type Plan = Arc<TypedRunnableModel>;

/// A loaded model and its optimised plans by input size.
pub struct OnnxExtractor {
    options: OnnxOptions,
    path: PathBuf,
    model: InferenceModel,
    plans: HashMap<(usize, usize), Plan>,
}

impl std::fmt::Debug for OnnxExtractor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxExtractor")
            .field("path", &self.path)
            .field("options", &self.options)
            .finish()
    }
}

fn shape_error(path: &Path, what: String) -> StageError {
    StageError::input(format!(
        "orientation `onnx`: model {} {what}; a HairStep-format model takes 1x3xHxW and \
         returns 1x2xHxW",
        path.display()
    ))
}

impl OnnxExtractor {
    /// Loads the model; a relative path resolves against `base_dir`. Checks its declared input
    /// shape, and builds the plan for a fixed input size at once, so a bad model fails here.
    pub fn new(options: OnnxOptions, base_dir: &Path) -> Result<Self, StageError> {
        hairloop_api::Options::validate(&options)?;
        let path = base_dir.join(&options.model);
        if !path.is_file() {
            return Err(StageError::option(
                "model",
                format!("model file {} does not exist", path.display()),
            ));
        }
        let model = tract_onnx::onnx().model_for_path(&path).map_err(|e| {
            StageError::option(
                "model",
                format!("cannot load {} as an ONNX model: {e}", path.display()),
            )
        })?;
        if model.inputs.len() != 1 || model.outputs.len() != 1 {
            return Err(shape_error(
                &path,
                format!(
                    "has {} input(s) and {} output(s), not one of each",
                    model.inputs.len(),
                    model.outputs.len()
                ),
            ));
        }
        let declared = model
            .input_fact(0)
            .map_err(|e| StageError::runtime(format!("orientation `onnx`: {e}")))?;
        if let Some(rank) = declared.shape.rank().concretize() {
            if rank != 4 {
                return Err(shape_error(&path, format!("declares a rank-{rank} input")));
            }
        }
        let dim = |i: usize| {
            declared
                .shape
                .dim(i)
                .and_then(|d| d.concretize())
                .and_then(|d| d.as_i64())
        };
        for (axis, want) in [(0usize, 1i64), (1, 3)] {
            if let Some(got) = dim(axis) {
                if got != want {
                    return Err(shape_error(
                        &path,
                        format!("declares input axis {axis} = {got}, expected {want}"),
                    ));
                }
            }
        }
        let mut extractor = OnnxExtractor {
            options,
            path,
            model,
            plans: HashMap::new(),
        };
        if extractor.options.input_width > 0 {
            let size = (
                extractor.options.input_width,
                extractor.options.input_height,
            );
            extractor.plan(size)?;
        }
        Ok(extractor)
    }

    fn plan(&mut self, (w, h): (usize, usize)) -> Result<Plan, StageError> {
        if let Some(p) = self.plans.get(&(w, h)) {
            return Ok(Arc::clone(p));
        }
        let fact = f32::fact([1, 3, h, w]);
        let plan = self
            .model
            .clone()
            .with_input_fact(0, fact.into())
            .and_then(|m| m.into_optimized())
            .and_then(|m| m.into_runnable())
            .map_err(|e| {
                shape_error(
                    &self.path,
                    format!("cannot be prepared for a 1x3x{h}x{w} input ({e:#})"),
                )
            })?;
        self.plans.insert((w, h), Arc::clone(&plan));
        Ok(plan)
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
        let (mw, mh) = match (self.options.input_width, self.options.input_height) {
            (0, 0) => (w, h),
            size => size,
        };
        let plan = self.plan((mw, mh))?;
        let input = self.input_tensor(rgb, mask, mw, mh);
        let outputs = plan.run(tvec!(input.into())).map_err(|e| {
            StageError::runtime(format!(
                "orientation `onnx`: running {} failed: {e:#}",
                self.path.display()
            ))
        })?;
        let out = outputs[0]
            .to_plain_array_view::<f32>()
            .map_err(|e| shape_error(&self.path, format!("returned a non-f32 output ({e})")))?;
        if out.shape() != [1, 2, mh, mw] {
            return Err(shape_error(
                &self.path,
                format!("returned shape {:?} for a 1x3x{mh}x{mw} input", out.shape()),
            ));
        }
        if out.iter().any(|v| !v.is_finite()) {
            return Err(StageError::input(format!(
                "orientation `onnx`: model {} returned NaN or infinite values",
                self.path.display()
            )));
        }
        let xc = self.options.x_channel;
        let decode = |c: usize, sign: f32| {
            Grid::from_fn(mw, mh, |x, y| sign * (2.0 * out[[0, c, y, x]] - 1.0))
        };
        let dx = decode(xc, self.options.x_sign);
        let dy = decode(1 - xc, self.options.y_sign);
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

    /// 1×3×mh×mw tensor: RGB/255 × mask, normalised, resized with pixel-centre bilinear.
    fn input_tensor(&self, rgb: &RgbImage, mask: &Mask, mw: usize, mh: usize) -> Tensor {
        let (w, h) = (rgb.width(), rgb.height());
        let masked = Grid::from_fn(
            w,
            h,
            |x, y| {
                if mask[(x, y)] {
                    rgb[(x, y)]
                } else {
                    [0, 0, 0]
                }
            },
        );
        let (sx, sy) = (w as f64 / mw as f64, h as f64 / mh as f64);
        let mut data = vec![0.0f32; 3 * mw * mh];
        for y in 0..mh {
            for x in 0..mw {
                let p = if (mw, mh) == (w, h) {
                    masked[(x, y)]
                } else {
                    let u = ((x as f64 + 0.5) * sx - 0.5).clamp(0.0, (w - 1) as f64);
                    let v = ((y as f64 + 0.5) * sy - 0.5).clamp(0.0, (h - 1) as f64);
                    masked.bilinear_rgb(u, v).unwrap_or([0, 0, 0])
                };
                for c in 0..3 {
                    data[(c * mh + y) * mw + x] =
                        (p[c] as f32 / 255.0 - self.options.mean[c]) / self.options.std[c];
                }
            }
        }
        tract_ndarray::Array4::from_shape_vec((1, 3, mh, mw), data)
            .expect("buffer length matches the shape")
            .into()
    }
}

impl OrientationExtractor for OnnxExtractor {
    fn extract(&mut self, rgb: &RgbImage, mask: &Mask) -> Result<OrientationField, StageError> {
        self.field(rgb, mask)
    }
}

/// The plugins of this crate: orientation extractor `onnx`.
pub fn plugins() -> Vec<Plugin> {
    vec![Plugin::new(
        PluginInfo::new(
            "onnx",
            StageKind::Orientation,
            "HairStep-format ONNX strand-map model (tract): directed field in [0, 2π)",
            env!("CARGO_PKG_VERSION"),
        ),
        Factory::Orientation,
        |o: OnnxOptions, ctx: &StageContext| {
            Ok(Box::new(OnnxExtractor::new(o, &ctx.base_dir)?) as Box<dyn OrientationExtractor>)
        },
    )]
}
