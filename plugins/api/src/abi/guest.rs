//! The plugin side of the ABI: the `extern "C"` functions [`export_plugins!`](crate::export_plugins)
//! puts in a library's tables. Each one catches panics and turns them into errors.

use super::*;
use crate::camera::{Intrinsics, Landmarks};
use crate::compare::{CurrentAndTarget, HairView};
use crate::grid::{Grid, Mask};
use crate::observation::Observation;
use crate::observation::RootHint;
use crate::options::StageError;
use crate::orientation::{DifferenceMap, OrientationField};
use crate::stage::{
    Aligner, Arm, CurrentStrand, Factory, OrientationExtractor, Plugin, Segmenter, SelectionInput,
    StageContext, StrandSelector,
};
use crate::strand::Strand;
use crate::trace::TraceParams;
use crate::trajectory::{Phase, Pose, Trajectory, Waypoint};
use crate::Vec2;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, OnceLock};

struct Guest {
    plugins: Vec<Plugin>,
    _docs: Vec<String>,
    tables: Vec<PluginTable>,
    library: PluginLibrary,
}

// The raw pointers point into `plugins`, `_docs` and `tables`, which never change after
// the guest is built; the plugins themselves are `Send + Sync`.
unsafe impl Send for Guest {}
unsafe impl Sync for Guest {}

static GUEST: OnceLock<Guest> = OnceLock::new();

/// The body of the entry point: builds the tables once. Null when `plugins` panics.
pub fn entry(plugins: fn() -> Vec<Plugin>) -> *const PluginLibrary {
    install_panic_hook();
    match catch_unwind(|| GUEST.get_or_init(|| build(plugins())) as *const Guest) {
        Ok(g) => unsafe { &(*g).library as *const PluginLibrary },
        Err(_) => std::ptr::null(),
    }
}

fn options_doc(p: &Plugin) -> String {
    let options: Vec<toml::Value> = p
        .info
        .options
        .iter()
        .map(|o| {
            let mut t = toml::Table::new();
            t.insert("key".into(), o.key.clone().into());
            t.insert("default".into(), o.default.clone().into());
            t.insert("doc".into(), o.doc.clone().into());
            toml::Value::Table(t)
        })
        .collect();
    let mut t = toml::Table::new();
    t.insert("option".into(), toml::Value::Array(options));
    if let Ok(toml::Value::Table(c)) = toml::Value::try_from(&p.capabilities) {
        t.insert("capabilities".into(), toml::Value::Table(c));
    }
    toml::to_string(&t).unwrap_or_default()
}

fn build(plugins: Vec<Plugin>) -> Guest {
    let docs: Vec<String> = plugins.iter().map(options_doc).collect();
    let tables: Vec<PluginTable> = plugins
        .iter()
        .zip(&docs)
        .map(|(p, doc)| PluginTable {
            kind: kind_code(p.info.kind),
            name: Str::new(&p.info.name),
            description: Str::new(&p.info.description),
            version: Str::new(&p.info.version),
            options_doc: Str::new(doc),
            free_string,
            validate,
            create,
            destroy,
            orientation: OrientationCalls {
                extract: Some(extract),
                free_field: Some(free_field),
            },
            selector: SelectorCalls {
                select: Some(select),
                free_selections: Some(free_selections),
            },
            arm: ArmCalls {
                execute: Some(execute),
                stop: Some(stop),
            },
            segmenter: SegmenterCalls {
                segment: Some(segment),
                free_mask: Some(free_mask),
            },
            aligner: AlignerCalls { align: Some(align) },
        })
        .collect();
    let library = PluginLibrary {
        abi_version: ABI_VERSION,
        table_size: std::mem::size_of::<PluginTable>() as u32,
        count: tables.len(),
        tables: tables.as_ptr(),
    };
    Guest {
        plugins,
        _docs: docs,
        tables,
        library,
    }
}

fn guest() -> Result<&'static Guest, StageError> {
    GUEST
        .get()
        .ok_or_else(|| StageError::runtime("plugin library used before its entry point"))
}

fn plugin(index: usize) -> Result<&'static Plugin, StageError> {
    let g = guest()?;
    debug_assert_eq!(g.plugins.len(), g.tables.len());
    g.plugins
        .get(index)
        .ok_or_else(|| StageError::runtime(format!("no plugin number {index} in this library")))
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(no message)".to_string()
    }
}

unsafe fn write_error(err: *mut ErrorOut, key: &str, message: &str) {
    if !err.is_null() {
        err.write(ErrorOut {
            key: Buf::from_vec(key.as_bytes().to_vec()),
            message: Buf::from_vec(message.as_bytes().to_vec()),
        });
    }
}

thread_local! {
    /// Inside a [`guard`]ed call: where the last panic happened (`None` outside).
    static PANIC_AT: std::cell::RefCell<Option<String>> = const { std::cell::RefCell::new(None) };
}

/// A panic inside a guarded call is not printed: its place goes into the error message.
/// Panics elsewhere (e.g. in threads a plugin starts) go to the previous hook as before.
fn install_panic_hook() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let guarded = PANIC_AT
                .try_with(|at| {
                    let mut at = at.borrow_mut();
                    if at.is_some() {
                        *at = Some(info.location().map_or_else(String::new, |l| l.to_string()));
                        true
                    } else {
                        false
                    }
                })
                .unwrap_or(false);
            if !guarded {
                previous(info);
            }
        }));
    });
}

/// Runs `f`, catching panics; fills `err` and returns the status.
fn guard(err: *mut ErrorOut, f: impl FnOnce() -> Result<(), StageError>) -> u32 {
    let outer = PANIC_AT.with(|at| at.replace(Some(String::new())));
    let result = catch_unwind(AssertUnwindSafe(f));
    let place = PANIC_AT.with(|at| at.replace(outer)).unwrap_or_default();
    let (code, key, message) = match result {
        Ok(Ok(())) => return status::OK,
        Ok(Err(StageError::Options { key, message })) => (status::OPTIONS, key, message),
        Ok(Err(StageError::Input(m))) => (status::INPUT, String::new(), m),
        Ok(Err(StageError::Runtime(m))) => (status::RUNTIME, String::new(), m),
        Ok(Err(StageError::Interrupted)) => {
            (status::INTERRUPTED, String::new(), "interrupted".into())
        }
        Err(payload) => {
            let message = panic_message(&*payload);
            let message = if place.is_empty() {
                message
            } else {
                format!("{message} (at {place})")
            };
            (status::PANIC, String::new(), message)
        }
    };
    unsafe { write_error(err, &key, &message) };
    code
}

unsafe fn text<'a>(s: Str, what: &str) -> Result<&'a str, StageError> {
    s.to_str()
        .ok_or_else(|| StageError::input(format!("{what} is not UTF-8")))
}

unsafe fn options(s: Str) -> Result<toml::Table, StageError> {
    let text = text(s, "the options text")?;
    text.parse::<toml::Table>()
        .map_err(|e| StageError::input(format!("options are not TOML: {e}")))
}

unsafe extern "C" fn free_string(s: Buf<u8>) {
    let _ = catch_unwind(AssertUnwindSafe(|| drop(s.into_vec())));
}

unsafe extern "C" fn validate(index: usize, opts: Str, err: *mut ErrorOut) -> u32 {
    guard(err, || {
        let p = plugin(index)?;
        (p.validate)(&options(opts)?)
    })
}

/// A stage built by `create`.
enum Stage {
    Segmenter(Box<dyn Segmenter>),
    Aligner(Box<dyn Aligner>),
    Orientation(Box<dyn OrientationExtractor>),
    Selector(Box<dyn StrandSelector>),
    Arm(Box<dyn Arm>),
}

unsafe extern "C" fn create(
    index: usize,
    opts: Str,
    ctx: *const Context,
    out: *mut Handle,
    err: *mut ErrorOut,
) -> u32 {
    guard(err, || {
        let p = plugin(index)?;
        let table = options(opts)?;
        let c = &*ctx;
        let ctx = StageContext {
            seed: c.seed,
            base_dir: PathBuf::from(text(c.base_dir, "base_dir")?),
            output_dir: if c.has_output_dir != 0 {
                Some(PathBuf::from(text(c.output_dir, "output_dir")?))
            } else {
                None
            },
            cancel: Arc::new(AtomicBool::new(false)),
            world_state: None,
        };
        let stage = match &p.factory {
            Factory::Segmenter(make) => Stage::Segmenter(make(&table, &ctx)?),
            Factory::Aligner(make) => Stage::Aligner(make(&table, &ctx)?),
            Factory::Orientation(make) => Stage::Orientation(make(&table, &ctx)?),
            Factory::Selector(make) => Stage::Selector(make(&table, &ctx)?),
            Factory::Arm(make) => Stage::Arm(make(&table, &ctx)?),
            other => {
                return Err(StageError::runtime(format!(
                    "a {} cannot be used through a shared library",
                    other.kind()
                )))
            }
        };
        out.write(Box::into_raw(Box::new(stage)) as Handle);
        Ok(())
    })
}

unsafe extern "C" fn destroy(handle: Handle) {
    if !handle.is_null() {
        let _ = catch_unwind(AssertUnwindSafe(|| {
            drop(Box::from_raw(handle as *mut Stage))
        }));
    }
}

unsafe fn stage<'a>(handle: Handle) -> Result<&'a mut Stage, StageError> {
    (handle as *mut Stage)
        .as_mut()
        .ok_or_else(|| StageError::runtime("null stage handle"))
}

unsafe fn mask_of(g: GridU8) -> Mask {
    let data = slice(g.ptr, g.width * g.height)
        .iter()
        .map(|&b| b != 0)
        .collect();
    Grid::from_vec(g.width, g.height, data).expect("length is width × height")
}

unsafe fn grid_of(g: GridF32) -> Grid<f32> {
    Grid::from_vec(g.width, g.height, slice(g.ptr, g.width * g.height).to_vec())
        .expect("length is width × height")
}

unsafe fn field_of(f: FieldView) -> OrientationField {
    OrientationField {
        angle: grid_of(f.angle),
        confidence: grid_of(f.confidence),
        directed: f.directed != 0,
    }
}

unsafe fn rgb_of(ptr: *const u8, width: usize, height: usize) -> crate::RgbImage {
    let bytes = slice(ptr, 3 * width * height);
    Grid::from_vec(
        width,
        height,
        bytes.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
    )
    .expect("length is width × height")
}

/// The observation a view lends (no ground truth; the root hint is the camera's, `Up`).
unsafe fn observation_of(v: &ObservationView) -> Result<Observation, StageError> {
    let [fx, fy, cx, cy] = v.intrinsics;
    let landmarks = match v.has_landmarks {
        0 => None,
        _ => Some(
            toml::from_str::<Landmarks>(text(v.landmarks, "the landmarks")?)
                .map_err(|e| StageError::input(format!("landmarks: {e}")))?,
        ),
    };
    Ok(Observation {
        rgb: rgb_of(v.rgb, v.width, v.height),
        depth: grid_of(v.depth),
        intrinsics: Intrinsics {
            fx,
            fy,
            cx,
            cy,
            width: v.width,
            height: v.height,
        },
        landmarks,
        supplied_mask: (v.has_supplied_mask != 0).then(|| mask_of(v.supplied_mask)),
        ground_truth: None,
        root_hint: RootHint::Up,
    })
}

unsafe extern "C" fn segment(
    handle: Handle,
    observation: *const ObservationView,
    out: *mut MaskOut,
    err: *mut ErrorOut,
) -> u32 {
    guard(err, || {
        let Stage::Segmenter(s) = stage(handle)? else {
            return Err(StageError::runtime("not a segmenter"));
        };
        let mask = s.segment(&observation_of(&*observation)?)?;
        out.write(MaskOut {
            width: mask.width(),
            height: mask.height(),
            data: Buf::from_vec(mask.data().iter().map(|&b| b as u8).collect()),
        });
        Ok(())
    })
}

unsafe extern "C" fn free_mask(out: *mut MaskOut) {
    if let Some(m) = out.as_mut() {
        let m = std::mem::replace(m, MaskOut::empty());
        let _ = catch_unwind(AssertUnwindSafe(|| drop(m.data.into_vec())));
    }
}

unsafe extern "C" fn align(
    handle: Handle,
    target: *const ObservationView,
    current: *const ObservationView,
    out: *mut SimilarityOut,
    err: *mut ErrorOut,
) -> u32 {
    guard(err, || {
        let Stage::Aligner(a) = stage(handle)? else {
            return Err(StageError::runtime("not an aligner"));
        };
        let t = a.align(&observation_of(&*target)?, &observation_of(&*current)?)?;
        let r = t.isometry.rotation.complex();
        let v = t.isometry.translation.vector;
        out.write(SimilarityOut {
            scale: t.scaling(),
            rotation: [r.re, r.im],
            translation: [v.x, v.y],
        });
        Ok(())
    })
}

unsafe extern "C" fn extract(
    handle: Handle,
    image: *const ImageView,
    out: *mut FieldOut,
    err: *mut ErrorOut,
) -> u32 {
    guard(err, || {
        let Stage::Orientation(s) = stage(handle)? else {
            return Err(StageError::runtime("not an orientation extractor"));
        };
        let im = &*image;
        let rgb = rgb_of(im.rgb, im.width, im.height);
        let mask = mask_of(im.mask);
        let field = s.extract(&rgb, &mask)?;
        out.write(FieldOut {
            width: field.angle.width(),
            height: field.angle.height(),
            directed: field.directed as u8,
            angle: Buf::from_vec(field.angle.into_vec()),
            confidence: Buf::from_vec(field.confidence.into_vec()),
        });
        Ok(())
    })
}

unsafe extern "C" fn free_field(out: *mut FieldOut) {
    if let Some(f) = out.as_mut() {
        let f = std::mem::replace(f, FieldOut::empty());
        let _ = catch_unwind(AssertUnwindSafe(|| {
            drop(f.angle.into_vec());
            drop(f.confidence.into_vec());
        }));
    }
}

/// # Safety
/// As [`grid_of`], for the map of a [`root_hint::MAP`] hint.
unsafe fn root_hint_of(v: RootHintView) -> RootHint {
    match v.kind {
        root_hint::TOWARD => RootHint::Toward(Vec2::new(v.toward.x, v.toward.y)),
        root_hint::MAP => RootHint::Map(grid_of(v.map)),
        _ => RootHint::Up,
    }
}

unsafe extern "C" fn select(
    handle: Handle,
    input: *const SelectionView,
    out: *mut SelectionsOut,
    err: *mut ErrorOut,
) -> u32 {
    guard(err, || {
        let Stage::Selector(s) = stage(handle)? else {
            return Err(StageError::runtime("not a strand selector"));
        };
        let v = &*input;
        let current = field_of(v.current);
        let current_mask = mask_of(v.current_mask);
        let current_root_hint = root_hint_of(v.current_root_hint);
        let target = field_of(v.target);
        let target_mask = mask_of(v.target_mask);
        let target_root_hint = root_hint_of(v.target_root_hint);
        let difference = DifferenceMap {
            values: grid_of(v.difference),
            score: v.difference_score,
            directed: v.difference_directed != 0,
            mismatched: v.difference_mismatched,
        };
        let regions = mask_of(v.regions);
        let points = slice(v.points, v.point_count);
        let candidates: Vec<CurrentStrand> = slice(v.candidates, v.candidate_count)
            .iter()
            .map(|c| {
                let end = (c.points.start + c.points.len).min(points.len());
                let start = c.points.start.min(end);
                CurrentStrand {
                    strand: Strand::new(
                        points[start..end]
                            .iter()
                            .map(|p| Vec2::new(p.x, p.y))
                            .collect(),
                    ),
                    region: c.region,
                    region_score: c.region_score,
                }
            })
            .collect();
        let trace: TraceParams = toml::from_str(text(v.trace, "trace settings")?)
            .map_err(|e| StageError::input(format!("trace settings: {e}")))?;
        let selections = s.select(&SelectionInput {
            hair: CurrentAndTarget {
                current: HairView {
                    field: &current,
                    mask: &current_mask,
                    root_hint: &current_root_hint,
                },
                target: HairView {
                    field: &target,
                    mask: &target_mask,
                    root_hint: &target_root_hint,
                },
                difference: &difference,
            },
            regions: &regions,
            candidates: &candidates,
            count: v.count,
            seed: v.seed,
            trace: &trace,
            lab: None,
        })?;
        let mut strands = Vec::new();
        let mut all_points = Vec::new();
        let mut push = |s: &Strand| {
            strands.push(Span {
                start: all_points.len(),
                len: s.points.len(),
            });
            all_points.extend(s.points.iter().map(|p| Point { x: p.x, y: p.y }));
            strands.len() - 1
        };
        let mut out_sel = Vec::with_capacity(selections.len());
        for sel in &selections {
            let path = push(&sel.path);
            let considered = Span {
                start: path + 1,
                len: sel.considered.len(),
            };
            sel.considered.iter().for_each(|s| {
                push(s);
            });
            let cluster = Span {
                start: considered.start + considered.len,
                len: sel.cluster.len(),
            };
            sel.cluster.iter().for_each(|s| {
                push(s);
            });
            out_sel.push(SelectionOut {
                root: Point {
                    x: sel.root.x,
                    y: sel.root.y,
                },
                path,
                region: sel.region.map_or(-1, |r| r as i64),
                cluster_size: sel.cluster_size,
                fallback: sel.fallback as u8,
                considered,
                cluster,
            });
        }
        out.write(SelectionsOut {
            selections: Buf::from_vec(out_sel),
            strands: Buf::from_vec(strands),
            points: Buf::from_vec(all_points),
        });
        Ok(())
    })
}

unsafe extern "C" fn free_selections(out: *mut SelectionsOut) {
    if let Some(s) = out.as_mut() {
        let s = std::mem::replace(s, SelectionsOut::empty());
        let _ = catch_unwind(AssertUnwindSafe(|| {
            drop(s.selections.into_vec());
            drop(s.strands.into_vec());
            drop(s.points.into_vec());
        }));
    }
}

/// A pose from its plain form.
pub fn pose_of(p: &PoseC) -> Pose {
    let [i, j, k, w] = p.rotation;
    let [x, y, z] = p.translation;
    Pose::from_parts(
        nalgebra::Translation3::new(x, y, z),
        nalgebra::UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(w, i, j, k)),
    )
}

/// The plain form of a pose.
pub fn pose_c(p: &Pose) -> PoseC {
    let q = p.rotation.quaternion();
    let t = p.translation.vector;
    PoseC {
        translation: [t.x, t.y, t.z],
        rotation: [q.i, q.j, q.k, q.w],
    }
}

unsafe extern "C" fn execute(
    handle: Handle,
    trajectory: *const TrajectoryView,
    out: *mut ExecutionOut,
    err: *mut ErrorOut,
) -> u32 {
    guard(err, || {
        let Stage::Arm(arm) = stage(handle)? else {
            return Err(StageError::runtime("not an arm"));
        };
        let t = &*trajectory;
        let waypoints = slice(t.waypoints, t.count)
            .iter()
            .map(|w| {
                Ok(Waypoint {
                    camera: pose_of(&w.camera),
                    base: pose_of(&w.base),
                    phase: match w.phase {
                        phase::APPROACH => Phase::Approach,
                        phase::CONTACT => Phase::Contact,
                        phase::RETREAT => Phase::Retreat,
                        other => return Err(StageError::input(format!("unknown phase {other}"))),
                    },
                })
            })
            .collect::<Result<Vec<_>, StageError>>()?;
        let e = arm.execute(&Trajectory {
            waypoints,
            speed: t.speed,
            stroke: t.stroke,
        })?;
        out.write(ExecutionOut {
            waypoints_done: e.waypoints_done,
            seconds: e.seconds,
        });
        Ok(())
    })
}

unsafe extern "C" fn stop(handle: Handle, err: *mut ErrorOut) -> u32 {
    guard(err, || {
        let Stage::Arm(arm) = stage(handle)? else {
            return Err(StageError::runtime("not an arm"));
        };
        arm.stop()
    })
}
