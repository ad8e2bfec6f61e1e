//! An example plugin library (see PLUGINS.md): orientation extractor `structure-tensor` and
//! strand selector `largest-first`. Both are ordinary trait implementations registered by
//! [`plugins`], exactly as a built-in crate does; the last line exports them through the C
//! ABI, so the `cdylib` this crate builds can be named in an experiment's `[plugins] paths`.

pub mod largest_first;
pub mod structure_tensor;

/// Everything this library provides.
pub fn plugins() -> Vec<hairloop_api::Plugin> {
    vec![structure_tensor::plugin(), largest_first::plugin()]
}

hairloop_api::export_plugins!(plugins);
