//! `slewgear gear` end to end on the shipped problems.

mod common;

use std::process::Command;

/// A fresh scratch directory `slewgear_<what>_…`, removed when the guard
/// drops (also when the test fails).
fn scratch(what: &str) -> tempfile::TempDir {
    common::scratch(&format!("slewgear_{what}_"))
}

#[test]
fn gear_json_reports_the_example_infeasible_and_writes_files() {
    let tmp = scratch("gear");
    let dir = tmp.path().join("out");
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
    let tmp = scratch("gear_gains");
    let f = tmp.path().join("design.json");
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

/// The exported cams roll on each other as drawn: each sample k of the
/// driving curve turned onto the +x axis about the origin, and of the
/// driven curve turned onto the −x axis about (C, 0), by rotations alone
/// (a CAD assembly, both plates face up), meet on the centre line with
/// parallel tangents — for a positive slew and for its mirror, a negative
/// one. Tangents are central differences of the 721 samples, whose error
/// (~ (Δθ)²·curvature) measured 1.4e-6 in the sine of the angle between
/// them; 1e-5 holds that with margin, and a driven cam drawn in the
/// driving cam's sense (the export before session 21) gave 0.85.
#[test]
fn the_exported_cams_mesh_by_rotations_alone_for_either_slew_sense() {
    let read = |f: &std::path::Path| -> Vec<[f64; 4]> {
        std::fs::read_to_string(f)
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| {
                let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
                [v[0], v[1], v[2], v[3]]
            })
            .collect()
    };
    let mut p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("problems/one_beam.json").unwrap()).unwrap();
    let c = p["pairs"][0]["center_distance_m"].as_f64().unwrap();
    let base_guard = scratch("mesh");
    let base = base_guard.path();
    let mut ys = Vec::new();
    for target in [90.0, -90.0] {
        p["slew"]["joints"][0]["target"] = serde_json::json!({ "deg": target });
        let dir = base.join(format!("t{target}"));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("p.json");
        std::fs::write(&f, p.to_string()).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_slewgear"))
            .arg("gear")
            .arg(&f)
            .arg("--out")
            .arg(&dir)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let (a, b) = (
            read(&dir.join("pitch_driving.csv")),
            read(&dir.join("pitch_driven.csv")),
        );
        assert_eq!(a.len(), b.len());
        let turn = |p: [f64; 4], by: f64, dx: f64| {
            let (s, cs) = by.sin_cos();
            (dx + cs * p[2] - s * p[3], s * p[2] + cs * p[3])
        };
        let mut worst: f64 = 0.0;
        for k in (10..a.len() - 10).step_by(25) {
            let (t1, t2) = (-a[k][0], std::f64::consts::PI - b[k][0]);
            let (p1, p2) = (turn(a[k], t1, 0.0), turn(b[k], t2, c));
            assert!((p1.0 - p2.0).abs() < 1e-12 && p1.1.abs() < 1e-12 && p2.1.abs() < 1e-12);
            let d1 = (turn(a[k + 1], t1, 0.0), turn(a[k - 1], t1, 0.0));
            let d2 = (turn(b[k + 1], t2, c), turn(b[k - 1], t2, c));
            let (u, v) = (
                (d1.0 .0 - d1.1 .0, d1.0 .1 - d1.1 .1),
                (d2.0 .0 - d2.1 .0, d2.0 .1 - d2.1 .1),
            );
            let sin = (u.0 * v.1 - u.1 * v.0) / (u.0.hypot(u.1) * v.0.hypot(v.1));
            worst = worst.max(sin.abs());
        }
        assert!(worst < 1e-5, "slew to {target}°: tangents {worst:e} apart");
        ys.push((
            a.iter().map(|r| r[3]).collect::<Vec<_>>(),
            b.iter().map(|r| r[3]).collect::<Vec<_>>(),
        ));
    }
    // The negative slew's cams are the positive one's mirrored (y → −y).
    assert!(ys[0].0.iter().zip(&ys[1].0).all(|(u, v)| *u == -*v));
    assert!(ys[0].1.iter().zip(&ys[1].1).all(|(u, v)| *u == -*v));
}
