//! People's own photos: `hairloop orient` and `hairloop diff`, through the same stages and
//! pipeline code as a run.

use crate::config::{Override, Seg};
use crate::image_io;
use crate::record::folder::same_file;
use crate::registry::Registry;
use crate::render;
use hairloop_api::{
    Mask, Observation, OrientationExtractor, OrientationField, Segmenter, StageContext, StageError,
};
use hairloop_perceive::{perceive, PerceptionStages, Target};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A photo as an observation (world `camera`'s reading of a photo: landmarks from
/// `<stem>.landmarks.json` or a `landmarks.json` beside it, intrinsics from `intrinsics.json`
/// beside it or a guess, no depth).
pub fn load_photo(path: &Path) -> Result<Observation, String> {
    hairloop_camera::frame::load_photo(path, None).map_err(|e| e.to_string())
}

/// Whether a photo has a landmarks file beside it (see [`load_photo`]).
pub fn has_landmarks(photo: &Path) -> bool {
    hairloop_camera::frame::landmarks_file(photo).is_some()
}

/// Stage options from `--set STAGE.KEY=VALUE` (STAGE: segmenter, aligner, orientation).
pub fn stage_options(sets: &[Override]) -> Result<BTreeMap<String, toml::Table>, String> {
    let mut out: BTreeMap<String, toml::Table> = BTreeMap::new();
    for o in sets {
        let (stage, key) = match o.key.0.as_slice() {
            [Seg::Key(stage), Seg::Key(key)]
                if ["segmenter", "aligner", "orientation"].contains(&stage.as_str()) =>
            {
                (stage, key)
            }
            _ => {
                return Err(format!(
                    "`--set {}`: expected segmenter.KEY, aligner.KEY or orientation.KEY",
                    o.text
                ))
            }
        };
        let value = o.toml_value()?;
        out.entry(stage.clone())
            .or_default()
            .insert(key.clone(), value);
    }
    Ok(out)
}

/// The stages for a photo command.
pub struct PhotoStages<'a> {
    pub registry: &'a Registry,
    pub segmenter: &'a str,
    pub aligner: &'a str,
    pub orientation: &'a str,
    pub options: BTreeMap<String, toml::Table>,
}

impl PhotoStages<'_> {
    /// The stage names exist and their options are valid (nothing is built).
    pub fn check(&self) -> Result<(), String> {
        use hairloop_api::StageKind;
        for (kind, name) in [
            (StageKind::Segmenter, self.segmenter),
            (StageKind::Aligner, self.aligner),
            (StageKind::Orientation, self.orientation),
        ] {
            let plugin = self
                .registry
                .find(kind, name)
                .map_err(|e| format!("--{kind}: {e}"))?;
            let options = self.options.get(kind.name()).cloned().unwrap_or_default();
            (plugin.validate)(&options).map_err(|e| match e {
                StageError::Options { key, message } => format!("`--set {kind}.{key}`: {message}"),
                other => format!("{kind} `{name}`: {other}"),
            })?;
        }
        Ok(())
    }

    /// The three stages, as `perceive` takes them, with `segmenter` for the current image (a
    /// mask file's or the named segmenter).
    fn build(&self, segmenter: Box<dyn Segmenter>) -> Result<PerceptionStages, String> {
        Ok(PerceptionStages {
            segmenter,
            aligner: self
                .registry
                .aligner(self.aligner, &self.options_of("aligner"), &Self::context())
                .map_err(|e| Self::named("aligner", e))?,
            orientation: self.orientation()?,
        })
    }

    // One stage at a time, so a command builds only what it uses (a segmenter's or an
    // aligner's cascades or model are not loaded when a mask file replaces them).
    fn segmenter(&self) -> Result<Box<dyn Segmenter>, String> {
        self.registry
            .segmenter(
                self.segmenter,
                &self.options_of("segmenter"),
                &Self::context(),
            )
            .map_err(|e| Self::named("segmenter", e))
    }

    /// A mask file's segmenter when `mask` names one, else the named segmenter.
    fn segmenter_or_file(&self, mask: Option<&Path>) -> Result<Box<dyn Segmenter>, String> {
        match mask {
            Some(m) => Ok(Box::new(FileMask(image_io::read_mask(m)?, m.to_path_buf()))),
            None => self.segmenter(),
        }
    }

    fn orientation(&self) -> Result<Box<dyn OrientationExtractor>, String> {
        self.registry
            .orientation(
                self.orientation,
                &self.options_of("orientation"),
                &Self::context(),
            )
            .map_err(|e| Self::named("orientation", e))
    }

    fn context() -> StageContext {
        StageContext::detached(0)
    }

    fn options_of(&self, stage: &str) -> toml::Table {
        self.options.get(stage).cloned().unwrap_or_default()
    }

    fn named(stage: &str, e: StageError) -> String {
        match e {
            StageError::Options { key, message } => format!("`--set {stage}.{key}`: {message}"),
            other => format!("{stage}: {other}"),
        }
    }
}

/// A segmenter that returns a mask read from a file (for `--mask`), and the file.
struct FileMask(Mask, PathBuf);
impl Segmenter for FileMask {
    fn segment(&mut self, o: &Observation) -> Result<Mask, StageError> {
        if self.0.same_size(&o.rgb) {
            Ok(self.0.clone())
        } else {
            Err(StageError::input(format!(
                "{}: the mask is {}×{} but the image is {}×{}",
                self.1.display(),
                self.0.width(),
                self.0.height(),
                o.rgb.width(),
                o.rgb.height()
            )))
        }
    }
}

/// `hairloop orient`: the orientation picture at `out` and the raw field (angle, confidence
/// as float32, H×W×2) as `<out>.npy`. Returns the files written.
pub fn orient(
    image: &Path,
    mask: Option<&Path>,
    stages: &PhotoStages<'_>,
    erosion: usize,
    out: &Path,
) -> Result<Vec<PathBuf>, String> {
    let raw = out.with_extension("npy");
    let obs = load_photo(image)?;
    let hair = stages.segmenter_or_file(mask)?.segment(&obs).map_err(|e| {
        // a mask file's error names the file, a built-in segmenter's names itself
        let e = e.to_string();
        if mask.is_some() || e.starts_with("segmenter") {
            e
        } else {
            format!("segmenter: {e}")
        }
    })?;
    let mask = hair.erode(erosion);
    if mask.count() == 0 {
        // a field of zeros would be written as if it were one
        return Err(format!(
            "the hair mask has 0 px after the {erosion}×{erosion} erosion ({} before): no hair \
             to orient",
            hair.count()
        ));
    }
    let field = stages
        .orientation()?
        .extract(&obs.rgb, &mask)
        .map_err(|e| format!("orientation: {e}"))?;
    // the two files at once: each is a few milliseconds of a command that takes tens
    let (picture, numbers) = std::thread::scope(|s| {
        let numbers = s.spawn(|| write_npy_field(&raw, &field));
        let picture = image_io::write_rgb(out, &render::orientation_picture(&field));
        (picture, numbers.join())
    });
    let numbers = numbers.unwrap_or_else(|panic| std::panic::resume_unwind(panic));
    match (picture, numbers) {
        (Ok(()), Ok(())) => Ok(vec![out.to_path_buf(), raw]),
        (picture, numbers) => {
            // both files or neither
            if picture.is_ok() {
                let _ = std::fs::remove_file(out);
            }
            if numbers.is_ok() {
                let _ = std::fs::remove_file(&raw);
            }
            Err(picture.and(numbers).unwrap_err())
        }
    }
}

/// Checks a photo command's `--out` before any work: a picture format the extension names,
/// and none of the command's `inputs` (it would be overwritten). `orient` checks its `.npy`
/// beside the picture too.
pub fn check_out(out: &Path, inputs: &[&Path], npy_beside: bool) -> Result<(), String> {
    let extension = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !matches!(extension.as_deref(), Some("png" | "jpg" | "jpeg")) {
        return Err(format!(
            "--out {}: the picture is written as PNG or JPEG, as its extension says (.png, .jpg)",
            out.display()
        ));
    }
    let raw = out.with_extension("npy");
    let outputs: &[&Path] = if npy_beside { &[out, &raw] } else { &[out] };
    for output in outputs {
        if let Some(input) = inputs.iter().find(|i| same_file(output, i)) {
            return Err(format!(
                "--out {}: {} is an input of this command ({}) and would be overwritten",
                out.display(),
                output.display(),
                input.display()
            ));
        }
    }
    Ok(())
}

/// `hairloop diff`: aligns the target photo to the current one, compares their orientation
/// maps, writes the scored heat-map to `out` and returns the score (radians).
pub fn diff(
    current: &Path,
    target: &Path,
    masks: (Option<&Path>, Option<&Path>),
    stages: &PhotoStages<'_>,
    cfg: &hairloop_perceive::PerceptionConfig,
    out: &Path,
) -> Result<f64, String> {
    let cur = load_photo(current)?;
    let tgt = load_photo(target)?;
    let mut built = stages.build(stages.segmenter_or_file(masks.0)?)?;
    let mut target_segmenter = stages.segmenter_or_file(masks.1)?;
    let mut target = Target::new(tgt, target_segmenter.as_mut())
        .map_err(|e| format!("segmenter (target): {e}"))?;
    let seen = perceive(&cur, &mut target, &mut built, cfg).map_err(|e| e.to_string())?;
    image_io::write_rgb(out, &render::scored_heatmap(&cur.rgb, &seen.difference))?;
    Ok(seen.difference.score)
}

/// Writes a field as a NumPy `.npy` file: float32, shape (height, width, 2) = (angle, confidence).
pub fn write_npy_field(path: &Path, field: &OrientationField) -> Result<(), String> {
    let (w, h) = (field.width(), field.height());
    let mut header =
        format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({h}, {w}, 2), }}");
    // magic (6) + version (2) + length (2) + header + '\n' is padded to a multiple of 64
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let start = 10 + header.len();
    let mut bytes = vec![0u8; start + w * h * 8];
    bytes[..6].copy_from_slice(b"\x93NUMPY");
    bytes[6..8].copy_from_slice(&[1, 0]);
    bytes[8..10].copy_from_slice(&(header.len() as u16).to_le_bytes());
    bytes[10..start].copy_from_slice(header.as_bytes());
    let pairs = field.angle.data().iter().zip(field.confidence.data());
    for (pixel, (a, c)) in bytes[start..].chunks_exact_mut(8).zip(pairs) {
        pixel[..4].copy_from_slice(&a.to_le_bytes());
        pixel[4..].copy_from_slice(&c.to_le_bytes());
    }
    std::fs::write(path, bytes).map_err(|e| format!("cannot write {}: {e}", path.display()))
}
