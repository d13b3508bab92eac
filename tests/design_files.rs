//! Design files as first-class inputs and outputs: a result.json or a
//! design.json drives `simulate --design` and `gear --design`, and `gear
//! --out` writes each cam as DXF that the DXF crate reads back.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn slewgear(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .args(args)
        .output()
        .unwrap()
}

/// A fresh scratch directory, removed when the guard drops (also when the
/// test fails).
fn tmp(name: &str) -> tempfile::TempDir {
    common::scratch(&format!("slewgear_design_files_{name}_"))
}

/// The committed one_beam result's design as a standalone design.json.
fn design_json(dir: &Path) -> PathBuf {
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("results/one_beam/result.json").unwrap())
            .unwrap();
    let mut d = r["design"].clone();
    d["format"] = "slewgear-design-1".into();
    let p = dir.join("design.json");
    std::fs::write(&p, serde_json::to_string_pretty(&d).unwrap()).unwrap();
    p
}

#[test]
fn a_result_and_its_design_file_simulate_identically() {
    let dir_guard = tmp("simulate");
    let dir = dir_guard.path();
    let d = design_json(dir);
    let run = |design: &str| {
        let o = slewgear(&[
            "simulate",
            "problems/one_beam.json",
            "--design",
            design,
            "--json",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        o.stdout
    };
    let a = run("results/one_beam/result.json");
    let b = run(d.to_str().unwrap());
    assert_eq!(a, b);
    // The design's tip ISE is the result's verified one to the scoring
    // accuracy (1e-4: the simulation runs at the problem's rtol 1e-7).
    let v: serde_json::Value = serde_json::from_slice(&a).unwrap();
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("results/one_beam/result.json").unwrap())
            .unwrap();
    let sim = v["metrics"]["tip_ise"].as_f64().unwrap();
    let res = r["cases"][3]["metrics"]["joints"][0]["tip_ise"]
        .as_f64()
        .unwrap();
    assert!((sim - res).abs() < 1e-4 * res, "{sim} vs {res}");
}

#[test]
fn bad_design_files_are_refused_with_file_and_field() {
    let dir_guard = tmp("bad");
    let dir = dir_guard.path();
    let cases: [(&str, &str, &str); 5] = [
        (
            "format.json",
            r#"{"format": "slewgear-checkpoint-2"}"#,
            "format",
        ),
        (
            "noresult.json",
            r#"{"format": "slewgear-result-1"}"#,
            "design",
        ),
        (
            "gains.json",
            r#"{"problem": "one_beam", "laws": [{"hyperbolic": {"c1": {"rad": 1.2}, "c2": {"rad": 2.4}}}], "gains": "x"}"#,
            "gains",
        ),
        (
            "law.json",
            r#"{"problem": "one_beam", "laws": [{"hyperbolic": {"c1": {"rad": -1}, "c2": {"rad": 2.4}}}], "gains": [[1, 2, 3, 4, 5]]}"#,
            "laws[0].hyperbolic.c1",
        ),
        ("notjson.json", "{ not json", "not JSON"),
    ];
    for (name, text, field) in cases {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        for cmd in ["gear", "simulate"] {
            let o = slewgear(&[
                cmd,
                "problems/one_beam.json",
                "--design",
                p.to_str().unwrap(),
            ]);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{cmd} {name}: {err}");
            assert!(
                err.contains(name) && err.contains(field),
                "{cmd} {name}: {err}"
            );
            assert!(!err.contains("panicked"), "{err}");
        }
    }
}

#[test]
fn cam_dxf_round_trips_the_pitch_curves_and_closes_the_outline() {
    let dir_guard = tmp("dxf");
    let dir = dir_guard.path();
    let o = slewgear(&[
        "gear",
        "problems/one_beam.json",
        "--design",
        "results/one_beam/result.json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The same cams a second later (and in another time zone) are the same
    // bytes: the header dates are fixed, not the clock's.
    std::thread::sleep(std::time::Duration::from_millis(1100));
    let again = dir.join("again");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .args([
            "gear",
            "problems/one_beam.json",
            "--design",
            "results/one_beam/result.json",
            "--out",
            again.to_str().unwrap(),
        ])
        .env("TZ", "Asia/Kolkata")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for cam in ["driving", "driven"] {
        let f = format!("pitch_{cam}.dxf");
        let (a, b) = (
            std::fs::read(dir.join(&f)).unwrap(),
            std::fs::read(again.join(&f)).unwrap(),
        );
        assert!(a == b, "{f} differs between two runs");
        assert!(String::from_utf8_lossy(&a).contains("$TDUCREATE\r\n 40\r\n2451544.5\r\n"));
    }
    for cam in ["driving", "driven"] {
        let csv = std::fs::read_to_string(dir.join(format!("pitch_{cam}.csv"))).unwrap();
        let pts: Vec<(f64, f64)> = csv
            .lines()
            .skip(1)
            .map(|l| {
                let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
                (v[2] * 1e3, v[3] * 1e3)
            })
            .collect();
        let d = dxf::Drawing::load_file(dir.join(format!("pitch_{cam}.dxf"))).unwrap();
        let mut outline = None;
        let mut used = None;
        let mut centre = false;
        for e in d.entities() {
            match (&e.specific, e.common.layer.as_str()) {
                (dxf::entities::EntityType::LwPolyline(p), "CAM_OUTLINE") => {
                    outline = Some(p.clone())
                }
                (dxf::entities::EntityType::LwPolyline(p), "PITCH_SLEW_RANGE") => {
                    used = Some(p.clone())
                }
                (dxf::entities::EntityType::Circle(c), "CENTRE") => {
                    centre = c.center.x == 0.0 && c.center.y == 0.0
                }
                _ => {}
            }
        }
        let outline = outline.expect("CAM_OUTLINE polyline");
        assert!(outline.is_closed(), "{cam}: the cam outline is closed");
        // The header's extents bound the drawing ("zoom to extents"): every
        // outline point inside, and the box no larger than the outline's
        // with the pivot's 1 mm circle.
        let (lo, hi) = (
            &d.header.minimum_drawing_extents,
            &d.header.maximum_drawing_extents,
        );
        let (mut bx, mut by) = ((-1.0f64, 1.0f64), (-1.0f64, 1.0f64));
        for v in &outline.vertices {
            assert!(
                v.x >= lo.x && v.x <= hi.x && v.y >= lo.y && v.y <= hi.y,
                "{cam}"
            );
            bx = (bx.0.min(v.x), bx.1.max(v.x));
            by = (by.0.min(v.y), by.1.max(v.y));
        }
        assert!(
            hi.x - lo.x <= bx.1 - bx.0 + 1.0 && hi.y - lo.y <= by.1 - by.0 + 1.0,
            "{cam}"
        );
        assert!(hi.x - lo.x > 10.0, "{cam}: extents {lo:?} to {hi:?}");
        assert!(centre, "{cam}: pivot marked at the origin");
        // The outline is the pivot, then the CSV's points (same to 1e-6 mm).
        let v = &outline.vertices;
        assert_eq!(v.len(), pts.len() + 1, "{cam}");
        assert_eq!((v[0].x, v[0].y), (0.0, 0.0));
        let worst = v[1..]
            .iter()
            .zip(&pts)
            .map(|(a, b)| (a.x - b.0).hypot(a.y - b.1))
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "{cam}: {worst} mm");
        // The slew's range lies on the pitch curve: every point of it is
        // within the outline's point spacing (< 0.25 mm here) of a point of
        // the outline.
        let used = used.expect("PITCH_SLEW_RANGE polyline");
        assert!(!used.is_closed() && used.vertices.len() > 100);
        for p in &used.vertices {
            let d = pts
                .iter()
                .map(|q| (p.x - q.0).hypot(p.y - q.1))
                .fold(f64::INFINITY, f64::min);
            assert!(
                d < 0.25,
                "{cam}: a slew-range point is {d} mm off the outline"
            );
        }
    }
}

/// A result.json is held to what `report` and `robust` hold it to before
/// `simulate --design` or `gear --design` use its design: one whose design
/// gains were edited (no longer its case 4's) ran with no word (a probe
/// found it, session 28), as did one with no cases at all.
#[test]
fn an_edited_result_is_refused_as_a_design_file() {
    let dir_guard = tmp("edited_result");
    let dir = dir_guard.path();
    let good: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("results/one_beam/result.json").unwrap())
            .unwrap();
    let mut gains = good.clone();
    gains["design"]["gains"][0][0] = serde_json::json!(1e5);
    let mut no_cases = good.clone();
    no_cases["cases"] = serde_json::json!([]);
    for (name, v, needle) in [
        ("gains", gains, "design: not case 4's laws and gains"),
        ("no_cases", no_cases, "cases"),
    ] {
        let f = dir.join(format!("{name}.json"));
        std::fs::write(&f, serde_json::to_string(&v).unwrap()).unwrap();
        for cmd in ["simulate", "gear"] {
            let o = slewgear(&[
                cmd,
                "problems/one_beam.json",
                "--design",
                f.to_str().unwrap(),
            ]);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{cmd} {name}: {err}");
            assert!(err.contains(f.to_str().unwrap()), "{cmd} {name}: {err}");
            assert!(err.contains(needle), "{cmd} {name}: {err}");
        }
    }
}
