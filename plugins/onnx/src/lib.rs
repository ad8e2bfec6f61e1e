//! The ONNX stages, run with tract (orientation `onnx` also with ONNX Runtime, its library
//! loaded at run time: `onnxruntime.rs`): orientation extractor `onnx` (HairStep's strand-map
//! format), segmenter `onnx` (a hair or face-parsing network's per-class scores) and aligner
//! `onnx-landmarks` (a landmark network's points, fitted by a similarity). Each module states
//! its model contract; `network.rs` is what they share.

mod landmarks;
mod network;
mod onnxruntime;
mod orientation;
mod segment;

pub use landmarks::{OnnxLandmarkOptions, OnnxLandmarks};
pub use orientation::{crop_window, OnnxExtractor, OnnxOptions};
pub use segment::{OnnxSegmenter, OnnxSegmenterOptions};

use hairloop_api::{
    Aligner, Factory, OrientationExtractor, Plugin, PluginInfo, Segmenter, StageContext, StageKind,
};

/// The plugins of this crate: orientation `onnx`, segmenter `onnx`, aligner `onnx-landmarks`.
pub fn plugins() -> Vec<Plugin> {
    let version = env!("CARGO_PKG_VERSION");
    vec![
        Plugin::new(
            PluginInfo::new(
                "onnx",
                StageKind::Orientation,
                "HairStep-format ONNX strand-map model (tract, or ONNX Runtime): directed field in [0, 2π)",
                version,
            ),
            Factory::Orientation,
            |o: OnnxOptions, ctx: &StageContext| {
                Ok(Box::new(OnnxExtractor::new(o, &ctx.base_dir)?)
                    as Box<dyn OrientationExtractor>)
            },
        ),
        Plugin::new(
            PluginInfo::new(
                "onnx",
                StageKind::Segmenter,
                "a hair or face-parsing ONNX network (tract): the hair class's score, thresholded",
                version,
            ),
            Factory::Segmenter,
            |o: OnnxSegmenterOptions, ctx: &StageContext| {
                Ok(Box::new(OnnxSegmenter::new(o, &ctx.base_dir)?) as Box<dyn Segmenter>)
            },
        ),
        Plugin::new(
            PluginInfo::new(
                "onnx-landmarks",
                StageKind::Aligner,
                "face landmarks from an ONNX landmark network (tract), fitted by a similarity",
                version,
            ),
            Factory::Aligner,
            |o: OnnxLandmarkOptions, ctx: &StageContext| {
                Ok(Box::new(OnnxLandmarks::new(o, &ctx.base_dir)?) as Box<dyn Aligner>)
            },
        ),
    ]
}
