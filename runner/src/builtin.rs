//! The implementations that ship with hairloop, one crate each under `plugins/`. The OpenCV
//! stages are declared here and built from their library (`dynamic::deferred`).

use hairloop_api::Plugin;

pub fn plugins() -> Vec<Plugin> {
    [
        hairloop_sim::plugins(),
        hairloop_camera::plugins(),
        hairloop_segment::plugins(),
        hairloop_align::plugins(),
        crate::dynamic::deferred(
            hairloop_opencv_options::declarations(),
            crate::dynamic::OPENCV_LIBRARY,
        ),
        hairloop_gabor::plugins(),
        hairloop_onnx::plugins(),
        hairloop_root_centric::plugins(),
        hairloop_random::plugins(),
        hairloop_predictive::plugins(),
        hairloop_dry_run::plugins(),
        hairloop_mycobot::plugins(),
    ]
    .into_iter()
    .flatten()
    .collect()
}
