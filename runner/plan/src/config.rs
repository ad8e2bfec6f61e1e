//! The experiment file's `[planning]` table, declared once (defaults, ranges, docs).

use hairloop_api::options::{above, group, within};
use hairloop_api::TraceParams;

hairloop_api::options! {
    /// The experiment file's `[planning]` table.
    pub struct PlanningConfig {
        /// significant difference above this, radians (π/6)
        threshold: f64 = std::f64::consts::FRAC_PI_6, above(0.0, std::f64::consts::PI);
        /// smallest significant region kept, pixels (8-connected)
        min_region_area: usize = 50, within(1.0, 10_000_000.0);
        /// most regions considered per iteration, largest summed difference first
        max_regions: usize = 8, within(1.0, 1000.0);
        /// current strands traced per region (the strongest difference pixel, then random ones)
        seeds_per_region: usize = 4, within(1.0, 1000.0);
        /// strokes planned per iteration
        strokes_per_iteration: usize = 1, within(1.0, 100.0);
        /// selections beyond strokes_per_iteration, tried in order when a stroke is dropped (e.g. its root lies in the face keep-out zone)
        spare_selections: usize = 8, within(0.0, 100.0);
        /// stroke starts this far before the root, against the strand (eq. 6), pixels
        comb_length_px: f64 = 20.0, within(0.0, 1000.0);
        /// degree of the least-squares Bezier smoothing (eq. 7)
        bezier_degree: usize = 5, within(1.0, 15.0);
        /// spacing of the stroke's points, pixels
        stroke_spacing_px: f64 = 2.0, within(0.1, 100.0);
        /// strokes shorter than this (after any keep-out cut) are dropped, pixels
        min_stroke_length_px: f64 = 10.0, within(0.0, 10_000.0);
        /// Gaussian sigma, px, of the averaging of both fields strands are traced on (0 = none; the difference map and the score are unaffected)
        trace_smoothing: f64 = 0.0, within(0.0, 50.0);
        /// strand tracing
        trace: TraceParams = TraceParams::default(), group::<TraceParams>();
    }
}
