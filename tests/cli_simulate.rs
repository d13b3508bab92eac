//! `slewgear simulate` end to end.

mod common;

use serde_json::{json, Value};
use std::process::Command;

/// A fresh scratch directory `slewgear_<what>_…`, removed when the guard
/// drops (also when the test fails).
fn scratch(what: &str) -> tempfile::TempDir {
    common::scratch(&format!("slewgear_{what}_"))
}

fn run(args: &[&str]) -> (i32, Value, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .args(args)
        .output()
        .unwrap();
    let v = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
    (
        out.status.code().unwrap_or(-1),
        v,
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `simulate problems/one_beam.json --design FILE`.
fn simulate_design(f: &std::path::Path) -> (i32, Value, String) {
    run(&[
        "simulate",
        "problems/one_beam.json",
        "--design",
        f.to_str().unwrap(),
    ])
}

#[test]
fn json_has_metrics_gains_eigenvalues_and_gear_checks() {
    let (code, v, err) = run(&["simulate", "problems/one_beam.json", "--json", "--both"]);
    assert_eq!(code, 0, "{err}");
    for key in [
        "final_error",
        "settle_band_error",
        "undershoot",
        "settling_time",
        "overshoot",
        "peak_rate",
        "tip_peak",
        "tip_rms",
        "tip_ise",
        "residual_tip",
        "peak_voltage",
        "peak_current",
        "electrical_energy",
        "peak_torque",
        "quadratic_index",
        "motor_angle_final",
        "driver_angle_final",
        "gear_range_exit",
    ] {
        assert!(v["metrics"].get(key).is_some(), "metrics.{key} missing");
    }
    assert_eq!(
        v["gains"].as_array().unwrap()[0].as_array().unwrap().len(),
        5
    );
    assert!(v["max_real_eigenvalue"].as_f64().unwrap() < 0.0);
    assert_eq!(v["eigenvalues"].as_array().unwrap().len(), 8);
    assert_eq!(v["gear"]["feasible"], true);
    assert_eq!(v["circular"]["case"], "circular");
    assert!(v["lqr"]["care_relative_residual"].as_f64().unwrap() < 1e-9);
}

#[test]
fn design_file_round_trip_and_bad_design_files() {
    let (_, base, _) = run(&["simulate", "problems/one_beam.json", "--json"]);
    let dir_guard = scratch("sim");
    let dir = dir_guard.path();
    // The problem's own law and G₀ as a design file: the same slew.
    let design = json!({
        "problem": "one_beam",
        "laws": [base["law"].clone()],
        "gains": base["gains"].clone(),
    });
    let f = dir.join("design.json");
    std::fs::write(&f, design.to_string()).unwrap();
    let (code, v, err) = run(&[
        "simulate",
        "problems/one_beam.json",
        "--json",
        "--design",
        f.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(v["metrics"], base["metrics"]);
    assert_eq!(v["gain_source"], "design");
    // A design for another problem, a mis-sized G, and an unknown field.
    let cases = [
        (
            json!({"problem": "two_beam", "laws": [base["law"].clone()], "gains": base["gains"].clone()}),
            "problem",
        ),
        (
            json!({"problem": "one_beam", "laws": [base["law"].clone()], "gains": [[1.0, 2.0]]}),
            "gains",
        ),
        (
            json!({"problem": "one_beam", "laws": [base["law"].clone()], "gains": base["gains"].clone(), "x": 1}),
            "unknown field",
        ),
    ];
    for (k, (d, needle)) in cases.into_iter().enumerate() {
        let f = dir.join(format!("bad{k}.json"));
        std::fs::write(&f, d.to_string()).unwrap();
        let (code, _, err) = simulate_design(&f);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(needle), "{err}");
        assert!(!err.contains("panicked"));
    }
}

#[test]
fn out_writes_histories_and_figures() {
    let tmp = scratch("simout");
    let dir = tmp.path().join("out");
    let (code, _, err) = run(&[
        "simulate",
        "problems/one_beam.json",
        "--both",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    for f in [
        "history_noncircular.csv",
        "history_circular.csv",
        "angle.svg",
        "rate.svg",
        "tip.svg",
        "voltage.svg",
        "torque.svg",
    ] {
        assert!(std::fs::metadata(dir.join(f)).unwrap().len() > 1000, "{f}");
    }
    let csv = std::fs::read_to_string(dir.join("history_circular.csv")).unwrap();
    assert!(
        csv.starts_with("t_s,theta_rad,rate_rad_s,q1_m,q2_m,q3_m,tip_m,ea_v,current_a,torque_n_m")
    );
    let svg = std::fs::read_to_string(dir.join("tip.svg")).unwrap();
    assert!(svg.contains("stroke-dasharray") || svg.matches("<polyline").count() > 2);
}

#[test]
fn geometry_only_problem_cannot_be_simulated() {
    let (code, _, err) = run(&["simulate", "problems/gear_example.json"]);
    assert_eq!(code, 2);
    assert!(err.contains("no plant"), "{err}");
}

/// What makes a slew no design is said first, on stderr, and the run still
/// reports (exit 0): an unstable loop and a slew that leaves the gears'
/// range. The shipped design has none of it.
#[test]
fn an_unstable_loop_and_a_slew_off_the_gears_are_noted() {
    let (code, _, err) = run(&[
        "simulate",
        "problems/one_beam.json",
        "--design",
        "results/one_beam/design.json",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("note:"), "{err}");
    let mut d: Value =
        serde_json::from_str(&std::fs::read_to_string("results/one_beam/design.json").unwrap())
            .unwrap();
    for g in d["gains"][0].as_array_mut().unwrap() {
        *g = json!(-g.as_f64().unwrap());
    }
    let tmp = scratch("destab");
    let f = tmp.path().join("destab.json");
    std::fs::write(&f, d.to_string()).unwrap();
    let (code, _, err) = simulate_design(&f);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("note: the noncircular closed loop is not stable at the target (max Re λ = "),
        "{err}"
    );
    assert!(
        err.contains("note: the noncircular slew leaves pair 1's design range at t = "),
        "{err}"
    );
}

/// A result.json of another version of the problem (same name, another
/// hash: here a longer required time) is simulated as given, and said to be
/// of another version first; the run's own problem gives no note.
#[test]
fn a_result_of_another_version_of_the_problem_is_noted() {
    let mut p: Value =
        serde_json::from_str(&std::fs::read_to_string("problems/one_beam.json").unwrap()).unwrap();
    p["slew"]["required_time_s"] = json!(7.0);
    let tmp = scratch("other");
    let f = tmp.path().join("other.json");
    std::fs::write(&f, p.to_string()).unwrap();
    let note = "was made from another version of problem `one_beam` (its problem hash differs)";
    for (problem, noted) in [
        ("problems/one_beam.json", false),
        (f.to_str().unwrap(), true),
    ] {
        for cmd in ["simulate", "gear"] {
            let (code, _, err) = run(&[cmd, problem, "--design", "results/one_beam/result.json"]);
            assert_eq!(code, 0, "{err}");
            assert_eq!(err.contains(note), noted, "{cmd} {problem}: {err}");
        }
    }
    // Another problem's result is refused by its name, with no note that
    // it would be used as given.
    let (code, _, err) = run(&[
        "simulate",
        "problems/one_beam_long.json",
        "--design",
        "results/one_beam/result.json",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("design is for `one_beam`, not `one_beam_long`") && !err.contains("note:"),
        "{err}"
    );
}
