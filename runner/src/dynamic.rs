//! Plugins from shared libraries (the C ABI of `hairloop_api::abi`, see PLUGINS.md).
//!
//! [`load`] opens a library, checks its entry symbol, ABI version, table size and the stage
//! kind of every table, and turns each table into an ordinary [`Plugin`] — registered like a
//! built-in one. Every plugin, and every stage built from it, holds an `Arc` of the library,
//! so the library stays loaded while anything from it lives. Data a plugin returns is checked
//! (buffer lengths, sizes, indices) before the runner uses it.

use hairloop_api::abi::{self, status, ErrorOut, PluginLibrary, PluginTable, Str};
use hairloop_api::{
    Aligner, Arm, Capabilities, Execution, Factory, Grid, Mask, Observation, OptionDoc,
    OrientationExtractor, OrientationField, Plugin, PluginInfo, RgbImage, Segmenter, Selection,
    SelectionInput, Similarity, StageContext, StageError, StageKind, Strand, StrandSelector,
    Trajectory, Vec2,
};
use libloading::Library;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

/// One plugin table of a loaded library.
struct Table {
    /// Keeps the library loaded; `table` points into it.
    _library: Arc<Library>,
    table: *const PluginTable,
    index: usize,
    name: String,
    path: PathBuf,
}

// The table is immutable static data of the library; the ABI requires its functions to be
// callable from any thread (PLUGINS.md, "ABI rules").
unsafe impl Send for Table {}
unsafe impl Sync for Table {}

impl Table {
    fn t(&self) -> &PluginTable {
        // valid while `_library` is loaded, i.e. while `self` lives
        unsafe { &*self.table }
    }

    /// "plugin `name` (path)", for messages.
    fn who(&self) -> String {
        format!("plugin `{}` ({})", self.name, self.path.display())
    }

    /// Takes a string the plugin allocated, and gives it back to the plugin.
    fn take_string(&self, buf: abi::Buf<u8>) -> String {
        let text = String::from_utf8_lossy(unsafe { buf.as_slice() }).into_owned();
        if !buf.ptr.is_null() {
            unsafe { (self.t().free_string)(buf) };
        }
        text
    }

    /// The stage error of a failed call.
    fn error(&self, code: u32, err: ErrorOut) -> StageError {
        let key = self.take_string(err.key);
        let message = self.take_string(err.message);
        match code {
            status::OPTIONS => StageError::Options { key, message },
            status::INPUT => StageError::Input(message),
            status::RUNTIME => StageError::Runtime(message),
            status::INTERRUPTED => StageError::Interrupted,
            status::PANIC => StageError::Runtime(format!("{} panicked: {message}", self.who())),
            other => StageError::Runtime(format!(
                "{} returned the unknown status {other}: {message}",
                self.who()
            )),
        }
    }

    /// Runs a call that fills an `ErrorOut` on failure.
    fn call(&self, f: impl FnOnce(*mut ErrorOut) -> u32) -> Result<(), StageError> {
        let mut err = ErrorOut::empty();
        match f(&mut err) {
            status::OK => Ok(()),
            code => Err(self.error(code, err)),
        }
    }

    fn malformed(&self, what: impl std::fmt::Display) -> StageError {
        StageError::Runtime(format!("{} returned malformed data: {what}", self.who()))
    }

    fn validate(&self, options: &toml::Table) -> Result<(), StageError> {
        let text = toml::to_string(options).map_err(StageError::input)?;
        self.call(|err| unsafe { (self.t().validate)(self.index, Str::new(&text), err) })
    }

    fn create(&self, options: &toml::Table, ctx: &StageContext) -> Result<Stage, StageError> {
        let text = toml::to_string(options).map_err(StageError::input)?;
        let base_dir = ctx.base_dir.to_string_lossy().into_owned();
        let output_dir = ctx
            .output_dir
            .as_ref()
            .map(|d| d.to_string_lossy().into_owned());
        let c = abi::Context {
            seed: ctx.seed,
            base_dir: Str::new(&base_dir),
            output_dir: output_dir.as_deref().map_or(Str::EMPTY, Str::new),
            has_output_dir: output_dir.is_some() as u8,
        };
        let mut handle: abi::Handle = std::ptr::null_mut();
        self.call(|err| unsafe {
            (self.t().create)(self.index, Str::new(&text), &c, &mut handle, err)
        })?;
        if handle.is_null() {
            return Err(self.malformed("`create` succeeded without a stage"));
        }
        Ok(Stage { handle })
    }
}

/// A stage built by a plugin; destroyed by it when dropped.
struct Stage {
    handle: abi::Handle,
}

/// A stage and the table it came from (which keeps the library loaded).
struct Dyn {
    table: Arc<Table>,
    stage: Stage,
}

// Stages are `Send` by the stage traits' contract, which the ABI passes on to plugins.
unsafe impl Send for Dyn {}

impl Drop for Dyn {
    fn drop(&mut self) {
        unsafe { (self.table.t().destroy)(self.stage.handle) };
    }
}

fn mask_view(m: &Mask) -> abi::GridU8 {
    abi::GridU8 {
        // bool is one byte, 0 or 1
        ptr: m.data().as_ptr() as *const u8,
        width: m.width(),
        height: m.height(),
    }
}

fn grid_view(g: &Grid<f32>) -> abi::GridF32 {
    abi::GridF32 {
        ptr: g.data().as_ptr(),
        width: g.width(),
        height: g.height(),
    }
}

fn field_view(f: &OrientationField) -> abi::FieldView {
    abi::FieldView {
        angle: grid_view(&f.angle),
        confidence: grid_view(&f.confidence),
        directed: f.directed as u8,
    }
}

/// The view of an observation, with the landmarks' TOML it points into (keep both alive for
/// the call).
fn observation_view(o: &Observation) -> Result<(abi::ObservationView, String), StageError> {
    let landmarks = match &o.landmarks {
        Some(l) => toml::to_string(l).map_err(StageError::input)?,
        None => String::new(),
    };
    let empty = abi::GridU8 {
        ptr: std::ptr::null(),
        width: 0,
        height: 0,
    };
    let k = &o.intrinsics;
    let view = abi::ObservationView {
        rgb: o.rgb.data().as_ptr() as *const u8,
        width: o.rgb.width(),
        height: o.rgb.height(),
        depth: grid_view(&o.depth),
        intrinsics: [k.fx, k.fy, k.cx, k.cy],
        has_landmarks: o.landmarks.is_some() as u8,
        landmarks: Str::new(&landmarks),
        has_supplied_mask: o.supplied_mask.is_some() as u8,
        supplied_mask: o.supplied_mask.as_ref().map_or(empty, mask_view),
    };
    Ok((view, landmarks))
}

impl Segmenter for Dyn {
    fn segment(&mut self, observation: &Observation) -> Result<Mask, StageError> {
        let t = &self.table;
        let calls = t.t().segmenter;
        let (Some(segment), Some(free)) = (calls.segment, calls.free_mask) else {
            return Err(t.malformed("no segmenter functions"));
        };
        let (view, _landmarks) = observation_view(observation)?;
        let mut out = abi::MaskOut::empty();
        t.call(|err| unsafe { segment(self.stage.handle, &view, &mut out, err) })?;
        let (w, h) = (out.width, out.height);
        let (iw, ih) = (observation.rgb.width(), observation.rgb.height());
        let result = if out.data.len != w * h {
            Err(t.malformed(format!(
                "a {w}×{h} mask needs {} values, got {}",
                w * h,
                out.data.len
            )))
        } else if (w, h) != (iw, ih) {
            Err(t.malformed(format!("a {w}×{h} mask for a {iw}×{ih} image")))
        } else {
            let data = unsafe { out.data.as_slice() }.iter().map(|&b| b != 0);
            Ok(Grid::from_vec(w, h, data.collect()).expect("length checked"))
        };
        unsafe { free(&mut out) };
        result
    }
}

impl Aligner for Dyn {
    fn align(
        &mut self,
        target: &Observation,
        current: &Observation,
    ) -> Result<Similarity, StageError> {
        let t = &self.table;
        let Some(align) = t.t().aligner.align else {
            return Err(t.malformed("no aligner functions"));
        };
        let (target, _target_landmarks) = observation_view(target)?;
        let (current, _current_landmarks) = observation_view(current)?;
        let mut out = abi::SimilarityOut::default();
        t.call(|err| unsafe { align(self.stage.handle, &target, &current, &mut out, err) })?;
        let abi::SimilarityOut {
            scale,
            rotation: [re, im],
            translation: [x, y],
        } = out;
        let unit = (re * re + im * im - 1.0).abs() < 1e-9;
        if !(scale.is_finite() && scale > 0.0 && unit && x.is_finite() && y.is_finite()) {
            return Err(t.malformed(format!(
                "the similarity (scale {scale}, rotation ({re}, {im}), translation ({x}, {y})) \
                 needs a positive finite scale, a unit rotation and a finite translation"
            )));
        }
        let rotation = hairloop_api::nalgebra::UnitComplex::new_unchecked(
            hairloop_api::nalgebra::Complex::new(re, im),
        );
        Ok(Similarity::from_parts(
            hairloop_api::nalgebra::Translation2::new(x, y),
            rotation,
            scale,
        ))
    }
}

impl OrientationExtractor for Dyn {
    fn extract(&mut self, rgb: &RgbImage, mask: &Mask) -> Result<OrientationField, StageError> {
        let t = &self.table;
        let calls = t.t().orientation;
        let (Some(extract), Some(free)) = (calls.extract, calls.free_field) else {
            return Err(t.malformed("no orientation functions"));
        };
        let image = abi::ImageView {
            rgb: rgb.data().as_ptr() as *const u8,
            width: rgb.width(),
            height: rgb.height(),
            mask: mask_view(mask),
        };
        let mut out = abi::FieldOut::empty();
        t.call(|err| unsafe { extract(self.stage.handle, &image, &mut out, err) })?;
        let (w, h) = (out.width, out.height);
        let copy = |b: &abi::Buf<f32>| unsafe { b.as_slice() }.to_vec();
        let result = if out.angle.len != w * h || out.confidence.len != w * h {
            Err(t.malformed(format!(
                "a {w}×{h} field needs {} values, got {} angles and {} confidences",
                w * h,
                out.angle.len,
                out.confidence.len
            )))
        } else if (w, h) != (rgb.width(), rgb.height()) {
            Err(t.malformed(format!(
                "a {w}×{h} field ({} values) for a {}×{} image ({} expected)",
                w * h,
                rgb.width(),
                rgb.height(),
                rgb.len()
            )))
        } else {
            Ok(OrientationField {
                angle: Grid::from_vec(w, h, copy(&out.angle)).expect("length checked"),
                confidence: Grid::from_vec(w, h, copy(&out.confidence)).expect("length checked"),
                directed: out.directed != 0,
            })
        };
        unsafe { free(&mut out) };
        result
    }
}

impl StrandSelector for Dyn {
    fn select(&mut self, input: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError> {
        let t = &self.table;
        let calls = t.t().selector;
        let (Some(select), Some(free)) = (calls.select, calls.free_selections) else {
            return Err(t.malformed("no selector functions"));
        };
        let mut points = Vec::new();
        let candidates: Vec<abi::CandidateView> = input
            .candidates
            .iter()
            .map(|c| {
                let start = points.len();
                points.extend(
                    c.strand
                        .points
                        .iter()
                        .map(|p| abi::Point { x: p.x, y: p.y }),
                );
                abi::CandidateView {
                    points: abi::Span {
                        start,
                        len: c.strand.points.len(),
                    },
                    region: c.region,
                    region_score: c.region_score,
                }
            })
            .collect();
        let empty = Grid::new(0, 0, 0.0f32);
        let hint_view = |hint: &hairloop_api::RootHint| {
            let (kind, toward, map) = match hint {
                hairloop_api::RootHint::Up => (abi::root_hint::UP, Vec2::zeros(), &empty),
                hairloop_api::RootHint::Toward(p) => (abi::root_hint::TOWARD, *p, &empty),
                hairloop_api::RootHint::Map(m) => (abi::root_hint::MAP, Vec2::zeros(), m),
            };
            abi::RootHintView {
                kind,
                toward: abi::Point {
                    x: toward.x,
                    y: toward.y,
                },
                map: grid_view(map),
            }
        };
        let trace = toml::to_string(input.trace).map_err(StageError::input)?;
        let (current, target, d) = (
            &input.hair.current,
            &input.hair.target,
            input.hair.difference,
        );
        let view = abi::SelectionView {
            current: field_view(current.field),
            current_mask: mask_view(current.mask),
            target: field_view(target.field),
            target_mask: mask_view(target.mask),
            difference: grid_view(&d.values),
            difference_score: d.score,
            difference_directed: d.directed as u8,
            difference_mismatched: d.mismatched,
            regions: mask_view(input.regions),
            points: points.as_ptr(),
            point_count: points.len(),
            candidates: candidates.as_ptr(),
            candidate_count: candidates.len(),
            current_root_hint: hint_view(current.root_hint),
            target_root_hint: hint_view(target.root_hint),
            count: input.count,
            seed: input.seed,
            trace: Str::new(&trace),
        };
        let mut out = abi::SelectionsOut::empty();
        t.call(|err| unsafe { select(self.stage.handle, &view, &mut out, err) })?;
        let result = selections(t, &out);
        unsafe { free(&mut out) };
        result
    }
}

/// The selections a plugin returned, every index checked.
fn selections(t: &Table, out: &abi::SelectionsOut) -> Result<Vec<Selection>, StageError> {
    let (sels, strands, points) = unsafe {
        (
            out.selections.as_slice(),
            out.strands.as_slice(),
            out.points.as_slice(),
        )
    };
    let strand = |i: usize| -> Result<Strand, StageError> {
        let s = strands
            .get(i)
            .ok_or_else(|| t.malformed(format!("strand {i} of {} strands", strands.len())))?;
        let end = s.start.checked_add(s.len).filter(|&e| e <= points.len());
        let end = end.ok_or_else(|| {
            t.malformed(format!(
                "strand {i} spans points {}..{}+{} of {}",
                s.start,
                s.start,
                s.len,
                points.len()
            ))
        })?;
        Ok(Strand::new(
            points[s.start..end]
                .iter()
                .map(|p| Vec2::new(p.x, p.y))
                .collect(),
        ))
    };
    let range = |r: abi::Span| -> Result<Vec<Strand>, StageError> {
        let end = r
            .start
            .checked_add(r.len)
            .ok_or_else(|| t.malformed("range overflow"))?;
        (r.start..end).map(strand).collect()
    };
    sels.iter()
        .map(|s| {
            Ok(Selection {
                root: Vec2::new(s.root.x, s.root.y),
                path: strand(s.path)?,
                region: (s.region >= 0).then_some(s.region as usize),
                cluster_size: s.cluster_size,
                fallback: s.fallback != 0,
                considered: range(s.considered)?,
                cluster: range(s.cluster)?,
            })
        })
        .collect()
}

impl Arm for Dyn {
    fn execute(&mut self, trajectory: &Trajectory) -> Result<Execution, StageError> {
        let t = &self.table;
        let Some(execute) = t.t().arm.execute else {
            return Err(t.malformed("no arm functions"));
        };
        let waypoints: Vec<abi::WaypointC> = trajectory
            .waypoints
            .iter()
            .map(|w| abi::WaypointC {
                camera: abi::pose_c(&w.camera),
                base: abi::pose_c(&w.base),
                phase: match w.phase {
                    hairloop_api::Phase::Approach => abi::phase::APPROACH,
                    hairloop_api::Phase::Contact => abi::phase::CONTACT,
                    hairloop_api::Phase::Retreat => abi::phase::RETREAT,
                },
            })
            .collect();
        let view = abi::TrajectoryView {
            waypoints: waypoints.as_ptr(),
            count: waypoints.len(),
            speed: trajectory.speed,
            stroke: trajectory.stroke,
        };
        let mut out = abi::ExecutionOut::default();
        t.call(|err| unsafe { execute(self.stage.handle, &view, &mut out, err) })?;
        if out.waypoints_done > waypoints.len() {
            return Err(t.malformed(format!(
                "{} of {} waypoints done",
                out.waypoints_done,
                waypoints.len()
            )));
        }
        Ok(Execution {
            waypoints_done: out.waypoints_done,
            seconds: out.seconds,
        })
    }

    fn stop(&mut self) -> Result<(), StageError> {
        let t = &self.table;
        let Some(stop) = t.t().arm.stop else {
            return Err(t.malformed("no arm functions"));
        };
        t.call(|err| unsafe { stop(self.stage.handle, err) })
    }
}

/// Text of a table's string field, or an error naming the field.
fn text(s: Str, field: &str, path: &Path) -> Result<String, String> {
    unsafe { s.to_str() }
        .map(str::to_string)
        .ok_or_else(|| format!("{}: plugin {field} is not UTF-8", path.display()))
}

/// The option docs and capabilities of a table's `options_doc` TOML.
fn option_docs(text: &str) -> Option<(Vec<OptionDoc>, Capabilities)> {
    let mut t: toml::Table = text.parse().ok()?;
    let capabilities = match t.remove("capabilities") {
        Some(c) => c.try_into().ok()?,
        None => Capabilities::default(),
    };
    let Some(options) = t.get("option") else {
        return Some((Vec::new(), capabilities));
    };
    let docs = options
        .as_array()?
        .iter()
        .map(|o| {
            let s = |k: &str| o.get(k).and_then(|v| v.as_str()).map(str::to_string);
            Some(OptionDoc {
                key: s("key")?,
                default: s("default")?,
                doc: s("doc")?,
            })
        })
        .collect::<Option<Vec<_>>>()?;
    Some((docs, capabilities))
}

/// Loads every plugin of the shared library at `path`. Errors name the path and say what is
/// wrong: no such file, not a loadable library, no entry symbol, another ABI version or table
/// size, an unknown or unloadable stage kind, a malformed table.
pub fn load(path: &Path) -> Result<Vec<Plugin>, String> {
    let at = path.display();
    if !path.exists() {
        return Err(format!("plugin library {at}: file not found"));
    }
    check_elf_extents(path).map_err(|e| format!("{at}: not a loadable shared library ({e})"))?;
    // An absolute path: the loader searches its library path for a bare file name.
    let absolute = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    // Loading runs the library's initialisers: libraries are trusted code, named by the user.
    let library = unsafe { Library::new(&absolute) }
        .map_err(|e| format!("{at}: not a loadable shared library ({e})"))?;
    let entry: abi::EntryFn = unsafe {
        *library
            .get::<abi::EntryFn>(abi::ENTRY_SYMBOL.as_bytes())
            .map_err(|_| {
                format!(
                    "{at}: no entry symbol `{}`: not a hairloop plugin (a plugin crate calls \
                     `hairloop_api::export_plugins!`)",
                    abi::ENTRY_SYMBOL
                )
            })?
    };
    let lib_ptr = unsafe { entry() };
    let checked = unsafe { check(lib_ptr, path) }?;
    let library = Arc::new(library);
    Ok(checked
        .into_iter()
        .enumerate()
        .map(|(index, (info, capabilities, t))| {
            let table = Arc::new(Table {
                _library: library.clone(),
                table: t,
                index,
                name: info.name.clone(),
                path: path.to_path_buf(),
            });
            plugin(info, capabilities, table)
        })
        .collect())
}

/// An ELF file must hold everything its headers point into. The loader maps the file, and
/// touching a mapped page past the end of a truncated file kills the process with SIGBUS
/// instead of returning an error, so a cut-off library is refused before it is opened. Files
/// that are not ELF are left to the loader, which refuses them with an error of its own.
fn check_elf_extents(path: &Path) -> Result<(), String> {
    use std::io::{Read, Seek, SeekFrom};
    let mut file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let len = file.metadata().map_err(|e| e.to_string())?.len();
    let mut ident = [0u8; 64];
    let n = file.read(&mut ident).map_err(|e| e.to_string())?;
    if n < 16 || &ident[..4] != b"\x7fELF" {
        return Ok(());
    }
    let wide = match ident[4] {
        1 => false,
        2 => true,
        c => return Err(format!("unknown ELF class {c}")),
    };
    let big = match ident[5] {
        1 => false,
        2 => true,
        d => return Err(format!("unknown ELF byte order {d}")),
    };
    let header_len = if wide { 64 } else { 52 };
    if n < header_len {
        return Err(format!("the file ends inside its ELF header ({len} bytes)"));
    }
    let read = |bytes: &[u8], at: usize, size: usize| -> u64 {
        let b = &bytes[at..at + size];
        let mut v = 0u64;
        for i in 0..size {
            let byte = if big { b[i] } else { b[size - 1 - i] };
            v = v << 8 | byte as u64;
        }
        v
    };
    let word = if wide { 8 } else { 4 };
    // after e_ident (16), e_type, e_machine (2 each), e_version (4) and e_entry (a word):
    // e_phoff, e_shoff, e_flags (4), e_ehsize (2), then e_phentsize, e_phnum, e_shentsize,
    // e_shnum (2 each)
    let (phoff, shoff) = (
        read(&ident, 24 + word, word),
        read(&ident, 24 + 2 * word, word),
    );
    let at16 = 24 + 3 * word + 4 + 2;
    let (phentsize, phnum) = (read(&ident, at16, 2), read(&ident, at16 + 2, 2));
    let (shentsize, shnum) = (read(&ident, at16 + 4, 2), read(&ident, at16 + 6, 2));
    let table = |what: &str, off: u64, entsize: u64, num: u64| -> Result<Vec<u8>, String> {
        let size = entsize * num;
        if off.checked_add(size).is_none_or(|end| end > len) {
            return Err(format!(
                "its {what} table ({num} entries at byte {off}) lies beyond the end of the \
                 {len}-byte file: the file is truncated"
            ));
        }
        let mut buf = vec![0u8; size as usize];
        let mut f = &file;
        f.seek(SeekFrom::Start(off)).map_err(|e| e.to_string())?;
        f.read_exact(&mut buf).map_err(|e| e.to_string())?;
        Ok(buf)
    };
    let segments = table("program header", phoff, phentsize, phnum)?;
    for (i, ph) in segments.chunks(phentsize.max(1) as usize).enumerate() {
        if ph.len() < if wide { 56 } else { 32 } {
            return Err("malformed program headers".into());
        }
        // p_offset and p_filesz
        let (offset, filesz) = if wide {
            (read(ph, 8, 8), read(ph, 32, 8))
        } else {
            (read(ph, 4, 4), read(ph, 16, 4))
        };
        if offset.checked_add(filesz).is_none_or(|end| end > len) {
            return Err(format!(
                "segment {i} (bytes {offset}..{}) lies beyond the end of the {len}-byte file: \
                 the file is truncated",
                offset.saturating_add(filesz)
            ));
        }
    }
    if shoff != 0 {
        table("section header", shoff, shentsize, shnum)?;
    }
    Ok(())
}

/// Checks what an entry point returned: version, table size, then every table's kind,
/// functions and strings. Returns each table's info and address.
///
/// # Safety
/// `lib_ptr` is null or points to a `PluginLibrary` whose first two fields are readable; when
/// those match this ABI, the whole library and its tables must be valid.
unsafe fn check(
    lib_ptr: *const PluginLibrary,
    path: &Path,
) -> Result<Vec<(PluginInfo, Capabilities, *const PluginTable)>, String> {
    let at = path.display();
    if lib_ptr.is_null() {
        return Err(format!(
            "{at}: the plugin's entry point failed (it panicked while listing its plugins)"
        ));
    }
    // The first two fields are fixed in every ABI version: read them before anything else.
    let (version, table_size) = {
        let head = lib_ptr as *const u32;
        (head.read(), head.add(1).read())
    };
    if version != abi::ABI_VERSION {
        return Err(format!(
            "{at}: plugin ABI version {version}, but this hairloop loads version {}: rebuild \
             the plugin against hairloop-api {}",
            abi::ABI_VERSION,
            env!("CARGO_PKG_VERSION")
        ));
    }
    let expected = std::mem::size_of::<PluginTable>();
    if table_size as usize != expected {
        return Err(format!(
            "{at}: plugin table size {table_size} bytes, expected {expected} for ABI version {}",
            abi::ABI_VERSION
        ));
    }
    let header: &PluginLibrary = &*lib_ptr;
    if header.count == 0 || header.tables.is_null() {
        return Err(format!("{at}: the library exports no plugins"));
    }
    let tables = abi::slice(header.tables, header.count);
    let mut out = Vec::new();
    for t in tables {
        let name = text(t.name, "name", path)?;
        let Some(kind) = abi::kind_of_code(t.kind) else {
            return Err(format!(
                "{at}: plugin `{name}` has the unknown stage kind code {} (known: {})",
                t.kind,
                StageKind::ALL
                    .iter()
                    .map(|k| format!("{} = {k}", abi::kind_code(*k)))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        };
        if !abi::loadable(kind) {
            return Err(format!(
                "{at}: plugin `{name}` has the stage kind `{kind}`, which cannot be loaded from a \
                 shared library (ABI version {} loads segmenter, aligner, orientation, selector \
                 and arm plugins)",
                abi::ABI_VERSION
            ));
        }
        let present = match kind {
            StageKind::Segmenter => {
                t.segmenter.segment.is_some() && t.segmenter.free_mask.is_some()
            }
            StageKind::Aligner => t.aligner.align.is_some(),
            StageKind::Orientation => {
                t.orientation.extract.is_some() && t.orientation.free_field.is_some()
            }
            StageKind::Selector => {
                t.selector.select.is_some() && t.selector.free_selections.is_some()
            }
            _ => t.arm.execute.is_some() && t.arm.stop.is_some(),
        };
        if !present {
            return Err(format!(
                "{at}: plugin `{name}` has the stage kind `{kind}` but its table lacks the \
                 {kind} functions"
            ));
        }
        if name.is_empty() {
            return Err(format!("{at}: a plugin has an empty name"));
        }
        let (options, capabilities) = option_docs(&text(t.options_doc, "option docs", path)?)
            .ok_or_else(|| format!("{at}: plugin `{name}`: malformed option docs"))?;
        let info = PluginInfo {
            name,
            kind,
            description: text(t.description, "description", path)?,
            version: text(t.version, "version", path)?,
            options,
        };
        out.push((info, capabilities, t as *const PluginTable));
    }
    Ok(out)
}

fn plugin(info: PluginInfo, capabilities: Capabilities, table: Arc<Table>) -> Plugin {
    let v = table.clone();
    let validate = Arc::new(move |o: &toml::Table| v.validate(o));
    macro_rules! make {
        ($variant:ident, $trait:ident) => {
            Factory::$variant(Arc::new(move |o: &toml::Table, ctx: &StageContext| {
                let stage = table.create(o, ctx)?;
                let stage: Box<dyn $trait> = Box::new(Dyn {
                    table: table.clone(),
                    stage,
                });
                Ok(stage)
            }))
        };
    }
    let factory = match info.kind {
        StageKind::Segmenter => make!(Segmenter, Segmenter),
        StageKind::Aligner => make!(Aligner, Aligner),
        StageKind::Orientation => make!(Orientation, OrientationExtractor),
        StageKind::Selector => make!(Selector, StrandSelector),
        _ => make!(Arm, Arm),
    };
    Plugin {
        info,
        validate,
        factory,
        capabilities,
        capabilities_for: None,
    }
}

/// The library of `hairloop-opencv`'s stages (`plugins/opencv`), built with the runner.
pub const OPENCV_LIBRARY: &str = "hairloop_opencv";

/// How what the runner's feature `opencv` builds (that library, `hairloop-calibrate`) is got
/// when it is missing.
pub(crate) const OPENCV_FEATURE_HINT: &str = "it is built with hairloop's default feature \
    `opencv`, which scripts/main.sh leaves out: `bash scripts/setup.sh` (installs OpenCV and \
    clang), then `cargo build -p hairloop` (with `--release` for target/release)";

/// Where a library built with this executable is: beside it (an installed copy), or in cargo's
/// `deps/` folder beside it (`target/<profile>/hairloop`) or next to it (test and bench
/// binaries live in `deps/`, examples in `examples/`).
fn bundled_path(library: &str) -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot tell where hairloop is: {e}"))?;
    let dir = exe.parent().unwrap_or(Path::new("."));
    let file = format!(
        "{}{library}{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    // cargo's own copy first: a file beside the executable may be left from another build
    let mut places = vec![dir.join("deps"), dir.to_path_buf()];
    places.extend(dir.parent().map(|p| p.join("deps")));
    places
        .iter()
        .map(|d| d.join(&file))
        .find(|p| p.is_file())
        .ok_or_else(|| {
            format!(
                "{file}, the library these stages are built from, is not beside {} (looked in \
                 {}): {OPENCV_FEATURE_HINT}",
                exe.display(),
                places
                    .iter()
                    .map(|d| d.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
}

/// Plugins registered from their declarations (names, options and their checks, capabilities)
/// and built from the plugin library `library` that ships with this executable, loaded the
/// first time one of them is built — so that a process that builds none of them never loads
/// the library, nor what it links (OpenCV's libraries: ~11 ms at every start).
pub fn deferred(declared: Vec<Plugin>, library: &'static str) -> Vec<Plugin> {
    let loaded: Arc<OnceLock<Result<Vec<Plugin>, String>>> = Arc::new(OnceLock::new());
    declared
        .into_iter()
        .map(|d| {
            let (kind, name) = (d.info.kind, d.info.name.clone());
            let loaded = loaded.clone();
            let built = Arc::new(move || -> Result<Factory, StageError> {
                let plugins = loaded
                    .get_or_init(|| load(&bundled_path(library)?))
                    .as_ref()
                    .map_err(|e| StageError::runtime(e.clone()))?;
                plugins
                    .iter()
                    .find(|p| p.info.kind == kind && p.info.name == name)
                    .map(|p| p.factory.clone())
                    .ok_or_else(|| {
                        StageError::runtime(format!(
                            "{kind} `{name}`: the library {library} does not provide it (a copy \
                             from another build of hairloop?)"
                        ))
                    })
            });
            macro_rules! forward {
                ($variant:ident) => {
                    Factory::$variant(Arc::new(move |o: &toml::Table, ctx: &StageContext| {
                        match built()? {
                            Factory::$variant(make) => make(o, ctx),
                            _ => unreachable!("`load` checks each table's kind"),
                        }
                    }))
                };
            }
            let factory = match d.factory {
                Factory::World(_) => forward!(World),
                Factory::Segmenter(_) => forward!(Segmenter),
                Factory::Aligner(_) => forward!(Aligner),
                Factory::Orientation(_) => forward!(Orientation),
                Factory::Selector(_) => forward!(Selector),
                Factory::Arm(_) => forward!(Arm),
            };
            Plugin { factory, ..d }
        })
        .collect()
}

/// Loads libraries into a registry: their plugins are added after the ones it has; a name
/// already registered for the same stage kind (built-in or from another library) is an error.
pub fn add_to(registry: &mut crate::registry::Registry, path: &Path) -> Result<usize, String> {
    let plugins = load(path)?;
    for (i, p) in plugins.iter().enumerate() {
        let (kind, name) = (p.info.kind, &p.info.name);
        let twice = plugins[..i]
            .iter()
            .any(|q| q.info.kind == kind && &q.info.name == name);
        if registry.get(kind, name).is_some() || twice {
            return Err(format!(
                "{}: plugin {kind} `{name}` clashes with another {kind} of that name already \
                 registered (built-in or from another library): plugin names must be unique",
                path.display()
            ));
        }
    }
    let n = plugins.len();
    for p in plugins {
        registry.add(p)?;
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    //! The checks of an entry point's tables, on tables made here (the error cases that need
    //! a real library file are in `tests/suite/dynamic_plugins.rs`).
    use super::*;
    use hairloop_api::abi::{
        AlignerCalls, ArmCalls, Buf, Context, Handle, OrientationCalls, SegmenterCalls,
        SelectorCalls,
    };

    unsafe extern "C" fn free_string(_: Buf<u8>) {}
    unsafe extern "C" fn validate(_: usize, _: Str, _: *mut ErrorOut) -> u32 {
        status::OK
    }
    unsafe extern "C" fn create(
        _: usize,
        _: Str,
        _: *const Context,
        _: *mut Handle,
        _: *mut ErrorOut,
    ) -> u32 {
        status::OK
    }
    unsafe extern "C" fn destroy(_: Handle) {}
    unsafe extern "C" fn stop(_: Handle, _: *mut ErrorOut) -> u32 {
        status::OK
    }

    fn table(kind: u32, name: &'static str) -> PluginTable {
        PluginTable {
            kind,
            name: Str::new(name),
            description: Str::new("d"),
            version: Str::new("1"),
            options_doc: Str::new("[[option]]\nkey = \"k\"\ndefault = \"1\"\ndoc = \"a key\"\n"),
            free_string,
            validate,
            create,
            destroy,
            orientation: OrientationCalls {
                extract: None,
                free_field: None,
            },
            selector: SelectorCalls {
                select: None,
                free_selections: None,
            },
            arm: ArmCalls {
                execute: None,
                stop: Some(stop),
            },
            segmenter: SegmenterCalls {
                segment: None,
                free_mask: None,
            },
            aligner: AlignerCalls { align: None },
        }
    }

    fn checked(tables: &[PluginTable], table_size: u32) -> Result<Vec<PluginInfo>, String> {
        let lib = PluginLibrary {
            abi_version: abi::ABI_VERSION,
            table_size,
            count: tables.len(),
            tables: tables.as_ptr(),
        };
        unsafe { check(&lib, Path::new("lib.so")) }
            .map(|v| v.into_iter().map(|(info, _, _)| info).collect())
    }

    const SIZE: u32 = std::mem::size_of::<PluginTable>() as u32;

    #[test]
    fn a_wrong_table_size_is_refused() {
        let e = checked(&[table(abi::kind::ARM, "a")], SIZE - 8).unwrap_err();
        assert!(
            e.contains(&format!("table size {} bytes, expected {SIZE}", SIZE - 8)),
            "{e}"
        );
    }

    #[test]
    fn an_unknown_kind_or_missing_functions_are_refused() {
        let e = checked(&[table(99, "odd")], SIZE).unwrap_err();
        assert!(
            e.contains("`odd` has the unknown stage kind code 99"),
            "{e}"
        );
        // an arm table without `execute`
        let e = checked(&[table(abi::kind::ARM, "half")], SIZE).unwrap_err();
        assert!(
            e.contains("`half` has the stage kind `arm` but its table lacks the arm functions"),
            "{e}"
        );
        let e = checked(&[table(abi::kind::SEGMENTER, "cut")], SIZE).unwrap_err();
        assert!(
            e.contains("`cut` has the stage kind `segmenter` but"),
            "{e}"
        );
        let e = checked(&[table(abi::kind::WORLD, "w")], SIZE).unwrap_err();
        assert!(e.contains("`world`, which cannot be loaded"), "{e}");
        let e = checked(&[], SIZE).unwrap_err();
        assert!(e.contains("exports no plugins"), "{e}");
        let e = unsafe { check(std::ptr::null(), Path::new("lib.so")) }.unwrap_err();
        assert!(e.contains("entry point failed"), "{e}");
    }

    #[test]
    fn a_good_table_gives_its_info_and_option_docs() {
        unsafe extern "C" fn execute(
            _: Handle,
            _: *const abi::TrajectoryView,
            _: *mut abi::ExecutionOut,
            _: *mut ErrorOut,
        ) -> u32 {
            status::OK
        }
        let mut t = table(abi::kind::ARM, "fine");
        t.arm.execute = Some(execute);
        let infos = checked(&[t], SIZE).unwrap();
        assert_eq!(infos[0].name, "fine");
        assert_eq!(infos[0].kind, StageKind::Arm);
        assert_eq!(infos[0].options, vec![OptionDoc::new("k", "1", "a key")]);
    }

    #[test]
    fn capabilities_come_with_the_option_docs() {
        let (docs, caps) = option_docs(
            "[[option]]\nkey = \"k\"\ndefault = \"1\"\ndoc = \"d\"\n\
             [capabilities]\nscene = \"physical\"\nexclusive_device = true\n",
        )
        .unwrap();
        assert_eq!(docs.len(), 1);
        assert_eq!(caps, Capabilities::scene("physical").exclusive());
        // a library written before capabilities existed declares none
        assert_eq!(option_docs("").unwrap().1, Capabilities::default());
        // a misspelt capability is malformed, not ignored
        assert!(option_docs("[capabilities]\nscen = \"sim\"\n").is_none());
    }
}
