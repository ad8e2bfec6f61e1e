//! ONNX Runtime as the engine of an `onnx` stage (`engine = "onnxruntime"`).
//!
//! Its C library is loaded when the stage is built (ort's `load-dynamic`), so hairloop builds
//! without it and nothing is fetched at build time; a user gets the library from PyPI
//! (`pip install onnxruntime`: the wheel carries `onnxruntime/capi/libonnxruntime.so.<version>`)
//! and names it with the stage's `onnxruntime_library` option or `ORT_DYLIB_PATH`. A process
//! loads one library: the first stage built decides which.

use hairloop_api::StageError;
use ort::environment::Environment;
use ort::session::Session;
use ort::value::TensorRef;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The variable naming the library when the option is empty (ort's own convention).
pub const LIBRARY_VARIABLE: &str = "ORT_DYLIB_PATH";

/// The library `option` names, else the one `ORT_DYLIB_PATH` names; a clear error when neither.
pub fn library_path(option: &Path) -> Result<PathBuf, StageError> {
    if !option.as_os_str().is_empty() {
        return Ok(option.to_path_buf());
    }
    match std::env::var_os(LIBRARY_VARIABLE) {
        Some(p) if !p.is_empty() => Ok(PathBuf::from(p)),
        _ => Err(StageError::option(
            "onnxruntime_library",
            format!(
                "engine \"onnxruntime\" needs ONNX Runtime's shared library: set \
                 onnxruntime_library (or {LIBRARY_VARIABLE}) to its path, e.g. after \
                 `pip install onnxruntime`, the libonnxruntime.so.* in the package's capi folder"
            ),
        )),
    }
}

/// One environment per process, made from the first library loaded.
fn environment(library: &Path) -> Result<Environment, StageError> {
    static LOADED: Mutex<Option<(PathBuf, Environment)>> = Mutex::new(None);
    let mut loaded = LOADED.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((path, env)) = loaded.as_ref() {
        if path != library {
            return Err(StageError::option(
                "onnxruntime_library",
                format!(
                    "{} cannot be loaded: this process already runs ONNX Runtime from {}",
                    library.display(),
                    path.display()
                ),
            ));
        }
        return Ok(env.clone());
    }
    if !library.is_file() {
        return Err(StageError::option(
            "onnxruntime_library",
            format!(
                "ONNX Runtime's library {} does not exist",
                library.display()
            ),
        ));
    }
    let env = ort::init_from(library)
        .map_err(|e| {
            StageError::option(
                "onnxruntime_library",
                format!("cannot load ONNX Runtime: {e}"),
            )
        })?
        .with_name("hairloop")
        .with_telemetry(false)
        .build()
        .map_err(|e| {
            StageError::option(
                "onnxruntime_library",
                format!("ONNX Runtime from {}: {e}", library.display()),
            )
        })?;
    *loaded = Some((library.to_path_buf(), env.clone()));
    Ok(env)
}

/// A model loaded into an ONNX Runtime CPU session.
pub struct OrtSession {
    session: Session,
}

impl OrtSession {
    /// Loads `model` with the library at `library`, `threads` intra-op threads (0 = every core).
    pub fn load(model: &Path, library: &Path, threads: usize) -> Result<OrtSession, StageError> {
        let env = environment(library)?;
        let threads = hairloop_api::parallel::threads(threads);
        let fail = |e: String| {
            StageError::option(
                "model",
                format!("ONNX Runtime cannot load {}: {e}", model.display()),
            )
        };
        let session = Session::builder(&env)
            .and_then(|b| b.with_intra_threads(threads).map_err(Into::into))
            .and_then(|b| b.with_inter_threads(1).map_err(Into::into))
            .map_err(|e| fail(e.to_string()))?
            .commit_from_file(model)
            .map_err(|e| fail(e.to_string()))?;
        Ok(OrtSession { session })
    }

    /// Runs the model on one f32 input of `shape`; the first output's shape and values.
    pub fn run(
        &mut self,
        input: &[f32],
        shape: [usize; 4],
    ) -> Result<(Vec<usize>, Vec<f32>), String> {
        let tensor = TensorRef::from_array_view((shape, input)).map_err(|e| e.to_string())?;
        let outputs = self
            .session
            .run(ort::inputs![tensor])
            .map_err(|e| e.to_string())?;
        let (dims, values) = outputs[0]
            .try_extract_tensor::<f32>()
            .map_err(|e| format!("its output is not an f32 tensor ({e})"))?;
        let dims = dims.iter().map(|&d| d.max(0) as usize).collect();
        Ok((dims, values.to_vec()))
    }
}
