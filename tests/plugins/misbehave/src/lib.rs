//! Test-only plugins that misbehave or echo their input, to test the runner's side of the ABI:
//! - orientation `panics`: panics in `extract` (or in `create` with `at = "create"`);
//! - orientation `short-field`: returns a field one column narrower than the image;
//! - orientation `short-buffer`: its `extract` is replaced (below) by one that returns one
//!   angle fewer than its stated width × height;
//! - selector `echo`: one selection per candidate, made from the input data, so a test can
//!   check that every field crossed the boundary;
//! - arm `echo`: reports how many waypoints it got and a number made from their poses;
//! - segmenter `echo`: the supplied mask where the depth is past the focal length's
//!   thousandth, in metres (so colour, depth, intrinsics and the mask must all arrive);
//! - aligner `echo`: scale, rotation and translation made from both frames' landmarks and
//!   pixels, and refuses a frame with ground truth (a library must never see it).

use hairloop_api::abi::{self, Buf, ErrorOut, FieldOut, ImageView, PluginLibrary};
use hairloop_api::NoOptions;
use hairloop_api::{
    Aligner, Arm, Execution, Factory, Grid, Mask, Observation, OrientationExtractor,
    OrientationField, Plugin, PluginInfo, RgbImage, RootHint, Segmenter, Selection, SelectionInput,
    Similarity, StageError, StageKind, Strand, StrandSelector, Trajectory, Vec2,
};
use std::sync::OnceLock;

hairloop_api::options! {
    struct PanicOptions {
        /// where to panic: `extract` or `create`
        at: String = "extract".into();
    }
}

struct Panics;
impl OrientationExtractor for Panics {
    fn extract(&mut self, _rgb: &RgbImage, _mask: &Mask) -> Result<OrientationField, StageError> {
        panic!("the misbehaving plugin panics on purpose");
    }
}

struct ShortField;
impl OrientationExtractor for ShortField {
    fn extract(&mut self, rgb: &RgbImage, _mask: &Mask) -> Result<OrientationField, StageError> {
        let (w, h) = (rgb.width() - 1, rgb.height());
        Ok(OrientationField {
            angle: Grid::new(w, h, 0.0),
            confidence: Grid::new(w, h, 1.0),
            directed: false,
        })
    }
}

struct Echo;
impl StrandSelector for Echo {
    fn select(&mut self, input: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError> {
        let hint = |h: &RootHint| match h {
            RootHint::Up => 0.0,
            RootHint::Toward(p) => p.x + p.y,
            RootHint::Map(m) => m.data().iter().map(|v| *v as f64).sum(),
        };
        let (current, target, difference) = (
            &input.hair.current,
            &input.hair.target,
            input.hair.difference,
        );
        let hair_px = |m: &Mask| m.data().iter().filter(|m| **m).count() as f64;
        let sums = Strand::new(vec![
            Vec2::new(
                current.field.angle.data().iter().map(|v| *v as f64).sum(),
                target
                    .field
                    .confidence
                    .data()
                    .iter()
                    .map(|v| *v as f64)
                    .sum(),
            ),
            Vec2::new(hair_px(current.mask), hair_px(target.mask)),
            Vec2::new(difference.score, difference.mismatched as f64),
            Vec2::new(hint(target.root_hint), hint(current.root_hint)),
            Vec2::new(input.trace.step_px, hair_px(input.regions)),
        ]);
        Ok(input
            .candidates
            .iter()
            .take(input.count)
            .map(|c| Selection {
                root: c.strand.points[0],
                path: c.strand.clone(),
                region: Some(c.region),
                cluster_size: input.seed as usize,
                fallback: c.region_score > 1.0,
                considered: vec![sums.clone(), c.strand.reversed()],
                cluster: vec![c.strand.clone()],
            })
            .collect())
    }
}

struct EchoArm;
impl Arm for EchoArm {
    fn execute(&mut self, t: &Trajectory) -> Result<Execution, StageError> {
        let s: f64 = t
            .waypoints
            .iter()
            .map(|w| w.camera.translation.vector.x + w.base.rotation.quaternion().w)
            .sum();
        Ok(Execution {
            waypoints_done: t.waypoints.len(),
            seconds: s + t.speed * t.stroke as f64,
        })
    }
    fn stop(&mut self) -> Result<(), StageError> {
        Ok(())
    }
}

struct EchoSegmenter;
impl Segmenter for EchoSegmenter {
    fn segment(&mut self, o: &Observation) -> Result<Mask, StageError> {
        let supplied = o
            .supplied_mask
            .as_ref()
            .ok_or_else(|| StageError::input("no supplied mask"))?;
        let near = (o.intrinsics.fx / 1000.0) as f32;
        Ok(Grid::from_fn(o.rgb.width(), o.rgb.height(), |x, y| {
            supplied[(x, y)] && o.depth[(x, y)] > near && o.rgb[(x, y)][0] > 0
        }))
    }
}

struct EchoAligner;
impl Aligner for EchoAligner {
    fn align(
        &mut self,
        target: &Observation,
        current: &Observation,
    ) -> Result<Similarity, StageError> {
        if target.ground_truth.is_some() || current.ground_truth.is_some() {
            return Err(StageError::runtime("a library saw the ground truth"));
        }
        let eye = |o: &Observation| {
            o.landmarks
                .as_ref()
                .and_then(|l| l.get("left_eye"))
                .ok_or_else(|| StageError::input("no left eye"))
        };
        let (t, c) = (eye(target)?, eye(current)?);
        Ok(Similarity::new(
            c - t,
            current.intrinsics.cy / 100.0,
            1.0 + current.rgb[(1, 1)][1] as f64 / 100.0,
        ))
    }
}

fn info(name: &str, kind: StageKind) -> PluginInfo {
    PluginInfo::new(name, kind, &format!("test plugin `{name}`"), "0.0.1")
}

pub fn plugins() -> Vec<Plugin> {
    vec![
        Plugin::new::<PanicOptions, dyn OrientationExtractor>(
            info("panics", StageKind::Orientation),
            Factory::Orientation,
            |o, _ctx| {
                if o.at == "create" {
                    panic!("the misbehaving plugin panics while being built");
                }
                Ok(Box::new(Panics))
            },
        ),
        Plugin::new::<NoOptions, dyn OrientationExtractor>(
            info("short-field", StageKind::Orientation),
            Factory::Orientation,
            |_o, _ctx| Ok(Box::new(ShortField)),
        ),
        Plugin::new::<NoOptions, dyn OrientationExtractor>(
            info("short-buffer", StageKind::Orientation),
            Factory::Orientation,
            |_o, _ctx| Ok(Box::new(ShortField)),
        ),
        Plugin::new::<NoOptions, dyn StrandSelector>(
            info("echo", StageKind::Selector),
            Factory::Selector,
            |_o, _ctx| Ok(Box::new(Echo)),
        ),
        Plugin::new::<NoOptions, dyn Arm>(
            info("echo", StageKind::Arm),
            Factory::Arm,
            |_o, _ctx| Ok(Box::new(EchoArm)),
        ),
        Plugin::new::<NoOptions, dyn Segmenter>(
            info("echo", StageKind::Segmenter),
            Factory::Segmenter,
            |_o, _ctx| Ok(Box::new(EchoSegmenter)),
        ),
        Plugin::new::<NoOptions, dyn Aligner>(
            info("echo", StageKind::Aligner),
            Factory::Aligner,
            |_o, _ctx| Ok(Box::new(EchoAligner)),
        ),
    ]
}

/// One angle short of width × height: what a hand-written plugin might get wrong.
unsafe extern "C" fn short_buffer(
    _handle: abi::Handle,
    image: *const ImageView,
    out: *mut FieldOut,
    _err: *mut ErrorOut,
) -> u32 {
    let (w, h) = ((*image).width, (*image).height);
    out.write(FieldOut {
        width: w,
        height: h,
        directed: 0,
        angle: Buf::from_vec(vec![0.0; w * h - 1]),
        confidence: Buf::from_vec(vec![1.0; w * h]),
    });
    abi::status::OK
}

/// The generated entry point's library, with `short-buffer`'s `extract` replaced.
#[unsafe(no_mangle)]
pub extern "C" fn hairloop_plugin_entry() -> *const PluginLibrary {
    static LIBRARY: OnceLock<usize> = OnceLock::new();
    *LIBRARY.get_or_init(|| {
        let base = unsafe { &*abi::guest::entry(plugins) };
        let mut tables = unsafe { abi::slice(base.tables, base.count) }.to_vec();
        for t in &mut tables {
            if unsafe { t.name.to_str() } == Some("short-buffer") {
                t.orientation.extract = Some(short_buffer);
            }
        }
        let tables: &'static [abi::PluginTable] = Box::leak(tables.into_boxed_slice());
        let library = Box::leak(Box::new(PluginLibrary {
            abi_version: base.abi_version,
            table_size: base.table_size,
            count: tables.len(),
            tables: tables.as_ptr(),
        }));
        library as *const PluginLibrary as usize
    }) as *const PluginLibrary
}
