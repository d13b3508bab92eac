//! `slewgear gear` end to end on the shipped problems.

use std::process::Command;

#[test]
fn gear_json_reports_the_example_infeasible_and_writes_files() {
    let dir = std::env::temp_dir().join(format!("slewgear_gear_{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .args(["gear", "problems/gear_example.json", "--json", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let travel = v["driver_travel"].as_f64().unwrap();
    assert!((travel.to_degrees() - 3600.0).abs() < 1e-9);
    assert_eq!(v["feasible"], false);
    assert!(v["convexity_margin"]["driving"].as_f64().unwrap() > 0.0);
    assert!(v["convexity_margin"]["driven"].as_f64().unwrap() > 0.0);
    for key in ["min_radius", "max_transmission_angle"] {
        assert!(v[key]["driving"].is_number() && v[key]["driven"].is_number());
    }
    assert!(v["arc_length_mismatch"].as_f64().unwrap() < 1e-9);
    assert!(v["violations"].as_array().unwrap().len() >= 3);
    for f in [
        "pitch_driving.csv",
        "pitch_driven.csv",
        "pitch_mesh.svg",
        "ratio.svg",
    ] {
        let meta = std::fs::metadata(dir.join(f)).unwrap();
        assert!(meta.len() > 1000, "{f} is too small");
    }
    // The cams as cut: hubs and both bands in the legend (the geometry is
    // tested in gear::export).
    let mesh = std::fs::read_to_string(dir.join("pitch_mesh.svg")).unwrap();
    for label in [
        "hub",
        "band (wrapped), drives θ1↑",
        "band (wrapped), drives θ1↓",
    ] {
        assert!(
            mesh.lines().any(|l| l.trim() == label),
            "pitch_mesh.svg lacks {label}"
        );
    }
    let csv = std::fs::read_to_string(dir.join("pitch_driving.csv")).unwrap();
    assert!(csv.starts_with("theta1_rad,r1_m,x_m,y_m"));
}

#[test]
fn gear_table_for_one_beam_is_feasible() {
    let out = Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .args(["gear", "problems/one_beam.json"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("feasible: yes"), "{text}");
}

/// A design file is one thing for every command: gains `simulate` refuses
/// are refused by `gear --design` too, though the gears do not use them.
#[test]
fn gear_design_checks_the_gains_as_simulate_does() {
    let mut d: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("results/one_beam/design.json").unwrap())
            .unwrap();
    d["gains"] = serde_json::json!([[1.0, 2.0]]);
    let f = std::env::temp_dir().join(format!("slewgear_gear_gains_{}.json", std::process::id()));
    std::fs::write(&f, d.to_string()).unwrap();
    for cmd in ["gear", "simulate"] {
        let out = Command::new(env!("CARGO_BIN_EXE_slewgear"))
            .args([cmd, "problems/one_beam.json", "--design"])
            .arg(&f)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{cmd}: {err}");
        assert!(err.contains("gains: G must be 1 × 5"), "{cmd}: {err}");
    }
}
