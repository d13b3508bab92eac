//! Shared fixtures: the shipped reference problems.
#![allow(dead_code)]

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
