//! hairloop: the experiment runner and pipeline of the front-hair styling robot.
//!
//! The CLI (`main.rs`) is a thin layer over these operations; see ARCHITECTURE.md.

pub mod builtin;
pub mod calibrate;
pub mod config;
pub mod dynamic;
mod failure;
pub mod image_io;
pub mod photo;
pub mod pipeline;
pub mod record;
pub mod registry;
pub mod render;
pub mod report;
pub mod run;
pub mod signals;
pub mod stats;
pub mod supervise;
pub mod sweep;
pub mod trial;

pub use failure::Failure;
