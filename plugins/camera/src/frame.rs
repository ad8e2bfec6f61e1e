//! The RGB-D frame folder — what `hairloop sim render` writes, a capture command must write and
//! a recorded session holds, one folder per frame:
//!
//! - `rgb.png`: 8-bit colour (grey and alpha are accepted and dropped);
//! - `depth.png`: 16-bit grey, millimetres along the optical axis, 0 = no reading, the same
//!   size as `rgb.png` (registered to the colour camera);
//! - `intrinsics.json`: `{"fx", "fy", "cx", "cy", "width", "height"}` in pixels
//!   (`hairloop_api::Intrinsics`), of the colour image, no other keys (a `distortion` of
//!   zeros is accepted: the frames must be undistorted);
//! - `landmarks.json` (optional): named face points in pixels, `{"points": {"left_eye": [x, y],
//!   ...}}` (`hairloop_api::Landmarks`);
//! - `mask.png` (optional): the capture's own hair segmentation, 8-bit grey, non-zero = hair,
//!   the size of `rgb.png` (`Observation::supplied_mask`, for segmenter `supplied`; world `sim`
//!   writes its true hair mask here).
//!
//! Photos (a target, `hairloop orient`/`diff`) are read by [`load_photo`].

use hairloop_api::{Grid, Intrinsics, Landmarks, Observation, RgbImage, RootHint, StageError};
use std::path::{Path, PathBuf};

pub const RGB: &str = "rgb.png";
pub const DEPTH: &str = "depth.png";
pub const INTRINSICS: &str = "intrinsics.json";
pub const LANDMARKS: &str = "landmarks.json";
pub const MASK: &str = "mask.png";

fn bad(path: &Path, what: impl std::fmt::Display) -> StageError {
    StageError::input(format!("{}: {what}", path.display()))
}

/// The most pixels an image read here may have. A camera frame has about one million; past
/// this, the decoded image and the per-pixel work on it need gigabytes (a 400 MP grey PNG
/// passes the decoder's own memory limit, then needs more than 6 GB).
pub const MAX_PIXELS: u64 = 50_000_000;

/// Decodes any format `image` reads (PNG, JPEG), its size checked against [`MAX_PIXELS`]
/// from the header first; `what` names it in errors ("image", "mask").
fn decode(path: &Path, what: &str) -> Result<image::DynamicImage, StageError> {
    let cannot = |e: &dyn std::fmt::Display| bad(path, format!("cannot read {what}: {e}"));
    let open = || {
        image::ImageReader::open(path)
            .and_then(|r| r.with_guessed_format())
            .map_err(|e| cannot(&e))
    };
    let (w, h) = open()?.into_dimensions().map_err(|e| cannot(&e))?;
    let pixels = w as u64 * h as u64;
    if pixels > MAX_PIXELS {
        return Err(bad(
            path,
            format!(
                "the {what} is {w}×{h} pixels ({:.0} MP), past the {} MP hairloop reads (a \
                 camera frame is about 1 MP): scale it down",
                pixels as f64 / 1e6,
                MAX_PIXELS / 1_000_000
            ),
        ));
    }
    open()?.decode().map_err(|e| cannot(&e))
}

/// The frame folders of a recorded session: every sub-folder of `dir`, in name order.
pub fn session_frames(dir: &Path) -> std::io::Result<Vec<std::path::PathBuf>> {
    let mut frames: Vec<std::path::PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    frames.sort();
    Ok(frames)
}

/// A colour image of any format `image` reads (PNG, JPEG).
pub fn read_rgb(path: &Path) -> Result<RgbImage, StageError> {
    let img = decode(path, "image")?.into_rgb8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    Grid::from_vec(w, h, img.pixels().map(|p| p.0).collect())
        .ok_or_else(|| bad(path, "cannot read image: bad size"))
}

/// A 16-bit depth PNG in millimetres, as metres (0 = no reading).
pub fn read_depth_mm(path: &Path) -> Result<Grid<f32>, StageError> {
    let img = decode(path, "depth image")?;
    let image::DynamicImage::ImageLuma16(img) = img else {
        return Err(bad(
            path,
            format!(
                "depth must be a 16-bit grey PNG in millimetres; this one is {:?}",
                img.color()
            ),
        ));
    };
    let (w, h) = (img.width() as usize, img.height() as usize);
    let metres = img.pixels().map(|p| p.0[0] as f32 / 1000.0).collect();
    Grid::from_vec(w, h, metres).ok_or_else(|| bad(path, "cannot read depth image: bad size"))
}

/// A mask image: a pixel is inside where its value is not zero (any bit depth; colour masks
/// by their luma). The one reader of mask files, the CLI's `--mask` included.
pub fn read_mask(path: &Path) -> Result<hairloop_api::Mask, StageError> {
    let img = decode(path, "mask")?
        // 16 bits, so that a 16-bit mask's small values are not rounded to zero
        .into_luma16();
    let (w, h) = (img.width() as usize, img.height() as usize);
    Grid::from_vec(w, h, img.pixels().map(|p| p.0[0] > 0).collect())
        .ok_or_else(|| bad(path, "cannot read mask: bad size"))
}

/// [`read_mask`] of a frame's mask, which must be its colour image's size.
fn read_frame_mask(path: &Path, w: usize, h: usize) -> Result<hairloop_api::Mask, StageError> {
    let mask = read_mask(path)?;
    if (mask.width(), mask.height()) != (w, h) {
        return Err(bad(
            path,
            format!("is {}×{}, {RGB} is {w}×{h}", mask.width(), mask.height()),
        ));
    }
    Ok(mask)
}

/// A JSON file as `T`, errors naming the file.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, StageError> {
    let text = std::fs::read_to_string(path).map_err(|e| bad(path, format!("cannot read: {e}")))?;
    serde_json::from_str(&text).map_err(|e| bad(path, e))
}

/// The keys of `intrinsics.json`.
const INTRINSICS_KEYS: [&str; 6] = ["fx", "fy", "cx", "cy", "width", "height"];

/// An `intrinsics.json`. A key it does not know is refused, not
/// ignored: a misspelt key would otherwise be missing under its real name, and lens distortion
/// (what `hairloop calibrate camera` writes beside these keys) would be dropped silently while
/// every pose is deprojected through a pinhole. Zero distortion is accepted.
pub fn read_intrinsics(path: &Path) -> Result<Intrinsics, StageError> {
    let value: serde_json::Value = read_json(path)?;
    let Some(object) = value.as_object() else {
        return Err(bad(
            path,
            "must be a JSON object of fx, fy, cx, cy, width, height",
        ));
    };
    for (key, v) in object {
        if INTRINSICS_KEYS.contains(&key.as_str()) {
            continue;
        }
        let zeros = v
            .as_array()
            .is_some_and(|a| a.iter().all(|c| c.as_f64() == Some(0.0)));
        match key.as_str() {
            "distortion" if zeros => {}
            "distortion" => {
                return Err(bad(
                    path,
                    format!(
                        "has lens distortion {v}: frames must be undistorted (hairloop \
                         deprojects through a pinhole); undistort them and give the \
                         undistorted images' intrinsics"
                    ),
                ))
            }
            _ => {
                return Err(bad(
                    path,
                    format!(
                        "unknown key `{key}` (the keys are {})",
                        INTRINSICS_KEYS.join(", ")
                    ),
                ))
            }
        }
    }
    let mut pinhole = object.clone();
    pinhole.remove("distortion");
    serde_json::from_value(serde_json::Value::Object(pinhole)).map_err(|e| bad(path, e))
}

fn check_intrinsics(k: &Intrinsics, path: &Path, w: usize, h: usize) -> Result<(), StageError> {
    let positive = [k.fx, k.fy].iter().all(|v| v.is_finite() && *v > 0.0);
    if !positive || !k.cx.is_finite() || !k.cy.is_finite() {
        return Err(bad(path, "fx and fy must be positive, cx and cy finite"));
    }
    if (k.width, k.height) != (w, h) {
        return Err(bad(
            path,
            format!(
                "intrinsics are for {}×{} pixels, the image is {w}×{h}",
                k.width, k.height
            ),
        ));
    }
    // a principal point off the image is a mistyped calibration, and it moves every pose
    // deprojected through it
    if !(0.0..w as f64).contains(&k.cx) || !(0.0..h as f64).contains(&k.cy) {
        return Err(bad(
            path,
            format!(
                "the principal point (cx {}, cy {}) is outside the {w}×{h} image",
                k.cx, k.cy
            ),
        ));
    }
    Ok(())
}

fn read_landmarks(path: &Path) -> Result<Landmarks, StageError> {
    let lm: Landmarks = read_json(path)?;
    if let Some((name, _)) = lm
        .points
        .iter()
        .find(|(_, p)| !p.iter().all(|v| v.is_finite()))
    {
        return Err(bad(
            path,
            format!("landmark `{name}` is not a finite point"),
        ));
    }
    Ok(lm)
}

/// One frame folder (see the module's documentation).
pub fn read_frame(dir: &Path) -> Result<Observation, StageError> {
    if !dir.is_dir() {
        return Err(bad(dir, "is not a frame folder"));
    }
    let rgb = read_rgb(&dir.join(RGB))?;
    let (w, h) = (rgb.width(), rgb.height());
    let depth_path = dir.join(DEPTH);
    let depth = read_depth_mm(&depth_path)?;
    if (depth.width(), depth.height()) != (w, h) {
        return Err(bad(
            &depth_path,
            format!(
                "is {}×{}, {RGB} is {w}×{h}: depth must be registered to the colour image",
                depth.width(),
                depth.height()
            ),
        ));
    }
    let intrinsics_path = dir.join(INTRINSICS);
    let intrinsics = read_intrinsics(&intrinsics_path)?;
    check_intrinsics(&intrinsics, &intrinsics_path, w, h)?;
    let landmarks_path = dir.join(LANDMARKS);
    let landmarks = match landmarks_path.exists() {
        true => Some(read_landmarks(&landmarks_path)?),
        false => None,
    };
    let mask_path = dir.join(MASK);
    let supplied_mask = match mask_path.exists() {
        true => Some(read_frame_mask(&mask_path, w, h)?),
        false => None,
    };
    Ok(Observation {
        rgb,
        depth,
        intrinsics,
        landmarks,
        supplied_mask,

        ground_truth: None,
        root_hint: RootHint::Up,
    })
}

/// The landmarks file of a photo: `<stem>.landmarks.json`, else `landmarks.json`, beside it.
pub fn landmarks_file(photo: &Path) -> Option<PathBuf> {
    let dir = photo.parent().unwrap_or(Path::new("."));
    let stem = photo.file_stem()?.to_string_lossy().into_owned();
    [format!("{stem}.landmarks.json"), LANDMARKS.into()]
        .into_iter()
        .map(|n| dir.join(n))
        .find(|p| p.exists())
}

/// A photo as an observation: its pixels, landmarks from [`landmarks_file`] (or `landmarks`
/// when given), intrinsics from `intrinsics.json` beside it or a guess (focal length = the
/// larger side), no depth.
pub fn load_photo(path: &Path, landmarks: Option<&Path>) -> Result<Observation, StageError> {
    let rgb = read_rgb(path)?;
    let (w, h) = (rgb.width(), rgb.height());
    let landmarks = match landmarks
        .map(Path::to_path_buf)
        .or_else(|| landmarks_file(path))
    {
        Some(p) => Some(read_landmarks(&p)?),
        None => None,
    };
    let dir = path.parent().unwrap_or(Path::new("."));
    let intrinsics = match Some(dir.join(INTRINSICS)).filter(|p| p.exists()) {
        Some(p) => {
            let k = read_intrinsics(&p)?;
            check_intrinsics(&k, &p, w, h)?;
            k
        }
        None => {
            let f = w.max(h) as f64;
            Intrinsics {
                fx: f,
                fy: f,
                cx: (w as f64 - 1.0) / 2.0,
                cy: (h as f64 - 1.0) / 2.0,
                width: w,
                height: h,
            }
        }
    };
    Ok(Observation {
        depth: Grid::new(w, h, 0.0),
        rgb,
        intrinsics,
        landmarks,
        supplied_mask: None,
        ground_truth: None,
        root_hint: RootHint::Up,
    })
}
