//! The C ABI of dynamic plugins: what a shared library exports so the runner can load stage
//! implementations from it (see PLUGINS.md at the repository root).
//!
//! A plugin library exports one symbol, [`ENTRY_SYMBOL`], an `extern "C"` function returning
//! a [`PluginLibrary`]: the ABI version, the size of a [`PluginTable`], and one table per
//! plugin. Everything that crosses the boundary is plain data: `#[repr(C)]` structs, pointers
//! with lengths, image buffers with their dimensions, points as `f64` pairs, and options and
//! small settings as TOML text. Memory is freed by the side that allocated it: the runner
//! lends its buffers for the duration of a call; what a plugin returns ([`Buf`]s) is given
//! back to the plugin's `free_*` functions.
//!
//! Plugin authors do not write any of this by hand: implement the ordinary stage trait, write
//! a `plugins() -> Vec<Plugin>` function as a built-in plugin does, and invoke
//! [`export_plugins!`](crate::export_plugins). The generated functions catch panics
//! (an unwinding panic across `extern "C"` would abort the process) and turn them into
//! errors.
//!
//! Rules of version 3 (version 2 loaded no segmenter or aligner; version 1 carried only the
//! target's root hint to a selector):
//! - [`ABI_VERSION`] changes whenever any type in this module changes; the runner refuses a
//!   library with another version, or whose `table_size` is not `size_of::<PluginTable>()`.
//! - Stage kinds that can be loaded: segmenter, aligner, orientation, selector, arm. (A world
//!   is built-in only.) A segmenter or an aligner sees an [`ObservationView`]: what a camera
//!   gives — colour, depth, intrinsics, landmarks, a supplied mask — never the simulator's
//!   ground truth or root hint.
//! - A plugin's functions may be called from several threads at once on different handles,
//!   and a handle may move between threads (the stage traits require `Send`).
//! - Not forwarded to a plugin's [`StageContext`](crate::StageContext): the cancel flag (the
//!   runner still checks it between stages) and the world's shared state (so an arm loaded
//!   from a library cannot act on the simulator's hair).

use crate::StageKind;
use std::ffi::c_void;

/// Version of this ABI. A library built against another version is refused.
pub const ABI_VERSION: u32 = 3;

/// The symbol a plugin library exports: an [`EntryFn`]. Its name carries no version, so a
/// library built for another ABI version is recognised and reported as such.
pub const ENTRY_SYMBOL: &str = "hairloop_plugin_entry";

/// The entry point's type. It returns null when the plugin failed to start (e.g. panicked
/// while building its plugin list).
pub type EntryFn = unsafe extern "C" fn() -> *const PluginLibrary;

/// What the entry point returns; lives as long as the library is loaded.
#[repr(C)]
pub struct PluginLibrary {
    /// [`ABI_VERSION`] of the `hairloop-api` the library was built with. Always the first field.
    pub abi_version: u32,
    /// `size_of::<PluginTable>()` in the library. Always the second field.
    pub table_size: u32,
    /// Number of tables at `tables`.
    pub count: usize,
    pub tables: *const PluginTable,
}

/// Stage kind codes in [`PluginTable::kind`].
pub mod kind {
    pub const WORLD: u32 = 1;
    pub const SEGMENTER: u32 = 2;
    pub const ALIGNER: u32 = 3;
    pub const ORIENTATION: u32 = 4;
    pub const SELECTOR: u32 = 5;
    pub const ARM: u32 = 6;
}

/// The code of a stage kind.
pub fn kind_code(k: StageKind) -> u32 {
    match k {
        StageKind::World => kind::WORLD,
        StageKind::Segmenter => kind::SEGMENTER,
        StageKind::Aligner => kind::ALIGNER,
        StageKind::Orientation => kind::ORIENTATION,
        StageKind::Selector => kind::SELECTOR,
        StageKind::Arm => kind::ARM,
    }
}

/// The stage kind of a code, if it is one.
pub fn kind_of_code(code: u32) -> Option<StageKind> {
    StageKind::ALL.into_iter().find(|k| kind_code(*k) == code)
}

/// Whether a stage kind can be loaded from a library in this ABI version.
pub fn loadable(k: StageKind) -> bool {
    k != StageKind::World
}

/// What a call returns; on anything but [`status::OK`] the call's [`ErrorOut`] is filled.
pub mod status {
    pub const OK: u32 = 0;
    /// `StageError::Options`: `key` is the option's path.
    pub const OPTIONS: u32 = 1;
    /// `StageError::Input`.
    pub const INPUT: u32 = 2;
    /// `StageError::Runtime`.
    pub const RUNTIME: u32 = 3;
    /// `StageError::Interrupted`.
    pub const INTERRUPTED: u32 = 4;
    /// The plugin panicked; `message` is the panic's message.
    pub const PANIC: u32 = 5;
}

/// Borrowed bytes (usually UTF-8 text), valid for the duration of a call — or, in a
/// [`PluginTable`], as long as the library is loaded.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct Str {
    pub ptr: *const u8,
    pub len: usize,
}

impl Str {
    pub const EMPTY: Str = Str {
        ptr: std::ptr::null(),
        len: 0,
    };

    pub fn new(s: &str) -> Str {
        Str {
            ptr: s.as_ptr(),
            len: s.len(),
        }
    }

    /// # Safety
    /// `ptr` must point to `len` readable bytes that outlive `'a` (or `len` must be 0).
    pub unsafe fn as_bytes<'a>(&self) -> &'a [u8] {
        slice(self.ptr, self.len)
    }

    /// The text, or `None` when it is not UTF-8.
    ///
    /// # Safety
    /// As [`Str::as_bytes`].
    pub unsafe fn to_str<'a>(&self) -> Option<&'a str> {
        std::str::from_utf8(self.as_bytes()).ok()
    }
}

/// A buffer allocated by the plugin (a `Vec<T>` taken apart) and owned by whoever holds it;
/// it goes back to the plugin's `free_*` functions, never to the runner's allocator.
#[repr(C)]
#[derive(Debug)]
pub struct Buf<T> {
    pub ptr: *mut T,
    pub len: usize,
    pub cap: usize,
}

impl<T> Buf<T> {
    pub const fn empty() -> Self {
        Buf {
            ptr: std::ptr::null_mut(),
            len: 0,
            cap: 0,
        }
    }

    pub fn from_vec(v: Vec<T>) -> Self {
        let mut v = std::mem::ManuallyDrop::new(v);
        Buf {
            ptr: v.as_mut_ptr(),
            len: v.len(),
            cap: v.capacity(),
        }
    }

    /// # Safety
    /// The buffer must come from [`Buf::from_vec`] in this same binary, and not be used after.
    pub unsafe fn into_vec(self) -> Vec<T> {
        if self.ptr.is_null() {
            Vec::new()
        } else {
            Vec::from_raw_parts(self.ptr, self.len, self.cap)
        }
    }

    /// # Safety
    /// `ptr` must point to `len` initialised values that outlive `'a` (or `len` must be 0).
    pub unsafe fn as_slice<'a>(&self) -> &'a [T] {
        slice(self.ptr, self.len)
    }
}

/// A slice from a pointer and a length; empty for a null pointer or length 0.
///
/// # Safety
/// Unless `len` is 0 or `ptr` null, `ptr` must point to `len` initialised values outliving `'a`.
pub unsafe fn slice<'a, T>(ptr: *const T, len: usize) -> &'a [T] {
    if len == 0 || ptr.is_null() {
        &[]
    } else {
        std::slice::from_raw_parts(ptr, len)
    }
}

/// Filled by the plugin when a call fails. Both strings go back through `free_string`.
#[repr(C)]
#[derive(Debug)]
pub struct ErrorOut {
    /// For [`status::OPTIONS`]: the option's key path; else empty.
    pub key: Buf<u8>,
    pub message: Buf<u8>,
}

impl ErrorOut {
    pub const fn empty() -> Self {
        ErrorOut {
            key: Buf::empty(),
            message: Buf::empty(),
        }
    }
}

/// What a stage is built with besides its options (see `StageContext`).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct Context {
    pub seed: u64,
    /// UTF-8 path of the experiment file's folder.
    pub base_dir: Str,
    /// UTF-8 path of the trial's own folder; only meaningful when `has_output_dir` is 1.
    pub output_dir: Str,
    pub has_output_dir: u8,
}

/// A point or vector in image pixels.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Point {
    pub x: f64,
    pub y: f64,
}

/// A range of elements of another array.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Span {
    pub start: usize,
    pub len: usize,
}

/// A borrowed row-major grid of `f32`: `width × height` values.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct GridF32 {
    pub ptr: *const f32,
    pub width: usize,
    pub height: usize,
}

/// A borrowed row-major mask: `width × height` bytes, 1 = inside, 0 = outside.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct GridU8 {
    pub ptr: *const u8,
    pub width: usize,
    pub height: usize,
}

/// A borrowed orientation field.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct FieldView {
    pub angle: GridF32,
    pub confidence: GridF32,
    pub directed: u8,
}

/// The input of `extract`: an 8-bit RGB image (`3 × width × height` bytes, row-major,
/// R G B per pixel) and the hair mask of the same size.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct ImageView {
    pub rgb: *const u8,
    pub width: usize,
    pub height: usize,
    pub mask: GridU8,
}

/// The output of `extract`, allocated by the plugin and freed by its `free_field`.
#[repr(C)]
#[derive(Debug)]
pub struct FieldOut {
    pub width: usize,
    pub height: usize,
    pub directed: u8,
    /// `width × height` angles, radians.
    pub angle: Buf<f32>,
    /// `width × height` confidences in [0, 1].
    pub confidence: Buf<f32>,
}

impl FieldOut {
    pub const fn empty() -> Self {
        FieldOut {
            width: 0,
            height: 0,
            directed: 0,
            angle: Buf::empty(),
            confidence: Buf::empty(),
        }
    }
}

/// A borrowed observation, as a segmenter or an aligner sees it (see the module's rules).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct ObservationView {
    /// `3 × width × height` bytes, row-major, R G B per pixel.
    pub rgb: *const u8,
    pub width: usize,
    pub height: usize,
    /// Metres along the optical axis, `width × height`; 0 = no reading.
    pub depth: GridF32,
    /// `fx, fy, cx, cy` in pixels, for the `width × height` image.
    pub intrinsics: [f64; 4],
    /// 1 when the frame has landmarks: then `landmarks` is their TOML, one `name = [x, y]`
    /// per point, in pixels.
    pub has_landmarks: u8,
    pub landmarks: Str,
    /// 1 when the frame came with its own hair mask (`Observation::supplied_mask`).
    pub has_supplied_mask: u8,
    pub supplied_mask: GridU8,
}

/// The mask a segmenter returns, allocated by the plugin and freed by its `free_mask`:
/// `width × height` bytes, row-major, non-zero = hair.
#[repr(C)]
#[derive(Debug)]
pub struct MaskOut {
    pub width: usize,
    pub height: usize,
    pub data: Buf<u8>,
}

impl MaskOut {
    pub const fn empty() -> Self {
        MaskOut {
            width: 0,
            height: 0,
            data: Buf::empty(),
        }
    }
}

/// The similarity an aligner returns: a pixel `p` of the target goes to
/// `scale · R p + translation`, `R` the rotation by the unit complex number
/// `rotation` = (cos, sin) (passed as such, so the angle is not recomputed on either side).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SimilarityOut {
    pub scale: f64,
    pub rotation: [f64; 2],
    pub translation: [f64; 2],
}

/// A current strand: its points (root first) in [`SelectionView::points`].
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct CandidateView {
    pub points: Span,
    pub region: usize,
    pub region_score: f64,
}

/// Root hint codes in [`RootHintView::kind`].
pub mod root_hint {
    /// The upper end is the root.
    pub const UP: u32 = 0;
    /// The end nearer `root_toward` is the root.
    pub const TOWARD: u32 = 1;
    /// `root_map`: smaller is nearer the root.
    pub const MAP: u32 = 2;
}

/// A [`RootHint`](crate::RootHint): `toward` is read for [`root_hint::TOWARD`], `map` for
/// [`root_hint::MAP`].
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct RootHintView {
    pub kind: u32,
    pub toward: Point,
    pub map: GridF32,
}

/// The input of `select` (the plain data of `SelectionInput`).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct SelectionView {
    pub current: FieldView,
    pub current_mask: GridU8,
    pub target: FieldView,
    pub target_mask: GridU8,
    /// Difference values (NaN where nothing counts).
    pub difference: GridF32,
    pub difference_score: f64,
    pub difference_directed: u8,
    pub difference_mismatched: usize,
    /// The significant-difference regions' pixels.
    pub regions: GridU8,
    /// Points of every candidate strand.
    pub points: *const Point,
    pub point_count: usize,
    pub candidates: *const CandidateView,
    pub candidate_count: usize,
    pub current_root_hint: RootHintView,
    pub target_root_hint: RootHintView,
    pub count: usize,
    pub seed: u64,
    /// `TraceParams` as TOML.
    pub trace: Str,
}

/// One selection in a [`SelectionsOut`].
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SelectionOut {
    pub root: Point,
    /// Index of the path in [`SelectionsOut::strands`].
    pub path: usize,
    /// Region rank, or -1 for none.
    pub region: i64,
    pub cluster_size: usize,
    pub fallback: u8,
    /// Ranges of [`SelectionsOut::strands`].
    pub considered: Span,
    pub cluster: Span,
}

/// The output of `select`, allocated by the plugin and freed by its `free_selections`.
#[repr(C)]
#[derive(Debug)]
pub struct SelectionsOut {
    pub selections: Buf<SelectionOut>,
    /// Every strand (paths, considered, cluster members) as a range of `points`.
    pub strands: Buf<Span>,
    pub points: Buf<Point>,
}

impl SelectionsOut {
    pub const fn empty() -> Self {
        SelectionsOut {
            selections: Buf::empty(),
            strands: Buf::empty(),
            points: Buf::empty(),
        }
    }
}

/// A rigid pose: translation (metres) and unit quaternion `[i, j, k, w]`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PoseC {
    pub translation: [f64; 3],
    pub rotation: [f64; 4],
}

/// Phase codes in [`WaypointC::phase`]: approach, contact, retreat.
pub mod phase {
    pub const APPROACH: u32 = 0;
    pub const CONTACT: u32 = 1;
    pub const RETREAT: u32 = 2;
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WaypointC {
    pub camera: PoseC,
    pub base: PoseC,
    pub phase: u32,
}

/// The input of `execute`.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct TrajectoryView {
    pub waypoints: *const WaypointC,
    pub count: usize,
    pub speed: f64,
    pub stroke: usize,
}

/// The output of `execute`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ExecutionOut {
    pub waypoints_done: usize,
    pub seconds: f64,
}

/// An opaque stage built by `create`, destroyed by `destroy`.
pub type Handle = *mut c_void;

/// Segmenter calls (present when `kind` is [`kind::SEGMENTER`]).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct SegmenterCalls {
    pub segment: Option<
        unsafe extern "C" fn(Handle, *const ObservationView, *mut MaskOut, *mut ErrorOut) -> u32,
    >,
    pub free_mask: Option<unsafe extern "C" fn(*mut MaskOut)>,
}

/// Aligner calls (present when `kind` is [`kind::ALIGNER`]): the target's observation, then
/// the current one.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct AlignerCalls {
    pub align: Option<
        unsafe extern "C" fn(
            Handle,
            *const ObservationView,
            *const ObservationView,
            *mut SimilarityOut,
            *mut ErrorOut,
        ) -> u32,
    >,
}

/// Orientation extractor calls (present when `kind` is [`kind::ORIENTATION`]).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct OrientationCalls {
    pub extract:
        Option<unsafe extern "C" fn(Handle, *const ImageView, *mut FieldOut, *mut ErrorOut) -> u32>,
    pub free_field: Option<unsafe extern "C" fn(*mut FieldOut)>,
}

/// Strand selector calls (present when `kind` is [`kind::SELECTOR`]).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct SelectorCalls {
    pub select: Option<
        unsafe extern "C" fn(
            Handle,
            *const SelectionView,
            *mut SelectionsOut,
            *mut ErrorOut,
        ) -> u32,
    >,
    pub free_selections: Option<unsafe extern "C" fn(*mut SelectionsOut)>,
}

/// Arm calls (present when `kind` is [`kind::ARM`]).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct ArmCalls {
    pub execute: Option<
        unsafe extern "C" fn(
            Handle,
            *const TrajectoryView,
            *mut ExecutionOut,
            *mut ErrorOut,
        ) -> u32,
    >,
    pub stop: Option<unsafe extern "C" fn(Handle, *mut ErrorOut) -> u32>,
}

/// One plugin of a library.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct PluginTable {
    /// A [`kind`] code.
    pub kind: u32,
    /// UTF-8, valid while the library is loaded.
    pub name: Str,
    pub description: Str,
    pub version: Str,
    /// The option docs as TOML: `[[option]]` tables with `key`, `default` and `doc` strings,
    /// and an optional `[capabilities]` table (`Capabilities`: `scene`, `exclusive_device`;
    /// absent = none, which is also what a library written before it declares).
    pub options_doc: Str,
    /// Frees a string the plugin returned (error keys and messages).
    pub free_string: unsafe extern "C" fn(Buf<u8>),
    /// Checks options (TOML text) without building anything. The first argument is the
    /// table's index in its library.
    pub validate: unsafe extern "C" fn(usize, Str, *mut ErrorOut) -> u32,
    /// Builds a stage from options (TOML text); writes its handle.
    pub create: unsafe extern "C" fn(usize, Str, *const Context, *mut Handle, *mut ErrorOut) -> u32,
    /// Drops a stage built by `create`.
    pub destroy: unsafe extern "C" fn(Handle),
    pub orientation: OrientationCalls,
    pub selector: SelectorCalls,
    pub arm: ArmCalls,
    pub segmenter: SegmenterCalls,
    pub aligner: AlignerCalls,
}

/// Exports a library's plugins through the C ABI: give it a function returning
/// `Vec<hairloop_api::Plugin>` (the same list a built-in crate's `plugins()` returns).
///
/// ```ignore
/// hairloop_api::export_plugins!(plugins);
/// ```
///
/// It defines the entry symbol [`ENTRY_SYMBOL`]; a binary must not link two crates that
/// invoke it (put the invocation behind a cargo feature if the crate is also used as an rlib
/// next to another plugin).
#[macro_export]
macro_rules! export_plugins {
    ($plugins:path) => {
        /// The hairloop plugin entry point (generated by `hairloop_api::export_plugins!`).
        #[unsafe(no_mangle)]
        pub extern "C" fn hairloop_plugin_entry() -> *const $crate::abi::PluginLibrary {
            $crate::abi::guest::entry($plugins)
        }
    };
}

pub mod guest;
pub use guest::{pose_c, pose_of};
