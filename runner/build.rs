//! Embeds the commit hairloop is built from (and whether tracked files differ from it), so a
//! run's provenance names the code that ran — not whatever repository the working directory
//! happens to be in; and links the `hairloop` executable position-dependent (below).

use std::path::Path;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    // `--no-optional-locks`: `git status` would otherwise rewrite a stale index (a fresh
    // clone's, always), which this script watches, so the next cargo command would build the
    // runner again (CI's test run after its test build did)
    let out = Command::new("git")
        .arg("--no-optional-locks")
        .arg("-C")
        .arg(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    // `hairloop` as a position-dependent executable: a PIE of this size carries ~250 000
    // relative relocations that the loader applies (and pages it copies) on every start, ~2 ms
    // of each single-shot command such as `hairloop orient` (the runner's bench
    // `orient_process`). The price: the executable's own code and data are not placed at a
    // random address (the shared libraries, heap and stacks still are).
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        println!("cargo:rustc-link-arg-bin=hairloop=-no-pie");
    }
    let commit = git(&["rev-parse", "HEAD"]);
    let dirty = commit
        .as_ref()
        .and_then(|_| git(&["status", "--porcelain", "--untracked-files=no"]))
        .map(|s| !s.is_empty());
    println!(
        "cargo:rustc-env=HAIRLOOP_GIT_COMMIT={}",
        commit.unwrap_or_default()
    );
    println!(
        "cargo:rustc-env=HAIRLOOP_GIT_DIRTY={}",
        dirty.map_or(String::new(), |d| d.to_string())
    );
    // Again when the checkout moves (HEAD, refs, index) or any source changes (dirty flag).
    if let Some(git_dir) = git(&["rev-parse", "--absolute-git-dir"]) {
        for p in ["HEAD", "index", "refs", "packed-refs"] {
            let path = Path::new(&git_dir).join(p);
            if path.exists() {
                println!("cargo:rerun-if-changed={}", path.display());
            }
        }
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        for dir in [
            "runner/src",
            "runner/plan/src",
            "runner/trajectory/src",
            "plugins",
        ] {
            println!("cargo:rerun-if-changed={}", root.join(dir).display());
        }
    }
}
