//! What the three `onnx` stages share: a model loaded with tract (which also checks its input
//! to be 1×3×H×W), run by tract (one optimised plan kept per input size) or by ONNX Runtime
//! (`onnxruntime.rs`), an image turned into the input tensor, and the output checked for NaN.

use crate::onnxruntime::OrtSession;
use hairloop_api::{Grid, Mask, RgbImage, StageError};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use tract_linalg::multithread::Executor;
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;

type Plan = Arc<TypedRunnableModel>;

/// The runtime that runs a model.
#[derive(Clone, Debug, PartialEq)]
pub enum Engine {
    /// tract, built in; `threads` for its matrix products
    Tract { threads: usize },
    /// ONNX Runtime's CPU session, its library loaded from this path; `threads` intra-op
    OnnxRuntime { library: PathBuf, threads: usize },
}

/// A loaded model and what runs it. `stage` names it in errors (e.g. "orientation `onnx`"),
/// `contract` says what it must take and return.
pub struct Network {
    pub path: PathBuf,
    stage: &'static str,
    contract: &'static str,
    /// tract's parse of the model: its checks, and tract's plans, are made from it
    model: InferenceModel,
    runner: Runner,
}

/// Which engine runs the model, with its state.
enum Runner {
    /// optimised plans by input size (width, height); `threads` for the matrix products
    Tract {
        plans: HashMap<(usize, usize), Plan>,
        threads: usize,
    },
    OnnxRuntime(OrtSession),
}

impl std::fmt::Debug for Network {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Network").field("path", &self.path).finish()
    }
}

impl Network {
    /// [`Network::load`] for tract, the engine of the stages without an `engine` option.
    pub fn load_tract(
        stage: &'static str,
        contract: &'static str,
        model: &Path,
        base_dir: &Path,
        threads: usize,
    ) -> Result<Network, StageError> {
        Network::load(stage, contract, model, base_dir, &Engine::Tract { threads })
    }

    /// Loads `model` (relative: from `base_dir`) for `engine`; checks one input and one output
    /// and the input's declared rank, batch and channels.
    pub fn load(
        stage: &'static str,
        contract: &'static str,
        model: &Path,
        base_dir: &Path,
        engine: &Engine,
    ) -> Result<Network, StageError> {
        let path = base_dir.join(model);
        if !path.is_file() {
            return Err(StageError::option(
                "model",
                format!("model file {} does not exist", path.display()),
            ));
        }
        let loaded = tract_onnx::onnx().model_for_path(&path).map_err(|e| {
            StageError::option(
                "model",
                format!("cannot load {} as an ONNX model: {e}", path.display()),
            )
        })?;
        // checked with tract's parse first; the engine's runner is set after the checks
        let mut net = Network {
            path,
            stage,
            contract,
            model: loaded,
            runner: Runner::Tract {
                plans: HashMap::new(),
                threads: 1,
            },
        };
        if net.model.inputs.len() != 1 || net.model.outputs.len() != 1 {
            let (i, o) = (net.model.inputs.len(), net.model.outputs.len());
            return Err(net.shape_error(format!(
                "has {i} input(s) and {o} output(s), not one of each"
            )));
        }
        if let Some(rank) = net.declared_rank() {
            if rank != 4 {
                return Err(net.shape_error(format!("declares a rank-{rank} input")));
            }
        }
        for (axis, want) in [(0usize, 1i64), (1, 3)] {
            if let Some(got) = net.declared_dim(axis) {
                if got != want {
                    return Err(net.shape_error(format!(
                        "declares input axis {axis} = {got}, expected {want}"
                    )));
                }
            }
        }
        net.runner = match engine {
            Engine::Tract { threads } => Runner::Tract {
                plans: HashMap::new(),
                threads: *threads,
            },
            Engine::OnnxRuntime { library, threads } => {
                Runner::OnnxRuntime(OrtSession::load(&net.path, library, *threads)?)
            }
        };
        Ok(net)
    }

    fn declared_rank(&self) -> Option<usize> {
        self.model
            .input_fact(0)
            .ok()?
            .shape
            .rank()
            .concretize()
            .map(|r| r as usize)
    }

    fn declared_dim(&self, axis: usize) -> Option<i64> {
        let fact = self.model.input_fact(0).ok()?;
        fact.shape.dim(axis)?.concretize()?.as_i64()
    }

    /// The input's declared (width, height), when both are fixed.
    pub fn declared_size(&self) -> Option<(usize, usize)> {
        Some((
            self.declared_dim(3)? as usize,
            self.declared_dim(2)? as usize,
        ))
    }

    pub fn shape_error(&self, what: String) -> StageError {
        StageError::input(format!(
            "{}: model {} {what}; {}",
            self.stage,
            self.path.display(),
            self.contract
        ))
    }

    /// Makes the model ready for a 1×3×h×w input, so a model that cannot take it fails early
    /// (tract: builds its plan; ONNX Runtime checked the model when it loaded it).
    pub fn prepare(&mut self, size: (usize, usize)) -> Result<(), StageError> {
        if let Runner::Tract { plans, .. } = &mut self.runner {
            let made = tract_plan(&self.model, plans, size);
            made.map_err(|e| self.shape_error(e))?;
        }
        Ok(())
    }

    /// Runs the model on `input` (1×3×h×w); the output as f32, every value finite.
    pub fn run(
        &mut self,
        input: Tensor,
        (w, h): (usize, usize),
    ) -> Result<tract_ndarray::ArrayD<f32>, StageError> {
        let (stage, path) = (self.stage, self.path.display().to_string());
        let failed =
            |e: String| StageError::runtime(format!("{stage}: running {path} failed: {e}"));
        let out = match &mut self.runner {
            Runner::OnnxRuntime(session) => {
                let view = input
                    .to_plain_array_view::<f32>()
                    .map_err(|e| failed(e.to_string()))?;
                let values = view
                    .as_slice()
                    .ok_or_else(|| failed("the input tensor is not contiguous".into()))?;
                let (dims, values) = session.run(values, [1, 3, h, w]).map_err(failed)?;
                tract_ndarray::ArrayD::from_shape_vec(dims, values)
                    .map_err(|e| failed(format!("its output does not match its shape ({e})")))?
            }
            Runner::Tract { plans, threads } => {
                let threads = *threads;
                let plan = tract_plan(&self.model, plans, (w, h));
                let plan = plan.map_err(|e| self.shape_error(e))?;
                let executor = executor(threads);
                let outputs = tract_linalg::multithread::multithread_tract_scope(executor, || {
                    plan.run(tvec!(input.into()))
                })
                .map_err(|e| failed(format!("{e:#}")))?;
                outputs[0]
                    .to_plain_array_view::<f32>()
                    .map_err(|e| self.shape_error(format!("returned a non-f32 output ({e})")))?
                    .to_owned()
            }
        };
        if out.iter().any(|v| !v.is_finite()) {
            return Err(StageError::input(format!(
                "{}: model {} returned NaN or infinite values",
                self.stage,
                self.path.display()
            )));
        }
        Ok(out)
    }
}

/// tract's plan of `model` for a 1×3×h×w input, made on first use and kept in `plans` (for
/// strand_net at 512² making one takes 25–40 ms, once per trial and input size: with
/// `crop_margin` once per window size a trial meets); the error says why the model cannot take
/// that input.
fn tract_plan(
    model: &InferenceModel,
    plans: &mut HashMap<(usize, usize), Plan>,
    (w, h): (usize, usize),
) -> Result<Plan, String> {
    if let Some(p) = plans.get(&(w, h)) {
        return Ok(Arc::clone(p));
    }
    let plan = model
        .clone()
        .with_input_fact(0, f32::fact([1, 3, h, w]).into())
        .and_then(|m| m.into_optimized())
        .and_then(|m| m.into_runnable())
        .map_err(|e| format!("cannot be prepared for a 1x3x{h}x{w} input ({e:#})"))?;
    plans.insert((w, h), Arc::clone(&plan));
    Ok(plan)
}

/// One rayon pool per thread count, shared by every network of the process (trials running at
/// once share it too, rather than each starting its own).
fn executor(threads: usize) -> Executor {
    static POOLS: Mutex<Vec<(usize, Executor)>> = Mutex::new(Vec::new());
    let n = hairloop_api::parallel::threads(threads);
    if n <= 1 {
        return Executor::SingleThread;
    }
    let mut pools = POOLS.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((_, e)) = pools.iter().find(|(k, _)| *k == n) {
        return e.clone();
    }
    let e = Executor::multithread_with_name(n, "hairloop-onnx");
    pools.push((n, e.clone()));
    e
}

/// Per-channel normalisation `(x − mean) / std` of RGB in [0, 1].
#[derive(Clone, Copy, Debug)]
pub struct Normalise {
    pub mean: [f32; 3],
    pub std: [f32; 3],
}

/// 1×3×mh×mw tensor of `rgb` (× `mask` where given), RGB/255 normalised, resized with
/// pixel-centre bilinear sampling.
pub fn image_tensor(
    rgb: &RgbImage,
    mask: Option<&Mask>,
    mw: usize,
    mh: usize,
    n: Normalise,
) -> Tensor {
    let (w, h) = (rgb.width(), rgb.height());
    let masked = match mask {
        Some(mask) => Grid::from_fn(
            w,
            h,
            |x, y| if mask[(x, y)] { rgb[(x, y)] } else { [0, 0, 0] },
        ),
        None => rgb.clone(),
    };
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
                data[(c * mh + y) * mw + x] = (p[c] as f32 / 255.0 - n.mean[c]) / n.std[c];
            }
        }
    }
    tract_ndarray::Array4::from_shape_vec((1, 3, mh, mw), data)
        .expect("buffer length matches the shape")
        .into()
}

/// A grid of `mw × mh` (the model's) sampled at the pixel centres of a `w × h` image.
pub fn resample(grid: &Grid<f32>, w: usize, h: usize) -> Grid<f32> {
    let (mw, mh) = (grid.width(), grid.height());
    let (sx, sy) = (mw as f64 / w as f64, mh as f64 / h as f64);
    Grid::from_fn(w, h, |x, y| {
        let u = ((x as f64 + 0.5) * sx - 0.5).clamp(0.0, (mw - 1) as f64);
        let v = ((y as f64 + 0.5) * sy - 0.5).clamp(0.0, (mh - 1) as f64);
        grid.bilinear(u, v).unwrap_or(0.0)
    })
}
