//! What the OpenCV stages (`hairloop-opencv`) are, without OpenCV: their names, descriptions
//! and options, checked. The runner registers them from [`declarations`] and builds them from
//! `hairloop-opencv`'s shared library when one is first built, so that a command that needs
//! none of them does not load OpenCV's libraries (about 11 ms at every start).

use hairloop_api::options::{above, not_above, odd, within};
use hairloop_api::{
    Aligner, Factory, Plugin, PluginInfo, Segmenter, StageContext, StageError, StageKind,
};
use std::path::{Path, PathBuf};

/// Where Debian's `opencv-data` puts the cascades.
pub const DEBIAN_CASCADES: &str = "/usr/share/opencv4/haarcascades";

hairloop_api::options! {
    /// Options of aligner `haar`.
    pub struct HaarOptions {
        /// face cascade XML (relative paths: from the experiment file's folder)
        face_cascade: PathBuf = Path::new(DEBIAN_CASCADES).join("haarcascade_frontalface_default.xml");
        /// eye cascade XML
        eye_cascade: PathBuf = Path::new(DEBIAN_CASCADES).join("haarcascade_eye.xml");
        /// detector pyramid step
        scale_factor: f64 = 1.1, above(1.0, 2.0);
        /// neighbouring detections a face needs
        face_min_neighbors: i32 = 5, within(0.0, 50.0);
        /// neighbouring detections an eye needs
        eye_min_neighbors: i32 = 3, within(0.0, 50.0);
        /// smallest face, as a fraction of the image's shorter side
        min_face_fraction: f64 = 0.15, above(0.0, 1.0);
    }
}

hairloop_api::options! {
    /// Options of segmenter `face-grabcut`.
    pub struct FaceGrabCutOptions {
        /// face cascade XML (relative paths: from the experiment file's folder)
        face_cascade: PathBuf = Path::new(DEBIAN_CASCADES).join("haarcascade_frontalface_default.xml");
        /// detector pyramid step
        scale_factor: f64 = 1.1, within(1.01, 2.0);
        /// neighbouring detections a face needs
        face_min_neighbors: i32 = 5, within(0.0, 50.0);
        /// smallest face, as a fraction of the image's shorter side
        min_face_fraction: f64 = 0.15, within(0.01, 1.0);
        /// how far above the face box's top hair may reach, in face heights
        above: f64 = 0.8, within(0.1, 3.0);
        /// how far beside the face box hair may reach, in face widths
        beside: f64 = 0.45, within(0.0, 2.0);
        /// how far below the face box's bottom hair may reach, in face heights
        below: f64 = 0.2, within(0.0, 3.0);
        /// GrabCut iterations
        iterations: usize = 5, within(1.0, 50.0);
        /// square closing of the result, px (fills gaps between strands); 1 = none
        close: usize = 5, odd(1, 63);
    }
}

hairloop_api::options! {
    /// Options of segmenter `color`. Defaults pick dark hair (value ≤ 0.35, any hue).
    pub struct ColorOptions {
        /// lowest hue, degrees
        hue_min: f64 = 0.0, within(0.0, 360.0);
        /// highest hue, degrees; hue_min > hue_max wraps through red (0)
        hue_max: f64 = 360.0, within(0.0, 360.0);
        /// lowest HSV saturation
        sat_min: f64 = 0.0, within(0.0, 1.0);
        /// highest HSV saturation
        sat_max: f64 = 1.0, within(0.0, 1.0);
        /// lowest HSV value
        val_min: f64 = 0.0, within(0.0, 1.0);
        /// highest HSV value (hair is usually the dark part of a photo)
        val_max: f64 = 0.35, within(0.0, 1.0);
        /// square opening size in px (removes specks); 0 or 1 = none
        open: usize = 3, within(0.0, 101.0);
        /// square closing size in px (fills gaps between strands); 0 or 1 = none
        close: usize = 7, within(0.0, 101.0);
        /// keep only the largest 8-connected region
        keep_largest: bool = true;
        /// OpenCV GrabCut refinement iterations seeded by the threshold mask; 0 = off
        grabcut_iterations: usize = 0, within(0.0, 50.0);
    }
    check_together = |o: &ColorOptions| o.check_together_rules();
}

impl ColorOptions {
    fn check_together_rules(&self) -> Result<(), StageError> {
        not_above("sat_min", self.sat_min, "sat_max", self.sat_max)?;
        not_above("val_min", self.val_min, "val_max", self.val_max)?;
        Ok(())
    }

    /// Whether `hue` (degrees) is in the range, which wraps through red when `hue_min >
    /// hue_max`.
    pub fn hue_in_range(&self, hue: f64) -> bool {
        if self.hue_min <= self.hue_max {
            (self.hue_min..=self.hue_max).contains(&hue)
        } else {
            // e.g. 330..30 wraps through red
            hue >= self.hue_min || hue <= self.hue_max
        }
    }
}

pub type Make<O, T> = fn(O, &StageContext) -> Result<Box<T>, StageError>;

/// The plugins, each built by its `make` (the real stage, or none: [`declarations`]).
pub fn listed(
    haar: Make<HaarOptions, dyn Aligner>,
    face_grabcut: Make<FaceGrabCutOptions, dyn Segmenter>,
    color: Make<ColorOptions, dyn Segmenter>,
) -> Vec<Plugin> {
    let version = env!("CARGO_PKG_VERSION");
    vec![
        Plugin::new(
            PluginInfo::new(
                "haar",
                StageKind::Aligner,
                "OpenCV Haar cascades for face and eyes; eye centres give the similarity",
                version,
            ),
            Factory::Aligner,
            haar,
        ),
        Plugin::new(
            PluginInfo::new(
                "face-grabcut",
                StageKind::Segmenter,
                "hair of a portrait without a model: GrabCut seeded from the Haar face box",
                version,
            ),
            Factory::Segmenter,
            face_grabcut,
        ),
        Plugin::new(
            PluginInfo::new(
                "color",
                StageKind::Segmenter,
                "HSV colour thresholds plus morphology, optional GrabCut refinement",
                version,
            ),
            Factory::Segmenter,
            color,
        ),
    ]
}

/// The plugins — names, descriptions, options and their checks — without their stages: what a
/// binary registers to build them from `hairloop-opencv`'s shared library, linking no OpenCV
/// (it replaces each factory with one that loads the library).
pub fn declarations() -> Vec<Plugin> {
    fn elsewhere<T: ?Sized>(what: &str) -> Result<Box<T>, StageError> {
        Err(StageError::runtime(format!(
            "{what} is built by the OpenCV plugin library, not by this declaration"
        )))
    }
    listed(
        |_, _| elsewhere("aligner `haar`"),
        |_, _| elsewhere("segmenter `face-grabcut`"),
        |_, _| elsewhere("segmenter `color`"),
    )
}
