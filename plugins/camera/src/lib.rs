//! hairloop world `camera`: a real camera's view of the head, one RGB-D frame per capture, in
//! the frame folder layout of [`frame`]. Frames come either from a folder of recorded frames
//! (`frames`: a session replayed, one sub-folder per capture in name order) or from a command
//! run for each capture (`capture`: it writes the frame into the folder it is given, within
//! `timeout_s`). The target is a photo (or a frame folder) with optional landmarks, or a frame
//! a command writes once per trial (`target_capture`, e.g. a simulator rendering the trial's
//! target).
//!
//! Captured frames are kept in the trial's folder (`frames/NNN/`, with the command's output in
//! `capture.log`), so a run can be replayed from its own folder.

pub mod frame;

use hairloop_api::options::{within, Accepts};
use hairloop_api::{
    Capabilities, Factory, Observation, Plugin, PluginInfo, StageContext, StageError, StageKind,
    World,
};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

hairloop_api::options! {
    /// Options of world `camera` (`[world]` table).
    pub struct CameraOptions {
        /// folder of recorded frames, one sub-folder per capture taken in name order (a session replayed); relative to the experiment file
        frames: String = String::new();
        /// command run for each capture, program then arguments: it writes one frame into the folder `{dir}` (`{seed}`: the trial's world seed); runs in the experiment file's folder
        capture: Vec<String> = Vec::new();
        /// command run once before a trial's first capture (e.g. to reset the scene; `{seed}` as above)
        start: Vec<String> = Vec::new();
        /// how long a capture or start command may take, seconds
        timeout_s: f64 = 30.0, within(0.1, 3600.0);
        /// the target: a photo (PNG, JPEG) or a frame folder; relative to the experiment file
        target: String = String::new(), TARGET;
        /// instead of `target`: a command that writes the target frame into `{dir}` (`{seed}` as above), run once per trial after `start`
        target_capture: Vec<String> = Vec::new();
        /// the target's landmarks JSON (default: `<stem>.landmarks.json` or `landmarks.json` beside the photo)
        target_landmarks: String = String::new();
    }
    check_together = |o: &CameraOptions| {
        match (o.target.trim().is_empty(), o.target_capture.is_empty()) {
            (true, true) => return Err(StageError::option(
                "target",
                "is required: world `camera` needs a target photo or frame folder (or a `target_capture` command)",
            )),
            (false, false) => return Err(StageError::option(
                "target_capture",
                "give `target` or `target_capture`, not both",
            )),
            _ => {}
        }
        match (o.frames.is_empty(), o.capture.is_empty()) {
            (true, true) => return Err(StageError::option(
                "frames",
                "world `camera` needs `frames` (a folder of recorded frames) or `capture` (a command that writes one)",
            )),
            (false, false) => return Err(StageError::option(
                "capture",
                "give `frames` or `capture`, not both",
            )),
            _ => {}
        }
        if o.target_capture.first().is_some_and(|p| p.trim().is_empty()) {
            return Err(StageError::option("target_capture", "the first element must name a program"));
        }
        if o.capture.first().is_some_and(|p| p.trim().is_empty()) {
            return Err(StageError::option("capture", "the first element must name a program"));
        }
        if o.start.first().is_some_and(|p| p.trim().is_empty()) {
            return Err(StageError::option("start", "the first element must name a program"));
        }
        Ok(())
    };
}

/// One of `target` and `target_capture` is required (checked together with the others).
const TARGET: Accepts = Accepts::Rule {
    check: |_| Ok(()),
    describe: "required unless `target_capture` names a command",
};

/// World `camera`.
pub fn plugins() -> Vec<Plugin> {
    let world = Plugin::new(
        PluginInfo::new(
            "camera",
            StageKind::World,
            "RGB-D frames of a real head: replayed from a folder or captured by a command; the \
             target from a photo",
            env!("CARGO_PKG_VERSION"),
        ),
        Factory::World,
        |o: CameraOptions, ctx| Ok(Box::new(Camera::new(o, ctx)?) as Box<dyn World>),
    )
    .with_capabilities(Capabilities::scene(Capabilities::PHYSICAL_SCENE).exclusive())
    // a recorded session replayed shows the same frames whatever an arm does, and owns no device
    .with_capabilities_by(|o: &CameraOptions| match o.frames.is_empty() {
        true => Capabilities::scene(Capabilities::PHYSICAL_SCENE).exclusive(),
        false => Capabilities::default(),
    });
    vec![world]
}

/// Where frames come from.
enum Source {
    Recorded(Vec<PathBuf>),
    Command { capture: Vec<String> },
}

/// Where the target comes from: read when the world is built, or written by a command at the
/// trial's start.
enum TargetSource {
    Read(Observation),
    Command {
        args: Vec<String>,
        taken: Option<Observation>,
    },
}

/// World `camera`.
pub struct Camera {
    source: Source,
    /// Run once before the trial's first capture or target.
    start: Vec<String>,
    started: bool,
    target: TargetSource,
    target_name: String,
    captures: usize,
    timeout: Duration,
    seed: u64,
    base_dir: PathBuf,
    /// Where captured frames go: the trial's `frames/` folder, or a temporary one.
    frames_dir: PathBuf,
    /// Removes a temporary `frames_dir` when the world is dropped.
    _scratch: Option<Scratch>,
    cancel: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl Camera {
    pub fn new(o: CameraOptions, ctx: &StageContext) -> Result<Camera, StageError> {
        hairloop_api::Options::validate(&o)?;
        let at = |p: &str| ctx.base_dir.join(p);
        let (target, target_name) = if o.target_capture.is_empty() {
            let target_path = at(&o.target);
            let target = if target_path.is_dir() {
                frame::read_frame(&target_path)?
            } else {
                let landmarks = (!o.target_landmarks.is_empty()).then(|| at(&o.target_landmarks));
                frame::load_photo(&target_path, landmarks.as_deref())?
            };
            let name = target_path
                .file_stem()
                .map_or("target".into(), |s| s.to_string_lossy().into_owned());
            (TargetSource::Read(target), name)
        } else {
            let args = o.target_capture.clone();
            (TargetSource::Command { args, taken: None }, "target".into())
        };
        let source = if o.frames.is_empty() {
            Source::Command {
                capture: o.capture.clone(),
            }
        } else {
            Source::Recorded(recorded_frames(&at(&o.frames))?)
        };
        let (frames_dir, scratch) = match &ctx.output_dir {
            Some(d) => (d.join("frames"), None),
            None => {
                let s = Scratch::new();
                (s.0.clone(), Some(s))
            }
        };
        Ok(Camera {
            source,
            start: o.start.clone(),
            started: false,
            target,
            target_name,
            captures: 0,
            timeout: Duration::from_secs_f64(o.timeout_s),
            seed: ctx.seed,
            base_dir: ctx.base_dir.clone(),
            frames_dir,
            _scratch: scratch,
            cancel: ctx.cancel.clone(),
        })
    }

    /// The `start` command, once per trial, before anything else it runs.
    fn ensure_started(&mut self) -> Result<(), StageError> {
        if !self.started && !self.start.is_empty() {
            create_dir(&self.frames_dir)?;
            let log = self.frames_dir.join("start.log");
            self.run("start", &self.start, &self.frames_dir, &log)?;
        }
        self.started = true;
        Ok(())
    }

    /// An empty folder `name` in the trial's frames folder: a resumed trial captures again,
    /// and what an earlier attempt left there is replaced.
    fn fresh_dir(&self, name: &str) -> Result<PathBuf, StageError> {
        let dir = self.frames_dir.join(name);
        if dir.exists() {
            let _ = std::fs::remove_dir_all(&dir);
        }
        create_dir(&dir)?;
        Ok(dir)
    }

    /// The target, from its file or (the first time) from its command.
    fn target_frame(&mut self) -> Result<Observation, StageError> {
        let args = match &self.target {
            TargetSource::Read(obs) => return Ok(obs.clone()),
            TargetSource::Command {
                taken: Some(obs), ..
            } => return Ok(obs.clone()),
            TargetSource::Command { args, taken: None } => args.clone(),
        };
        self.ensure_started()?;
        let dir = self.fresh_dir("target")?;
        self.run("target_capture", &args, &dir, &dir.join("capture.log"))?;
        let obs = frame::read_frame(&dir).map_err(|e| match e {
            StageError::Input(m) => StageError::input(format!(
                "world `camera`: the target is not a usable frame: {m}"
            )),
            other => other,
        })?;
        if let TargetSource::Command { taken, .. } = &mut self.target {
            *taken = Some(obs.clone());
        }
        Ok(obs)
    }

    /// `args` with `{dir}` and `{seed}` filled in.
    fn fill(&self, args: &[String], dir: &Path) -> Vec<String> {
        args.iter()
            .map(|a| {
                a.replace("{dir}", &dir.to_string_lossy())
                    .replace("{seed}", &self.seed.to_string())
            })
            .collect()
    }

    /// Runs `args` (filled in) in the experiment's folder, its output into `log`, within the
    /// timeout; `what` names it in errors.
    fn run(&self, what: &str, args: &[String], dir: &Path, log: &Path) -> Result<(), StageError> {
        let args = self.fill(args, dir);
        let program = resolve_program(&args[0], &self.base_dir);
        let shown = args.join(" ");
        let out = File::create(log).map_err(|e| {
            StageError::runtime(format!(
                "world `camera`: cannot create {}: {e}",
                log.display()
            ))
        })?;
        let err = out
            .try_clone()
            .map_err(|e| StageError::runtime(e.to_string()))?;
        let mut child = Command::new(&program)
            .args(&args[1..])
            .current_dir(&self.base_dir)
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .spawn()
            .map_err(|e| {
                StageError::runtime(format!(
                    "world `camera`: cannot run the {what} command `{shown}`: {e}"
                ))
            })?;
        let began = Instant::now();
        let status = loop {
            match child.try_wait() {
                Ok(Some(status)) => break status,
                Ok(None) => {}
                Err(e) => {
                    return Err(StageError::runtime(format!(
                        "world `camera`: {what} command `{shown}`: {e}"
                    )))
                }
            }
            if self.cancel.load(std::sync::atomic::Ordering::Relaxed) {
                let _ = child.kill();
                let _ = child.wait();
                return Err(StageError::Interrupted);
            }
            if began.elapsed() > self.timeout {
                let _ = child.kill();
                let _ = child.wait();
                return Err(StageError::runtime(format!(
                    "world `camera`: the {what} command `{shown}` did not finish within {:.1} s \
                     (timeout_s) and was killed; its output: {}",
                    self.timeout.as_secs_f64(),
                    log.display()
                )));
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        if !status.success() {
            return Err(StageError::runtime(format!(
                "world `camera`: the {what} command `{shown}` failed ({status}): {}",
                tail(log)
            )));
        }
        Ok(())
    }
}

fn create_dir(dir: &Path) -> Result<(), StageError> {
    std::fs::create_dir_all(dir).map_err(|e| {
        StageError::runtime(format!(
            "world `camera`: cannot create {}: {e}",
            dir.display()
        ))
    })
}

/// The last lines a command wrote, for an error message.
fn tail(log: &Path) -> String {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    let last = lines[lines.len().saturating_sub(5)..].join(" | ");
    if last.trim().is_empty() {
        format!("it printed nothing ({})", log.display())
    } else {
        format!("{last} ({})", log.display())
    }
}

/// A program named with a `/` is a path, relative to the experiment's folder; a bare name is
/// looked up on PATH.
fn resolve_program(program: &str, base_dir: &Path) -> PathBuf {
    if program.contains('/') {
        base_dir.join(program)
    } else {
        PathBuf::from(program)
    }
}

/// The frame folders of a recorded session, in name order.
fn recorded_frames(dir: &Path) -> Result<Vec<PathBuf>, StageError> {
    let frames = frame::session_frames(dir).map_err(|e| {
        StageError::input(format!(
            "world `camera`: frames folder {}: {e}",
            dir.display()
        ))
    })?;
    if frames.is_empty() {
        return Err(StageError::input(format!(
            "world `camera`: frames folder {} holds no frame folders (one sub-folder per \
             capture, each with {} and {})",
            dir.display(),
            frame::RGB,
            frame::DEPTH
        )));
    }
    Ok(frames)
}

impl World for Camera {
    fn capture(&mut self) -> Result<Observation, StageError> {
        let n = self.captures;
        let dir = match &self.source {
            Source::Recorded(frames) => frames.get(n).cloned().ok_or_else(|| {
                StageError::input(format!(
                    "world `camera`: the recorded session has {} frames and capture {} was \
                     asked for (a trial captures once per iteration and once more at the end): \
                     record more frames or run fewer iterations",
                    frames.len(),
                    n + 1
                ))
            })?,
            Source::Command { capture } => {
                let capture = capture.clone();
                self.ensure_started()?;
                let dir = self.fresh_dir(&format!("{n:03}"))?;
                self.run("capture", &capture, &dir, &dir.join("capture.log"))?;
                dir
            }
        };
        let obs = frame::read_frame(&dir).map_err(|e| match e {
            StageError::Input(m) => StageError::input(format!(
                "world `camera`: capture {} is not a usable frame: {m}",
                n + 1
            )),
            other => other,
        })?;
        self.captures += 1;
        Ok(obs)
    }

    fn captures(&self) -> Option<usize> {
        match &self.source {
            Source::Recorded(frames) => Some(frames.len()),
            Source::Command { .. } => None,
        }
    }

    fn target(&mut self, name: Option<&str>) -> Result<Observation, StageError> {
        match name {
            Some(n) if n != self.target_name => Err(StageError::input(format!(
                "world `camera` has one target, `{}`; `{n}` asked for",
                self.target_name
            ))),
            _ => self.target_frame(),
        }
    }

    fn target_names(&self) -> Vec<String> {
        vec![self.target_name.clone()]
    }

    /// A photo or frame folder, read when the world was built (not a `target_capture` command).
    fn target_is_stored(&self) -> bool {
        matches!(self.target, TargetSource::Read(_))
    }
}

/// A temporary folder for frames when the trial has no folder of its own (a stage built
/// outside a run), removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new() -> Scratch {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        Scratch(std::env::temp_dir().join(format!("hairloop-camera-{}-{n}", std::process::id())))
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hairloop_api::{Intrinsics, Landmarks};
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;

    /// Writes a `w` × `h` frame whose colour and depth encode `k`.
    fn write_frame(dir: &Path, k: u8, w: u32, h: u32) {
        std::fs::create_dir_all(dir).unwrap();
        image::RgbImage::from_fn(w, h, |x, _| image::Rgb([k, x as u8, 9]))
            .save(dir.join(frame::RGB))
            .unwrap();
        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(w, h, |x, _| {
            image::Luma([if x == 0 { 0 } else { 400 + k as u16 }])
        })
        .save(dir.join(frame::DEPTH))
        .unwrap();
        let k = Intrinsics {
            fx: 700.0,
            fy: 700.0,
            cx: w as f64 / 2.0,
            cy: h as f64 / 2.0,
            width: w as usize,
            height: h as usize,
        };
        std::fs::write(
            dir.join(frame::INTRINSICS),
            serde_json::to_string(&k).unwrap(),
        )
        .unwrap();
        let mut lm = Landmarks::default();
        lm.insert(Landmarks::LEFT_EYE, hairloop_api::Vec2::new(3.0, 4.0));
        std::fs::write(
            dir.join(frame::LANDMARKS),
            serde_json::to_string(&lm).unwrap(),
        )
        .unwrap();
    }

    fn ctx(base: &Path, out: Option<&Path>) -> StageContext {
        StageContext {
            seed: 42,
            base_dir: base.to_path_buf(),
            output_dir: out.map(Path::to_path_buf),
            cancel: Arc::new(AtomicBool::new(false)),
            world_state: None,
        }
    }

    fn options(toml_text: &str) -> CameraOptions {
        hairloop_api::parse_options(&toml::from_str(toml_text).unwrap()).unwrap()
    }

    fn camera(base: &Path, out: Option<&Path>, toml_text: &str) -> Result<Camera, StageError> {
        Camera::new(options(toml_text), &ctx(base, out))
    }

    /// A PNG of a header that says `w`×`h`, grey, and no pixels.
    fn png_header(w: u32, h: u32) -> Vec<u8> {
        fn crc32(bytes: &[u8]) -> u32 {
            let mut crc = !0u32;
            for &b in bytes {
                crc ^= b as u32;
                for _ in 0..8 {
                    crc = if crc & 1 == 1 {
                        (crc >> 1) ^ 0xEDB8_8320
                    } else {
                        crc >> 1
                    };
                }
            }
            !crc
        }
        let mut header = b"IHDR".to_vec();
        header.extend(w.to_be_bytes());
        header.extend(h.to_be_bytes());
        header.extend([8, 0, 0, 0, 0]); // 8-bit grey, deflate, no filter, no interlace
        let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
        // the header, then an empty data chunk: the size is known without a pixel
        for chunk in [header, b"IDAT".to_vec()] {
            png.extend((chunk.len() as u32 - 4).to_be_bytes());
            png.extend(&chunk);
            png.extend(crc32(&chunk).to_be_bytes());
        }
        png
    }

    #[test]
    fn an_image_past_the_pixel_limit_is_refused_from_its_header() {
        let dir = tempfile::tempdir().unwrap();
        // 400 MP of grey fits the decoder's own memory limit, and then needs gigabytes
        let huge = dir.path().join("huge.png");
        std::fs::write(&huge, png_header(20_000, 20_000)).unwrap();
        for e in [
            frame::read_rgb(&huge).unwrap_err(),
            frame::read_mask(&huge).unwrap_err(),
            frame::read_depth_mm(&huge).unwrap_err(),
        ] {
            let e = e.to_string();
            assert!(
                e.contains("huge.png") && e.contains("20000×20000 pixels (400 MP), past the 50 MP"),
                "{e}"
            );
        }
        // a header within the limit gets as far as decoding (and fails there: no pixel data)
        let small = dir.path().join("small.png");
        std::fs::write(&small, png_header(64, 48)).unwrap();
        let e = frame::read_rgb(&small).unwrap_err().to_string();
        assert!(e.contains("small.png: cannot read image"), "{e}");
    }

    #[test]
    fn a_recorded_session_replays_in_name_order_and_says_when_it_runs_out() {
        let d = tempfile::tempdir().unwrap();
        for (name, k) in [("002", 2), ("000", 0), ("001", 1)] {
            write_frame(&d.path().join("session").join(name), k, 8, 6);
        }
        write_frame(&d.path().join("target"), 7, 8, 6);
        let mut cam = camera(d.path(), None, "frames = \"session\"\ntarget = \"target\"").unwrap();
        assert_eq!(cam.captures(), Some(3));
        for k in 0..3u8 {
            let obs = cam.capture().unwrap();
            assert_eq!(obs.rgb[(0, 0)], [k, 0, 9]);
            assert_eq!(obs.depth[(0, 0)], 0.0, "0 mm is no reading");
            assert!((obs.depth[(3, 2)] - (0.4 + k as f32 / 1000.0)).abs() < 1e-6);
            assert_eq!(obs.intrinsics.width, 8);
            assert_eq!(
                obs.landmarks.unwrap().get(Landmarks::LEFT_EYE).unwrap().x,
                3.0
            );
        }
        let e = cam.capture().unwrap_err().to_string();
        assert!(e.contains("has 3 frames") && e.contains("capture 4"), "{e}");
        assert_eq!(cam.target(None).unwrap().rgb[(0, 0)], [7, 0, 9]);
        assert_eq!(cam.target_names(), vec!["target".to_string()]);
        assert!(cam.target(Some("other")).is_err());
        // a registered plugin declares a physical scene and one device when it captures; a
        // recorded session replayed is no scene an arm moves, and no device
        let p = &plugins()[0];
        let options = |t: &str| t.parse::<toml::Table>().unwrap();
        let replay = p.capabilities_of(&options("frames = \"s\"\ntarget = \"t\""));
        assert_eq!(replay, Capabilities::default());
        let live = p.capabilities_of(&options("capture = [\"x\"]\ntarget = \"t\""));
        assert_eq!(
            live,
            Capabilities::scene(Capabilities::PHYSICAL_SCENE).exclusive()
        );
        assert_eq!(
            p.capabilities.scene.as_deref(),
            Some(Capabilities::PHYSICAL_SCENE)
        );
        assert!(p.capabilities.exclusive_device);
    }

    #[test]
    fn malformed_frames_are_refused_naming_the_file_and_the_fault() {
        let d = tempfile::tempdir().unwrap();
        let f = d.path().join("f");
        let read = |f: &Path| frame::read_frame(f).unwrap_err().to_string();
        write_frame(&f, 0, 8, 6);
        image::GrayImage::new(8, 6)
            .save(f.join(frame::DEPTH))
            .unwrap();
        let e = read(&f);
        assert!(e.contains("depth.png") && e.contains("16-bit"), "{e}");
        write_frame(&f, 0, 8, 6);
        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::new(4, 6)
            .save(f.join(frame::DEPTH))
            .unwrap();
        let e = read(&f);
        assert!(e.contains("depth.png") && e.contains("registered"), "{e}");
        write_frame(&f, 0, 8, 6);
        std::fs::write(
            f.join(frame::INTRINSICS),
            r#"{"fx": 700, "fy": 700, "cx": 4, "cy": 3, "width": 640, "height": 480}"#,
        )
        .unwrap();
        let e = read(&f);
        assert!(
            e.contains("intrinsics.json") && e.contains("640×480"),
            "{e}"
        );
        std::fs::write(
            f.join(frame::INTRINSICS),
            r#"{"fx": 700, "fy": 700, "cx": 600, "cy": 3, "width": 8, "height": 6}"#,
        )
        .unwrap();
        let e = read(&f);
        assert!(
            e.contains("intrinsics.json") && e.contains("outside the 8×6"),
            "{e}"
        );
        // a misspelt key, and lens distortion, are refused rather than dropped; zero
        // distortion (a `calibrate camera` file of an undistorted camera) is read
        let k = r#""fy": 7, "cx": 4, "cy": 3, "width": 8, "height": 6"#;
        std::fs::write(f.join(frame::INTRINSICS), format!(r#"{{"fx ": 7, {k}}}"#)).unwrap();
        let e = read(&f);
        assert!(
            e.contains("intrinsics.json") && e.contains("unknown key `fx `"),
            "{e}"
        );
        let distorted = format!(r#"{{"fx": 7, {k}, "distortion": [0.1, 0, 0, 0, 0]}}"#);
        std::fs::write(f.join(frame::INTRINSICS), distorted).unwrap();
        let e = read(&f);
        assert!(
            e.contains("lens distortion") && e.contains("undistort"),
            "{e}"
        );
        let pinhole = format!(r#"{{"fx": 7, {k}, "distortion": [0, 0, 0, 0, 0]}}"#);
        std::fs::write(f.join(frame::INTRINSICS), pinhole).unwrap();
        assert_eq!(frame::read_frame(&f).unwrap().intrinsics.fx, 7.0);
        std::fs::write(f.join(frame::INTRINSICS), "{ not json").unwrap();
        assert!(read(&f).contains("intrinsics.json"));
        write_frame(&f, 0, 8, 6);
        std::fs::write(f.join(frame::LANDMARKS), r#"{"points": {"left_eye": [1]}}"#).unwrap();
        assert!(read(&f).contains("landmarks.json"));
        std::fs::remove_file(f.join(frame::LANDMARKS)).unwrap();
        assert!(
            frame::read_frame(&f).unwrap().landmarks.is_none(),
            "landmarks are optional"
        );
        std::fs::write(f.join(frame::RGB), b"not a png").unwrap();
        assert!(read(&f).contains("rgb.png"));
        assert!(read(&d.path().join("missing")).contains("not a frame folder"));
    }

    #[test]
    fn a_capture_command_writes_each_frame_into_the_trials_folder() {
        let d = tempfile::tempdir().unwrap();
        write_frame(&d.path().join("source"), 5, 8, 6);
        write_frame(&d.path().join("target"), 7, 8, 6);
        let trial = d.path().join("trial");
        let mut cam = camera(
            d.path(),
            Some(&trial),
            "capture = [\"sh\", \"-c\", \"cp source/* {dir}/ && echo captured\"]\n\
             start = [\"sh\", \"-c\", \"echo {seed} > started\"]\n\
             target = \"target\"",
        )
        .unwrap();
        assert!(
            !d.path().join("started").exists(),
            "nothing runs before the first capture"
        );
        for n in 0..2 {
            let obs = cam.capture().unwrap();
            assert_eq!(obs.rgb[(0, 0)], [5, 0, 9]);
            let kept = trial.join(format!("frames/{n:03}"));
            assert!(
                kept.join(frame::RGB).exists(),
                "the frame is kept in the trial folder"
            );
            let log = std::fs::read_to_string(kept.join("capture.log")).unwrap();
            assert_eq!(log.trim(), "captured");
        }
        let started = std::fs::read_to_string(d.path().join("started")).unwrap();
        assert_eq!(
            started.trim(),
            "42",
            "the start command ran once, with the world seed"
        );
    }

    #[test]
    fn a_target_capture_command_writes_the_trials_target_once_after_start() {
        let d = tempfile::tempdir().unwrap();
        write_frame(&d.path().join("source"), 5, 8, 6);
        write_frame(&d.path().join("goal"), 7, 8, 6);
        let trial = d.path().join("trial");
        let mut cam = camera(
            d.path(),
            Some(&trial),
            "capture = [\"sh\", \"-c\", \"cp source/* {dir}/\"]\n\
             start = [\"sh\", \"-c\", \"echo start >> order\"]\n\
             target_capture = [\"sh\", \"-c\", \"echo target {seed} >> order && cp goal/* {dir}/\"]",
        )
        .unwrap();
        assert!(!d.path().join("order").exists(), "nothing runs when built");
        for _ in 0..2 {
            assert_eq!(cam.target(None).unwrap().rgb[(0, 0)], [7, 0, 9]);
        }
        assert_eq!(cam.target(Some("target")).unwrap().rgb[(0, 0)], [7, 0, 9]);
        assert_eq!(cam.capture().unwrap().rgb[(0, 0)], [5, 0, 9]);
        let order = std::fs::read_to_string(d.path().join("order")).unwrap();
        assert_eq!(order, "start\ntarget 42\n", "start first, the target once");
        assert!(trial.join("frames/target").join(frame::RGB).exists());
        // a target command that writes no frame
        let mut cam = camera(
            d.path(),
            None,
            "capture = [\"true\"]\ntarget_capture = [\"true\"]",
        )
        .unwrap();
        let e = cam.target(None).unwrap_err().to_string();
        assert!(
            e.contains("the target is not a usable frame") && e.contains("rgb.png"),
            "{e}"
        );
    }

    #[test]
    fn the_realsense_script_writes_frames_this_world_reads_with_depth_in_millimetres() {
        let d = tempfile::tempdir().unwrap();
        write_frame(&d.path().join("target"), 7, 8, 6);
        let script =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/capture-realsense.py");
        // a device whose depth unit is 0.25 mm (the script's own camera-free path)
        let capture = format!(
            "capture = [\"python3\", \"{}\", \"--synthetic\", \"{{dir}}\", \"--width\", \"64\", \
             \"--height\", \"48\", \"--depth-scale\", \"0.00025\"]\ntarget = \"target\"",
            script.display()
        );
        let obs = camera(d.path(), None, &capture).unwrap().capture().unwrap();
        assert_eq!((obs.rgb.width(), obs.rgb.height()), (64, 48));
        assert_eq!(obs.rgb[(10, 20)], [10, 20, 128]);
        assert_eq!(obs.depth[(0, 5)], 0.0, "no reading stays no reading");
        for x in [1, 30, 63] {
            let want = (400 + x) as f32 / 1000.0;
            assert!(
                (obs.depth[(x, 7)] - want).abs() < 1e-6,
                "{x}: {}",
                obs.depth[(x, 7)]
            );
        }
        let k = obs.intrinsics;
        assert_eq!(
            (k.fx, k.cx, k.cy, k.width, k.height),
            (57.6, 31.5, 23.5, 64, 48)
        );
    }

    #[test]
    fn a_failing_slow_or_silent_capture_command_is_an_error_that_says_which() {
        let d = tempfile::tempdir().unwrap();
        write_frame(&d.path().join("target"), 7, 8, 6);
        let fails = |capture: &str, timeout: f64| -> String {
            let text = format!("capture = {capture}\ntimeout_s = {timeout}\ntarget = \"target\"");
            camera(d.path(), None, &text)
                .unwrap()
                .capture()
                .unwrap_err()
                .to_string()
        };
        let e = fails(r#"["sh", "-c", "echo no camera found >&2; exit 3"]"#, 5.0);
        assert!(e.contains("failed") && e.contains("no camera found"), "{e}");
        let began = Instant::now();
        let e = fails(r#"["sleep", "30"]"#, 0.3);
        assert!(e.contains("did not finish within 0.3 s"), "{e}");
        assert!(
            began.elapsed() < Duration::from_secs(20),
            "killed, not waited for"
        );
        let e = fails(r#"["true"]"#, 5.0);
        assert!(
            e.contains("capture 1 is not a usable frame") && e.contains("rgb.png"),
            "{e}"
        );
        let e = fails(r#"["./no-such-program"]"#, 5.0);
        assert!(e.contains("cannot run the capture command"), "{e}");
    }

    #[test]
    fn options_need_one_source_and_a_target_and_a_photo_target_finds_its_landmarks() {
        let d = tempfile::tempdir().unwrap();
        let check = |text: &str| -> String {
            let table: toml::Table = toml::from_str(text).unwrap();
            hairloop_api::parse_options::<CameraOptions>(&table)
                .and_then(|o| hairloop_api::Options::validate(&o).map(|_| o))
                .unwrap_err()
                .to_string()
        };
        assert!(check("target = \"t.png\"").contains("needs `frames`"));
        assert!(
            check("frames = \"f\"\ncapture = [\"x\"]\ntarget = \"t.png\"").contains("not both")
        );
        assert!(check("frames = \"f\"").contains("target"));
        assert!(
            check("frames = \"f\"\ntarget = \"t.png\"\ntarget_capture = [\"x\"]")
                .contains("not both")
        );
        assert!(check("capture = [\"\"]\ntarget = \"t.png\"").contains("program"));
        // a photo target: landmarks from <stem>.landmarks.json, intrinsics guessed
        write_frame(&d.path().join("s/000"), 1, 8, 6);
        image::RgbImage::new(10, 4)
            .save(d.path().join("me.png"))
            .unwrap();
        let mut lm = Landmarks::default();
        lm.insert(Landmarks::NOSE_TIP, hairloop_api::Vec2::new(5.0, 2.0));
        std::fs::write(
            d.path().join("me.landmarks.json"),
            serde_json::to_string(&lm).unwrap(),
        )
        .unwrap();
        let mut cam = camera(d.path(), None, "frames = \"s\"\ntarget = \"me.png\"").unwrap();
        let t = cam.target(None).unwrap();
        assert_eq!((t.intrinsics.fx, t.intrinsics.width), (10.0, 10));
        assert!(t.landmarks.unwrap().get(Landmarks::NOSE_TIP).is_some());
        assert_eq!(cam.target_names(), vec!["me".to_string()]);
        let e = camera(d.path(), None, "frames = \"s\"\ntarget = \"nobody.png\"")
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("nobody.png"), "{e}");
        let e = camera(d.path(), None, "frames = \"none\"\ntarget = \"me.png\"")
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("frames folder"), "{e}");
    }
}
