//! Shared fixtures: the shipped reference problems.
#![allow(dead_code)]

pub mod fuzz;
pub mod hs;
pub mod hs_fifth;
pub mod hs_fourth;
pub mod hs_more;
pub mod hs_third;

use slewgear::problem::{self, ProblemSpec};
use slewgear::study::OneBeamStudy;
use std::path::Path;

pub fn one_beam_problem() -> ProblemSpec {
    problem::load(Path::new("problems/one_beam.json")).unwrap()
}

pub fn one_beam_study() -> OneBeamStudy {
    OneBeamStudy::new(&one_beam_problem()).unwrap()
}

pub fn two_beam_problem() -> ProblemSpec {
    problem::load(Path::new("problems/two_beam.json")).unwrap()
}

/// Runs `slewgear design PROBLEM --out OUT --quiet`, which must succeed
/// (exit 0), and returns its result.json.
pub fn design_run(problem: &Path, out: &Path) -> serde_json::Value {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .args([
            "design",
            problem.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&std::fs::read(out.join("result.json")).unwrap()).unwrap()
}

/// A design problem that runs in ~2 s: one_beam with one mode, one strain
/// gauge and the peaks form only (for tests of studies of many design runs).
pub fn tiny_problem(dir: &Path) -> std::path::PathBuf {
    let mut p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("problems/one_beam.json").unwrap()).unwrap();
    p["name"] = serde_json::json!("tiny");
    p["plant"]["one_beam"]["beam"]["modes"] = serde_json::json!(1);
    p["plant"]["one_beam"]["sensors"]["gauge_positions_m"] = serde_json::json!([0.05]);
    p["control"]["lqr"]["q_diag"] = serde_json::json!([1, 100, 1, 1]);
    p["design"]["time_maxima"] = serde_json::json!("peaks");
    std::fs::create_dir_all(dir).unwrap();
    let f = dir.join("tiny.json");
    std::fs::write(&f, serde_json::to_string_pretty(&p).unwrap()).unwrap();
    f
}

/// Runs the slewgear binary with `args`.
pub fn slewgear(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .args(args)
        .output()
        .unwrap()
}

/// [`slewgear`], asserting it did not panic (whatever its exit code).
pub fn slewgear_no_panic(args: &[&str]) -> std::process::Output {
    let out = slewgear(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    out
}

/// Copies a folder tree (a sweep's shard, to damage a copy of it).
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let t = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &t);
        } else {
            std::fs::copy(e.path(), t).unwrap();
        }
    }
}

/// A scratch directory under the system's temporary one, removed when the
/// guard drops (kept with `keep()` by a test that wants to show it).
pub fn scratch(prefix: &str) -> tempfile::TempDir {
    tempfile::Builder::new().prefix(prefix).tempdir().unwrap()
}
