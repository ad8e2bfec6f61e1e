//! The runner's integration tests, as one test binary: each module is one subject (its header
//! says which). One binary rather than one per file because each links the whole runner
//! (polars, OpenCV, tract), and those links were the slowest part of a CI run.

mod calibration;
mod cli;
mod config_errors;
#[allow(dead_code)] // the doubles carry more than today's tests use
mod doubles;
mod dynamic_plugins;
mod loop_doubles;
mod mycobot_loop;
mod perception_on_sim;
mod reference_docs;
mod report;
mod robot_emulated;
mod supervised;
mod sweep;
