//! Sweeps (MODEL.md §9): a sharded sweep merged is the same bytes as the
//! whole one, an interrupted sweep resumed is the same as an uninterrupted
//! one, the merge refuses missing, duplicated and foreign points, and bad
//! `--vary`/`--shard` options are clear errors (exit 2).

mod common;

use common::{copy_dir, slewgear, tiny_problem};
use std::path::Path;
use std::process::Output;

/// A fresh scratch directory, removed when the guard drops (also when the
/// test fails).
fn tmp(name: &str) -> tempfile::TempDir {
    common::scratch(&format!("slewgear_sweep_{name}_"))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit 0 or 4 (a point that does not converge is written and reported,
/// not an error of the sweep).
fn finished(o: &Output) {
    assert!(
        matches!(o.status.code(), Some(0 | 4)),
        "exit {:?}: {}",
        o.status.code(),
        stderr(o)
    );
}

/// The merged outputs, which must be the same bytes however the sweep ran.
const MERGED: [&str; 5] = [
    "sweep.json",
    "sweep.md",
    "objective.svg",
    "gears.svg",
    "gains.svg",
];

fn assert_same_outputs(a: &Path, b: &Path) {
    for f in MERGED {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(
            x == y,
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

const VARY: &str = "slew.required_time_s=5:7:3";

#[test]
fn sharded_and_resumed_sweeps_equal_the_whole_one_and_merge_refuses_bad_sets() {
    let dir_guard = tmp("shards");
    let dir = dir_guard.path();
    let prob = tiny_problem(dir);
    // The whole sweep, 2 threads: base design, 3 points, merged.
    let whole = dir.join("whole");
    let o = slewgear(&[
        "sweep",
        s(&prob),
        "--vary",
        VARY,
        "--out",
        s(&whole),
        "--quiet",
    ]);
    finished(&o);
    let sweep: serde_json::Value =
        serde_json::from_slice(&std::fs::read(whole.join("sweep.json")).unwrap()).unwrap();
    let pts = sweep["points"].as_array().unwrap();
    assert_eq!(pts.len(), 3);
    for (k, p) in pts.iter().enumerate() {
        assert_eq!(p["index"], k);
        assert_eq!(p["values"][0], [5.0, 6.0, 7.0][k]);
        // Every point is a design run with its cases (or says why not).
        assert!(p["outcome"]["designed"]["cases"].as_array().unwrap().len() == 3);
    }
    // Point 1 is the base problem itself (T_req 6 s): the same optimum as
    // the base run, which it started from.
    let base: serde_json::Value =
        serde_json::from_slice(&std::fs::read(whole.join("base/result.json")).unwrap()).unwrap();
    assert_eq!(
        pts[1]["problem_hash"], base["problem_hash"],
        "point 1 is the base problem"
    );
    // Two shards on one thread each, from the base result, merged.
    let sharded = dir.join("sharded");
    for k in ["2/2", "1/2"] {
        let o = slewgear(&[
            "sweep",
            s(&prob),
            "--vary",
            VARY,
            "--shard",
            k,
            "--out",
            s(&sharded),
            "--start",
            s(&whole.join("base/result.json")),
            "--threads",
            "1",
            "--quiet",
        ]);
        finished(&o);
    }
    let shard1 = sharded.join("shard-1-of-2");
    let shard2 = sharded.join("shard-2-of-2");
    finished(&slewgear(&["merge", s(&shard1), s(&shard2)]));
    assert_same_outputs(&whole, &sharded);
    // Interrupted after one point (as if killed), then resumed.
    let resumed = dir.join("resumed");
    let args = [
        "sweep",
        s(&prob),
        "--vary",
        VARY,
        "--out",
        s(&resumed),
        "--quiet",
    ];
    let o = slewgear(&[&args[..], &["--stop-after-points", "1"]].concat());
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(!resumed.join("sweep.json").exists());
    // Without --resume the folder is refused, not overwritten.
    let o = slewgear(&args);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--resume"), "{}", stderr(&o));
    // A killed run's temporary files in a point's folder and the base's
    // are removed when the sweep resumes (they were left for ever).
    let stale = [
        resumed.join("points/p0001/.checkpoint.json.tmp999999"),
        resumed.join("base/.result.json.tmp999999"),
    ];
    for f in &stale {
        std::fs::create_dir_all(f.parent().unwrap()).unwrap();
        std::fs::write(f, "partial").unwrap();
    }
    finished(&slewgear(&[&args[..], &["--resume"]].concat()));
    for f in &stale {
        assert!(!f.exists(), "{} left", f.display());
    }
    assert_same_outputs(&whole, &resumed);
    // Another sweep into the same folder is refused.
    let o = slewgear(&[
        "sweep",
        s(&prob),
        "--vary",
        "slew.required_time_s=5:7:2",
        "--out",
        s(&resumed),
        "--resume",
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("another sweep"), "{}", stderr(&o));

    // The merge refuses: a missing shard ...
    let o = slewgear(&["merge", s(&shard1), "--out", s(&dir.join("m1"))]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("1 of 3 points missing: 1 (slew.required_time_s = 6)"),
        "{}",
        stderr(&o)
    );
    // ... a point given twice ...
    let o = slewgear(&[
        "merge",
        s(&shard1),
        s(&shard2),
        s(&shard1),
        "--out",
        s(&dir.join("m2")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("is in two places"), "{}", stderr(&o));
    // ... a point computed from another problem (its hash edited) ...
    let bad = dir.join("bad");
    copy_dir(&shard2, &bad.join("shard-2-of-2"));
    let rec = bad.join("shard-2-of-2/points/p0001/point.json");
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&rec).unwrap()).unwrap();
    v["problem_hash"] = serde_json::json!("0123456789abcdef");
    std::fs::write(&rec, serde_json::to_vec(&v).unwrap()).unwrap();
    let o = slewgear(&[
        "merge",
        s(&shard1),
        s(&bad.join("shard-2-of-2")),
        "--out",
        s(&dir.join("m3")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("computed from another problem"),
        "{}",
        stderr(&o)
    );
    // ... a shard of another sweep, and a damaged point record.
    let foreign = dir.join("foreign/shard-2-of-2");
    copy_dir(&shard2, &foreign);
    let man = foreign.join("shard.json");
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&man).unwrap()).unwrap();
    v["sweep_hash"] = serde_json::json!("ffffffffffffffff");
    std::fs::write(&man, serde_json::to_vec(&v).unwrap()).unwrap();
    let o = slewgear(&[
        "merge",
        s(&shard1),
        s(&foreign),
        "--out",
        s(&dir.join("m4")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("another sweep"), "{}", stderr(&o));
    std::fs::write(&rec, b"{\"format\": 3").unwrap();
    let o = slewgear(&[
        "merge",
        s(&shard1),
        s(&bad.join("shard-2-of-2")),
        "--out",
        s(&dir.join("m5")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("p0001/point.json"), "{}", stderr(&o));
    // ... and each refusal names what is wrong where it is: values that
    // are not the point's, a record in another point's folder, a
    // point.json that cannot be read (not passed over as missing).
    let edited = |tag: &str, edit: &dyn Fn(&Path)| {
        let d = dir.join(tag).join("shard-2-of-2");
        copy_dir(&shard2, &d);
        edit(&d.join("points"));
        let o = slewgear(&[
            "merge",
            s(&shard1),
            s(&d),
            "--out",
            s(&dir.join(tag).join("m")),
        ]);
        assert_eq!(o.status.code(), Some(2), "{tag}: {}", stderr(&o));
        stderr(&o)
    };
    let err = edited("values", &|p| {
        let rec = p.join("p0001/point.json");
        let mut v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&rec).unwrap()).unwrap();
        v["values"] = serde_json::json!([6.5]);
        std::fs::write(&rec, serde_json::to_vec(&v).unwrap()).unwrap();
    });
    assert!(
        err.contains("p0001/point.json: values [6.5] are not point 1's (slew.required_time_s = 6)"),
        "{err}"
    );
    let err = edited("moved", &|p| {
        std::fs::rename(p.join("p0001"), p.join("p0002")).unwrap();
    });
    assert!(
        err.contains("p0002/point.json: index 1 belongs in") && err.contains("points/p0001"),
        "{err}"
    );
    let err = edited("foreign_point", &|p| {
        copy_dir(&shard1.join("points/p0000"), &p.join("p0000"));
    });
    assert!(
        err.contains("p0000/point.json: point 0 is not shard 2/2's (its points are i mod 2 = 1)"),
        "{err}"
    );
    let err = edited("dangling", &|p| {
        let rec = p.join("p0001/point.json");
        std::fs::remove_file(&rec).unwrap();
        std::os::unix::fs::symlink(p.join("p0001/nothing.json"), &rec).unwrap();
    });
    assert!(err.contains("p0001/point.json: cannot read"), "{err}");
}

/// A one_beam sweep started from the committed one_beam result with case
/// 4's x edited by `edit` (the file and the output under `dir/name…`).
fn sweep_from_edited_start(
    dir: &Path,
    name: &str,
    edit: impl FnOnce(&mut serde_json::Value),
) -> Output {
    let mut r: serde_json::Value =
        serde_json::from_slice(&std::fs::read("results/one_beam/result.json").unwrap()).unwrap();
    edit(&mut r["cases"][3]["optimiser"]["x"]);
    let start = dir.join(format!("{name}_start.json"));
    std::fs::write(&start, r.to_string()).unwrap();
    slewgear(&[
        "sweep",
        "problems/one_beam.json",
        "--vary",
        "slew.required_time_s=5:7:2",
        "--start",
        s(&start),
        "--out",
        s(&dir.join(name)),
        "--quiet",
    ])
}

#[test]
fn bad_sweep_options_are_clear_errors() {
    let dir_guard = tmp("options");
    let dir = dir_guard.path();
    let prob = tiny_problem(dir);
    let out = dir.join("out");
    let cases: [(&[&str], &str); 11] = [
        (&["--vary", "slew.required_time_s=5:7"], "--vary[0]"),
        // A shard that owns no point (it ran, and wrote nothing).
        (
            &["--vary", "slew.required_time_s=5:7:3", "--shard", "5/1000"],
            "owns no point",
        ),
        (&["--vary", "slew.nothing_here=1:2:3"], "names no number"),
        (
            &["--vary", "slew.joints[0].target=1:2:3"],
            "an angle: name its unit",
        ),
        (
            &["--vary", "plant.one_beam.beam.modes=1:2:3"],
            "whole number",
        ),
        // Whole values past 2^53 are refused, not clamped to i64::MAX.
        (
            &["--vary", "simulation.max_steps=1e19:2e19:2"],
            "at most 2^53",
        ),
        (
            &["--vary", "plant.one_beam.beam.length_m=-1:1:3"],
            "at point 0",
        ),
        (
            &["--vary", "slew.required_time_s=5:7:3", "--shard", "3/2"],
            "--shard",
        ),
        (
            &["--vary", "slew.required_time_s=5:7:3", "--shard", "x"],
            "--shard",
        ),
        (
            &[
                "--vary",
                "slew.required_time_s=5:7:3",
                "--vary",
                "slew.required_time_s=1:2:2",
            ],
            "varied twice",
        ),
        (
            &[
                "--vary",
                "slew.required_time_s=5:7:3",
                "--start",
                "/nonexistent/result.json",
            ],
            "cannot read",
        ),
    ];
    for (extra, needle) in cases {
        let o = slewgear(&[&["sweep", s(&prob), "--out", s(&out), "--quiet"], extra].concat());
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{extra:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    }
    // A result of another problem as the start.
    let other = dir.join("other.json");
    std::fs::write(
        &other,
        r#"{"format": "slewgear-result-1", "problem_hash": "0000000000000000", "cases": []}"#,
    )
    .unwrap();
    let o = slewgear(&[
        "sweep",
        s(&prob),
        "--vary",
        VARY,
        "--start",
        s(&other),
        "--out",
        s(&out),
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("another problem"), "{}", stderr(&o));
    // This problem's result with a start of the wrong length (it was
    // dropped without a word, and the points started from their own).
    let o = sweep_from_edited_start(dir, "short", |x| *x = serde_json::json!([1.0, 2.0]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("cases[3].optimiser.x") && stderr(&o).contains("2 values"),
        "{}",
        stderr(&o)
    );
    // A start outside the base's box (it was clamped without a word).
    let o = sweep_from_edited_start(dir, "far", |x| x[1] = serde_json::json!(1e3));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("cases[3].optimiser.x[1]") && stderr(&o).contains("outside"),
        "{}",
        stderr(&o)
    );
    // A folder that is no shard.
    let o = slewgear(&["merge", s(&dir.join("nothing"))]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("shard.json"), "{}", stderr(&o));
}

/// `merge` checks what a point's record claims against the point's own
/// problem (it drew an edited objective of −1, an empty law and a gain of
/// 1e308 into sweep.md): each edit is refused with the point's file and
/// the field.
#[test]
fn merge_refuses_point_records_their_problem_contradicts() {
    let src = Path::new("results/one_beam-sweep-required_time_s");
    let edits: [(&str, serde_json::Value, &str); 12] = [
        (
            "/outcome/designed/cases/0/objective",
            serde_json::json!(-1.0),
            "cases[0].objective",
        ),
        (
            "/outcome/designed/cases/1/laws",
            serde_json::json!([]),
            "cases[1]: not a design",
        ),
        (
            "/outcome/designed/cases/1/gains/0/0",
            serde_json::json!(1e308),
            "cases[1]: not a design",
        ),
        (
            "/outcome/designed/case1_objective",
            serde_json::json!(0.0),
            "case1_objective",
        ),
        (
            "/outcome/designed/cases/2/feasible",
            serde_json::json!(false),
            "cases[2].feasible",
        ),
        // Numbers the case's slew does not give (each reached sweep.md).
        (
            "/outcome/designed/cases/0/objective",
            serde_json::json!(1e-30),
            "cases[0].objective: not what",
        ),
        (
            "/outcome/designed/cases/1/metrics/0/tip_ise",
            serde_json::json!(3.5e-4),
            "cases[1].metrics: not what",
        ),
        (
            "/outcome/designed/cases/2/constraints/0/value",
            serde_json::json!(-1e9),
            "cases[2].constraints: not what",
        ),
        // Claims the record's own numbers contradict (each reached
        // sweep.json or sweep.md).
        (
            "/outcome/designed/cases/0/kkt_residual",
            serde_json::json!(5.0),
            "cases[0].status: `converged`, but kkt_residual",
        ),
        (
            "/outcome/designed/cases/1/at_bounds",
            serde_json::json!(["G[7][7]", "zz"]),
            "cases[1].at_bounds: `G[7][7]`",
        ),
        (
            "/outcome/designed/cases/1/evaluations",
            serde_json::json!(u64::MAX),
            "cases[1].evaluations",
        ),
        // A point of a sweep that started from another base optimum.
        (
            "/started_from",
            serde_json::json!("0123456789abcdef"),
            "started from another base optimum",
        ),
    ];
    for (k, (pointer, value, needle)) in edits.into_iter().enumerate() {
        let dir_guard = tmp(&format!("merge_edit{k}"));
        let dir = dir_guard.path();
        let shard = dir.join("shard");
        std::fs::create_dir_all(shard.join("points")).unwrap();
        std::fs::copy(src.join("shard.json"), shard.join("shard.json")).unwrap();
        for e in std::fs::read_dir(src.join("points")).unwrap() {
            let p = e.unwrap().path();
            let to = shard.join("points").join(p.file_name().unwrap());
            std::fs::create_dir_all(&to).unwrap();
            std::fs::copy(p.join("point.json"), to.join("point.json")).unwrap();
        }
        let f = shard.join("points/p0003/point.json");
        let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap();
        if pointer == "/started_from" {
            v["started_from"] = value;
        } else {
            *v.pointer_mut(pointer)
                .unwrap_or_else(|| panic!("{pointer}")) = value;
        }
        std::fs::write(&f, v.to_string()).unwrap();
        let o = slewgear(&["merge", s(&shard), "--out", s(&dir.join("merged"))]);
        assert_eq!(o.status.code(), Some(2), "{pointer}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(
            err.contains("p0003/point.json") && err.contains(needle),
            "{pointer}: {err}"
        );
    }
}
