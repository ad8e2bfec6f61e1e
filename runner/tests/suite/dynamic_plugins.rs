//! Plugins loaded from shared libraries: the example library (`structure-tensor`,
//! `largest-first`) loaded from its cdylib gives the same run as the same code registered built-in, data crosses the ABI intact
//! for every loadable stage kind, and each way a library can be wrong is a clear error.
//!
//! The libraries are the runner's dev-dependencies, so `cargo test` builds them beside this
//! test binary.

use hairloop::config::{self, Location};
use hairloop::dynamic;
use hairloop::registry::Registry;
use hairloop::run::{run, RunOptions};
use hairloop_api::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, OnceLock};

const CRATES: [&str; 5] = [
    "hairloop-example",
    "hairloop-test-plugin-misbehave",
    "hairloop-test-plugin-abi-mismatch",
    "hairloop-test-plugin-wrong-kind",
    "hairloop-test-plugin-no-entry",
];

/// The folder the plugin libraries are in: this test binary's own `deps` folder, where `cargo
/// test` built them (they are the runner's dev-dependencies, built with the tests' features;
/// a separate `cargo build` of them would resolve other features and rebuild their
/// dependencies, minutes on a 2-core machine).
fn built_plugins() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let exe = std::env::current_exe().unwrap();
        let deps = exe.parent().unwrap().to_path_buf(); // <target>/<profile>/deps/<test binary>
        for c in CRATES {
            let file = deps.join(library_name(c));
            assert!(
                file.is_file(),
                "{} is missing: `cargo test` builds it (a dev-dependency of the runner)",
                file.display()
            );
        }
        deps
    })
}

fn library_name(krate: &str) -> String {
    format!(
        "{}{}{}",
        std::env::consts::DLL_PREFIX,
        krate.replace('-', "_"),
        std::env::consts::DLL_SUFFIX
    )
}

/// The library file of a crate (`hairloop-test-plugin-misbehave` → `libhairloop_test_plugin_misbehave.so`).
fn lib(krate: &str) -> PathBuf {
    built_plugins().join(library_name(krate))
}

fn example() -> PathBuf {
    lib("hairloop-example")
}

fn misbehave() -> PathBuf {
    lib("hairloop-test-plugin-misbehave")
}

fn load_error(path: &Path) -> String {
    let mut r = Registry::builtin();
    match dynamic::add_to(&mut r, path) {
        Ok(n) => panic!("{} loaded ({n} plugins) but should fail", path.display()),
        Err(e) => e,
    }
}

fn tiny_image() -> (RgbImage, Mask) {
    let rgb = Grid::from_fn(8, 6, |x, y| [(x * 30) as u8, (y * 40) as u8, 7]);
    (rgb, Grid::new(8, 6, true))
}

fn loaded(path: &Path) -> Registry {
    let mut r = Registry::empty();
    dynamic::add_to(&mut r, path).unwrap_or_else(|e| panic!("{e}"));
    r
}

const EXPERIMENT: &str = r#"
[experiment]
name = "dynamic"
trials = 2
iterations = 2
seed = 1
threads = 2

[world]
kind = "sim"
initial = "natural"
target = "part-5-5"

[segmenter]
kind = "sim"
close = 9

[orientation]
kind = "structure-tensor"
sigma = 2.0

[report]
panels = false
bootstrap = 100

[[method]]
name = "root-centric"
selector = "root-centric"

[[method]]
name = "random"
selector = "random"

[[method]]
name = "largest-first"
[method.selector]
kind = "largest-first"
regions = 2
"#;

/// `iterations.csv` without its timing columns.
fn table_without_timing(run_dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(run_dir.join("tables/iterations.csv")).unwrap();
    let rows: Vec<Vec<String>> = text
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    let keep: Vec<bool> = rows[0].iter().map(|h| !h.starts_with("t_")).collect();
    rows.iter()
        .map(|r| {
            r.iter()
                .zip(&keep)
                .filter(|(_, k)| **k)
                .map(|(v, _)| v.clone())
                .collect()
        })
        .collect()
}

#[test]
fn the_loaded_example_gives_the_same_run_as_the_built_in_one() {
    let dir = tempfile::tempdir().unwrap();
    let opts = RunOptions {
        out: Some(dir.path().join("out")),
        quiet: true,
        ..Default::default()
    };
    // built in: the example crate's rlib registered like any built-in plugin
    let mut builtin = Registry::builtin();
    for p in hairloop_example::plugins() {
        builtin.add(p).unwrap();
    }
    let file_a = dir.path().join("builtin.toml");
    std::fs::write(&file_a, EXPERIMENT).unwrap();
    let a = run(&file_a, &opts, &builtin, Arc::new(AtomicBool::new(false)))
        .unwrap_or_else(|e| panic!("{e}"));

    // loaded: the same code from its cdylib, named in `[plugins] paths` relative to the file
    let libs = dir.path().join("libs");
    std::fs::create_dir_all(&libs).unwrap();
    let copy = libs.join(example().file_name().unwrap());
    std::fs::copy(example(), &copy).unwrap();
    let file_b = dir.path().join("loaded.toml");
    let name = copy.file_name().unwrap().to_str().unwrap();
    std::fs::write(
        &file_b,
        format!("{EXPERIMENT}\n[plugins]\npaths = [\"libs/{name}\"]\n"),
    )
    .unwrap();
    let b = run(
        &file_b,
        &opts,
        &Registry::builtin(),
        Arc::new(AtomicBool::new(false)),
    )
    .unwrap_or_else(|e| panic!("{e}"));

    assert_eq!(a.records.len(), 3 * 2 * 3);
    assert_eq!(a.records.len(), b.records.len());
    for (x, y) in a.records.iter().zip(&b.records) {
        assert!(x.same_result(y), "built in {x:?}\nloaded {y:?}");
    }
    assert!(
        a.records
            .iter()
            .any(|r| r.method == "largest-first" && r.strokes_planned > 0),
        "the loaded selector planned strokes"
    );
    assert!(
        a.records.iter().any(|r| r.strokes_planned > 0),
        "the run planned strokes from the plugin's fields"
    );
    assert_eq!(
        table_without_timing(&a.run_dir),
        table_without_timing(&b.run_dir)
    );
    // the loaded plugin is in the provenance
    let prov = std::fs::read_to_string(b.run_dir.join("provenance.json")).unwrap();
    assert!(prov.contains("structure-tensor"), "{prov}");
}

#[test]
fn options_and_info_cross_the_boundary() {
    let r = loaded(&example());
    let p = r.get(StageKind::Orientation, "structure-tensor").unwrap();
    let built = &hairloop_example::plugins()[0];
    assert_eq!(p.info, built.info);
    let t: toml::Table = toml::from_str("sigma = -1.0").unwrap();
    match (p.validate)(&t) {
        Err(StageError::Options { key, message }) => {
            assert_eq!(key, "sigma");
            assert!(
                message.contains("must be within (0, 50], got -1"),
                "{message}"
            );
        }
        other => panic!("{other:?}"),
    }
    let t: toml::Table = toml::from_str("sigmaa = 1.0").unwrap();
    match r.orientation("structure-tensor", &t, &StageContext::detached(1)) {
        Err(StageError::Options { message, .. }) => assert!(message.contains("sigmaa")),
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("built with an unknown option"),
    }
    // and the field equals the built-in one's
    let (rgb, mask) = tiny_image();
    let ctx = StageContext::detached(1);
    let mut dynamic = r
        .orientation("structure-tensor", &toml::Table::new(), &ctx)
        .unwrap();
    let mut builtin = Registry::empty();
    builtin.add(built.clone()).unwrap();
    let mut native = builtin
        .orientation("structure-tensor", &toml::Table::new(), &ctx)
        .unwrap();
    assert_eq!(
        dynamic.extract(&rgb, &mask).unwrap(),
        native.extract(&rgb, &mask).unwrap()
    );
}

#[test]
fn a_selector_and_an_arm_get_and_return_their_data_intact() {
    let r = loaded(&misbehave());
    let ctx = StageContext::detached(1);
    let mut sel = r.selector("echo", &toml::Table::new(), &ctx).unwrap();
    let field = |v: f32| OrientationField {
        angle: Grid::from_fn(5, 4, |x, y| v + (x + y) as f32),
        confidence: Grid::new(5, 4, 0.5),
        directed: false,
    };
    let (current, target) = (field(0.25), field(1.0));
    let current_mask = Grid::from_fn(5, 4, |x, _| x > 1);
    let target_mask = Grid::from_fn(5, 4, |_, y| y > 0);
    let difference = DifferenceMap {
        values: Grid::new(5, 4, 0.125),
        score: 0.75,
        directed: false,
        mismatched: 3,
    };
    let strand = |o: f64| {
        Strand::new(vec![
            Vec2::new(o, 1.0),
            Vec2::new(o, 2.5),
            Vec2::new(o + 1.0, 4.0),
        ])
    };
    let candidates = vec![
        CurrentStrand {
            strand: strand(1.0),
            region: 0,
            region_score: 9.0,
        },
        CurrentStrand {
            strand: strand(3.0),
            region: 2,
            region_score: 0.5,
        },
    ];
    let trace = TraceParams {
        step_px: 1.5,
        ..Default::default()
    };
    // two different hints: each must arrive as its own
    let target_hint = RootHint::Toward(Vec2::new(2.0, -3.0));
    let current_hint = RootHint::Map(Grid::from_fn(5, 4, |x, y| (x * y) as f32));
    let regions = Grid::from_fn(5, 4, |x, y| x == y);
    let input = SelectionInput {
        hair: CurrentAndTarget {
            current: HairView {
                field: &current,
                mask: &current_mask,
                root_hint: &current_hint,
            },
            target: HairView {
                field: &target,
                mask: &target_mask,
                root_hint: &target_hint,
            },
            difference: &difference,
        },
        regions: &regions,
        candidates: &candidates,
        count: 5,
        seed: 42,
        trace: &trace,
        lab: None,
    };
    let got = sel.select(&input).unwrap();
    assert_eq!(got.len(), 2);
    let sums = Strand::new(vec![
        Vec2::new(current.angle.data().iter().map(|v| *v as f64).sum(), 10.0),
        Vec2::new(12.0, 15.0),
        Vec2::new(0.75, 3.0),
        Vec2::new(-1.0, 60.0),
        Vec2::new(1.5, 4.0),
    ]);
    for (s, c) in got.iter().zip(&candidates) {
        assert_eq!(s.root, c.strand.points[0]);
        assert_eq!(s.path, c.strand);
        assert_eq!(s.region, Some(c.region));
        assert_eq!(s.cluster_size, 42);
        assert_eq!(s.fallback, c.region_score > 1.0);
        assert_eq!(s.considered, vec![sums.clone(), c.strand.reversed()]);
        assert_eq!(s.cluster, vec![c.strand.clone()]);
    }

    let mut arm = r.arm("echo", &toml::Table::new(), &ctx).unwrap();
    let pose = |x: f64| {
        Pose::from_parts(
            nalgebra::Translation3::new(x, 0.5, 0.25),
            nalgebra::UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
        )
    };
    let t = Trajectory {
        waypoints: [0.1, 0.2, 0.3]
            .iter()
            .zip([Phase::Approach, Phase::Contact, Phase::Retreat])
            .map(|(x, phase)| Waypoint {
                camera: pose(*x),
                base: pose(2.0 * x),
                phase,
            })
            .collect(),
        speed: 0.02,
        stroke: 3,
    };
    let e = arm.execute(&t).unwrap();
    assert_eq!(e.waypoints_done, 3);
    let w = pose(0.0).rotation.quaternion().w;
    assert!(
        (e.seconds - (0.6 + 3.0 * w + 0.06)).abs() < 1e-12,
        "{}",
        e.seconds
    );
    arm.stop().unwrap();
}

#[test]
fn a_segmenter_and_an_aligner_get_the_observation_and_return_their_result_intact() {
    let r = loaded(&misbehave());
    let ctx = StageContext::detached(1);
    let (w, h) = (7, 5);
    let observation = |fx: f64, cy: f64, eye: Vec2| {
        let mut landmarks = Landmarks::default();
        landmarks.insert(Landmarks::LEFT_EYE, eye);
        landmarks.insert("odd name = \"x\"", Vec2::new(0.1, 1e-300));
        Observation {
            rgb: Grid::from_fn(w, h, |x, y| [(x * 40) as u8, (y * 50) as u8, 9]),
            depth: Grid::from_fn(w, h, |x, y| (x + y) as f32 * 0.25),
            intrinsics: Intrinsics {
                fx,
                fy: 600.0,
                cx: 3.0,
                cy,
                width: w,
                height: h,
            },
            landmarks: Some(landmarks),
            supplied_mask: Some(Grid::from_fn(w, h, |x, y| x != y)),
            ground_truth: None,
            root_hint: RootHint::Up,
        }
    };
    let current = observation(1000.0, 2.5, Vec2::new(3.25, 1.0 / 3.0));
    let mut seg = r.segmenter("echo", &toml::Table::new(), &ctx).unwrap();
    let mask = seg.segment(&current).unwrap();
    let expected = Grid::from_fn(w, h, |x, y| x != y && (x + y) as f32 * 0.25 > 1.0 && x > 0);
    assert_eq!(mask, expected);
    let mut bare = current.clone();
    bare.supplied_mask = None;
    let e = seg.segment(&bare).unwrap_err().to_string();
    assert!(e.contains("no supplied mask"), "{e}");

    // the simulator's truth stays on the runner's side (the echo refuses a frame with it)
    let mut target = observation(500.0, 1.0, Vec2::new(-1.5, 0.2));
    target.ground_truth = Some(GroundTruth {
        hair_mask: Grid::new(w, h, true),
        orientation: OrientationField {
            angle: Grid::new(w, h, 0.0),
            confidence: Grid::new(w, h, 1.0),
            directed: true,
        },
        target: None,
    });
    let mut aligner = r.aligner("echo", &toml::Table::new(), &ctx).unwrap();
    let got = aligner.align(&target, &current).unwrap();
    // the similarity comes back bit for bit, rotation included
    let want = Similarity::new(Vec2::new(4.75, 1.0 / 3.0 - 0.2), 0.025, 1.5);
    assert_eq!(got.scaling(), want.scaling());
    assert_eq!(got.isometry.translation, want.isometry.translation);
    assert_eq!(got.isometry.rotation, want.isometry.rotation);
    let mut no_eyes = target.clone();
    no_eyes.landmarks = None;
    let e = aligner.align(&no_eyes, &current).unwrap_err().to_string();
    assert!(e.contains("no left eye"), "{e}");
}

#[test]
fn a_panicking_plugin_is_an_error_not_an_abort() {
    let r = loaded(&misbehave());
    let ctx = StageContext::detached(1);
    let (rgb, mask) = tiny_image();
    let mut s = r.orientation("panics", &toml::Table::new(), &ctx).unwrap();
    match s.extract(&rgb, &mask) {
        Err(StageError::Runtime(m)) => {
            assert!(
                m.contains("plugin `panics`") && m.contains("panicked"),
                "{m}"
            );
            assert!(m.contains("panics on purpose (at "), "{m}");
            assert!(m.contains("misbehave/src/lib.rs:"), "the place: {m}");
        }
        other => panic!("{other:?}"),
    }
    // the stage is still usable (and panics again), and dropping it is fine
    assert!(s.extract(&rgb, &mask).is_err());
    drop(s);
    let t: toml::Table = toml::from_str("at = \"create\"").unwrap();
    match r.orientation("panics", &t, &ctx) {
        Err(StageError::Runtime(m)) => assert!(m.contains("while being built"), "{m}"),
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("built"),
    }
}

#[test]
fn malformed_data_from_a_plugin_is_an_error() {
    let r = loaded(&misbehave());
    let ctx = StageContext::detached(1);
    let (rgb, mask) = tiny_image();
    let mut s = r
        .orientation("short-buffer", &toml::Table::new(), &ctx)
        .unwrap();
    match s.extract(&rgb, &mask) {
        Err(StageError::Runtime(m)) => {
            assert!(
                m.contains("plugin `short-buffer`") && m.contains("malformed"),
                "{m}"
            );
            assert!(m.contains("needs 48 values, got 47 angles"), "{m}");
        }
        other => panic!("{other:?}"),
    }
    let mut s = r
        .orientation("short-field", &toml::Table::new(), &ctx)
        .unwrap();
    match s.extract(&rgb, &mask) {
        Err(StageError::Runtime(m)) => {
            assert!(
                m.contains("a 7×6 field (42 values) for a 8×6 image (48 expected)"),
                "{m}"
            )
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn each_bad_library_is_refused_with_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    // not found
    let missing = dir.path().join("nowhere.so");
    let e = load_error(&missing);
    assert!(
        e.contains("nowhere.so") && e.contains("file not found"),
        "{e}"
    );
    // not a shared library
    let text = dir.path().join("notes.so");
    std::fs::write(&text, "just text\n").unwrap();
    let e = load_error(&text);
    assert!(
        e.contains("notes.so") && e.contains("not a loadable shared library"),
        "{e}"
    );
    // a library cut short (a copy interrupted): refused, not a SIGBUS when it is mapped
    let bytes = std::fs::read(example()).unwrap();
    for cut in [100_000, bytes.len() - 1, 40] {
        let truncated = dir.path().join(format!("cut-{cut}.so"));
        std::fs::write(&truncated, &bytes[..cut.min(bytes.len())]).unwrap();
        let e = load_error(&truncated);
        assert!(
            e.contains(&format!("cut-{cut}.so")) && e.contains("not a loadable shared library"),
            "{e}"
        );
    }
    let e = load_error(&dir.path().join("cut-100000.so"));
    assert!(e.contains("truncated"), "{e}");
    // no entry symbol
    let e = load_error(&lib("hairloop-test-plugin-no-entry"));
    assert!(e.contains("no entry symbol `hairloop_plugin_entry`"), "{e}");
    // another ABI version
    let e = load_error(&lib("hairloop-test-plugin-abi-mismatch"));
    assert!(
        e.contains("plugin ABI version 999")
            && e.contains(&format!("loads version {}", abi::ABI_VERSION)),
        "{e}"
    );
    // a stage kind that cannot be loaded
    let e = load_error(&lib("hairloop-test-plugin-wrong-kind"));
    assert!(
        e.contains("plugin `no-world` has the stage kind `world`")
            && e.contains("cannot be loaded"),
        "{e}"
    );
    // a name that is already registered
    let mut r = Registry::builtin();
    for p in hairloop_example::plugins() {
        r.add(p).unwrap();
    }
    let e = dynamic::add_to(&mut r, &example()).unwrap_err();
    assert!(e.contains("orientation `structure-tensor` clashes"), "{e}");
    // and nothing of a refused library was registered
    assert_eq!(r.plugins().len(), Registry::builtin().plugins().len() + 2);
}

#[test]
fn a_library_that_cannot_be_loaded_is_a_config_problem_at_its_entry() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("e.toml");
    std::fs::write(
        &file,
        "[experiment]\nname = \"x\"\n\n[plugins]\npaths = [\"ok.so\", \"missing.so\"]\n\n[[method]]\nname = \"a\"\nselector = \"random\"\n",
    )
    .unwrap();
    std::fs::copy(example(), dir.path().join("ok.so")).unwrap();
    let err = config::load(&file, &[], &Registry::builtin()).unwrap_err();
    assert_eq!(err.problems.len(), 1, "{err}");
    let p = &err.problems[0];
    assert_eq!(p.location, Location::File { line: 5, col: 19 });
    assert_eq!(p.key.to_string(), "plugins.paths[1]");
    assert!(p.message.contains("file not found"), "{err}");
    // the loaded library's names are known to the checks
    let ok = dir.path().join("ok.toml");
    std::fs::write(
        &ok,
        "[experiment]\nname = \"x\"\n[plugins]\npaths = [\"ok.so\"]\n[orientation]\nkind = \"structure-tensor\"\n[[method]]\nname = \"a\"\nselector = \"random\"\n",
    )
    .unwrap();
    let exp = config::load(&ok, &[], &Registry::builtin()).unwrap_or_else(|e| panic!("{e}"));
    assert!(exp
        .registry
        .get(StageKind::Orientation, "structure-tensor")
        .is_some());
    // the same library listed twice, by two spellings, is said so (not a clash with itself)
    let twice = dir.path().join("twice.toml");
    std::fs::write(
        &twice,
        "[experiment]\nname = \"x\"\n[plugins]\npaths = [\"ok.so\", \"./ok.so\"]\n[[method]]\nname = \"a\"\nselector = \"random\"\n",
    )
    .unwrap();
    let err = config::load(&twice, &[], &Registry::builtin()).unwrap_err();
    assert_eq!(err.problems.len(), 1, "{err}");
    let p = &err.problems[0];
    assert_eq!(p.key.to_string(), "plugins.paths[1]");
    assert!(
        p.message
            .contains("is the library of `plugins.paths[0]` again: list it once"),
        "{err}"
    );
}

#[test]
fn the_cli_lists_a_library_and_checks_files_that_name_one() {
    // a bare file name is a path relative to the working folder, not a loader search
    let out = Command::new(env!("CARGO_BIN_EXE_hairloop"))
        .args(["list", "--plugin"])
        .arg(misbehave().file_name().unwrap())
        .current_dir(built_plugins())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("short-buffer") && stdout.contains("echo"),
        "{stdout}"
    );
    assert!(
        !stdout.contains("gabor"),
        "only the library's plugins: {stdout}"
    );

    let out = Command::new(env!("CARGO_BIN_EXE_hairloop"))
        .args(["list", "--plugin"])
        .arg(lib("hairloop-test-plugin-abi-mismatch"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("ABI version 999"));

    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("e.toml");
    std::fs::write(
        &file,
        format!(
            "[experiment]\nname = \"x\"\n[plugins]\npaths = [{:?}]\n[orientation]\nkind = \"structure-tensor\"\n[[method]]\nname = \"a\"\nselector = \"random\"\n",
            example().display().to_string()
        ),
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_hairloop"))
        .arg("check")
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn the_orient_command_uses_a_loaded_orientation_extractor() {
    let dir = tempfile::tempdir().unwrap();
    let hairloop = || Command::new(env!("CARGO_BIN_EXE_hairloop"));
    let render = dir.path().join("render");
    let out = hairloop()
        .args(["sim", "render", "--style", "natural", "--out"])
        .arg(&render)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let picture = dir.path().join("field.png");
    let orient = |with_plugin: bool| {
        let mut cmd = hairloop();
        cmd.arg("orient")
            .arg(render.join("rgb.png"))
            .arg("--mask")
            .arg(render.join("mask.png"))
            .arg("--out")
            .arg(&picture)
            .args(["--orientation", "structure-tensor"]);
        if with_plugin {
            cmd.arg("--plugin").arg(example());
        }
        cmd.output().unwrap()
    };
    let out = orient(false);
    assert_eq!(out.status.code(), Some(2), "not built in: a usage error");
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown orientation `structure-tensor`"));
    let out = orient(true);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(picture.exists() && picture.with_extension("npy").exists());
}
