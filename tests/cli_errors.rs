//! Bad problem files: each is rejected with the offending field's path and
//! the reason, exit code 2, never a panic.

mod common;

use serde_json::{json, Value};
use std::process::Command;

/// A fresh scratch directory `slewgear_<what>_…`, removed when the guard
/// drops (also when the test fails).
fn scratch(what: &str) -> tempfile::TempDir {
    common::scratch(&format!("slewgear_{what}_"))
}

fn base() -> Value {
    serde_json::from_str(&std::fs::read_to_string("problems/one_beam.json").unwrap()).unwrap()
}

/// Runs `slewgear check` on `text`; returns (exit code, stderr).
fn check_text(name: &str, text: &str) -> (i32, String) {
    let dir = scratch("cli");
    let f = dir.path().join(format!("{name}.json"));
    std::fs::write(&f, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .arg("check")
        .arg(&f)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!err.contains("panicked"), "{err}");
    (out.status.code().unwrap_or(-1), err)
}

fn rejected(name: &str, v: Value, path: &str, reason: &str) {
    let (code, err) = check_text(name, &serde_json::to_string_pretty(&v).unwrap());
    assert_eq!(code, 2, "{name}: {err}");
    assert!(err.contains(path), "{name}: no path `{path}` in: {err}");
    assert!(
        err.contains(reason),
        "{name}: no reason `{reason}` in: {err}"
    );
}

/// `base()` with one field changed passes `check`.
fn accepted(name: &str, pointer: &str, new: Value) {
    let mut v = base();
    set(&mut v, pointer, new);
    let (code, err) = check_text(name, &v.to_string());
    assert_eq!(code, 0, "{name}: {err}");
}

fn set(v: &mut Value, pointer: &str, new: Value) {
    *v.pointer_mut(pointer)
        .unwrap_or_else(|| panic!("{pointer}")) = new;
}

#[test]
fn shipped_problems_pass() {
    for f in ["one_beam", "two_beam", "gear_example"] {
        let out = Command::new(env!("CARGO_BIN_EXE_slewgear"))
            .args(["check", &format!("problems/{f}.json")])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{f}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn malformed_json() {
    let (code, err) = check_text("malformed", "{\"name\": \"x\", \"pairs\": [");
    assert_eq!(code, 2);
    assert!(err.contains("EOF"), "{err}");
}

#[test]
fn unknown_field() {
    let mut v = base();
    v["plant"]["one_beam"]["beam"]["lenght_m"] = json!(1.0);
    rejected(
        "unknown",
        v,
        "plant.one_beam.beam",
        "unknown field `lenght_m`",
    );
}

#[test]
fn wrong_type() {
    let mut v = base();
    set(&mut v, "/plant/one_beam/beam/modes", json!("three"));
    rejected("wrongtype", v, "plant.one_beam.beam.modes", "invalid type");
}

#[test]
fn missing_required_field() {
    let mut v = base();
    v["plant"]["one_beam"]["drive"]["motor"]
        .as_object_mut()
        .unwrap()
        .remove("resistance_ohm");
    rejected(
        "missing",
        v,
        "plant.one_beam.drive.motor",
        "missing field `resistance_ohm`",
    );
}

#[test]
fn missing_angle_unit() {
    let mut v = base();
    set(&mut v, "/slew/joints/0/target", json!(90));
    rejected("nounit", v, "slew.joints[0].target", "missing unit");
}

#[test]
fn negative_length() {
    let mut v = base();
    set(&mut v, "/plant/one_beam/beam/length_m", json!(-1.0));
    rejected("neglength", v, "plant.one_beam.beam.length_m", "positive");
}

#[test]
fn zero_mass_density() {
    let mut v = base();
    set(&mut v, "/plant/one_beam/beam/density_kg_m3", json!(0.0));
    rejected(
        "zeromass",
        v,
        "plant.one_beam.beam.density_kg_m3",
        "positive",
    );
}

#[test]
fn negative_payload_mass() {
    let mut v = base();
    v["plant"]["one_beam"]["payload"] = json!({"mass_kg": -0.1, "inertia_kg_m2": 0.0});
    rejected(
        "negpayload",
        v,
        "plant.one_beam.payload.mass_kg",
        "not negative",
    );
}

#[test]
fn non_positive_inertia() {
    let mut v = base();
    set(&mut v, "/plant/one_beam/hub_inertia_kg_m2", json!(0.0));
    rejected("inertia", v, "plant.one_beam.hub_inertia_kg_m2", "positive");
}

#[test]
fn non_positive_resistance() {
    let mut v = base();
    set(
        &mut v,
        "/plant/one_beam/drive/motor/resistance_ohm",
        json!(-2.0),
    );
    rejected(
        "resistance",
        v,
        "plant.one_beam.drive.motor.resistance_ohm",
        "positive",
    );
}

#[test]
fn non_positive_centre_distance() {
    let mut v = base();
    set(&mut v, "/pairs/0/center_distance_m", json!(0.0));
    rejected("centre", v, "pairs[0].center_distance_m", "positive");
}

#[test]
fn crossed_bounds() {
    let mut v = base();
    set(&mut v, "/design/c2_bounds", json!({"rad": [5.0, 1.0]}));
    rejected("crossed", v, "design.c2_bounds", "bounds crossed");
}

#[test]
fn c1_not_above_margin() {
    let mut v = base();
    set(&mut v, "/pairs/0/law/hyperbolic/c1", json!({"deg": 4.0}));
    rejected(
        "c1margin",
        v,
        "pairs[0].law.hyperbolic.c1",
        "must exceed the design margin",
    );
}

#[test]
fn gauge_outside_beam() {
    let mut v = base();
    set(
        &mut v,
        "/plant/one_beam/sensors/gauge_positions_m/2",
        json!(1.2),
    );
    rejected(
        "gauge",
        v,
        "plant.one_beam.sensors.gauge_positions_m[2]",
        "outside the beam",
    );
}

#[test]
fn zero_modes() {
    let mut v = base();
    set(&mut v, "/plant/one_beam/beam/modes", json!(0));
    rejected(
        "modes",
        v,
        "plant.one_beam.beam.modes",
        "at least one assumed mode",
    );
}

#[test]
fn mis_sized_gain_matrix() {
    let mut v = base();
    v["control"]["gains"] = json!([[1.0, 2.0, 3.0]]);
    rejected("gains", v, "control.gains[0]", "G is 1 × 5");
}

#[test]
fn several_errors_are_all_reported() {
    let mut v = base();
    set(&mut v, "/plant/one_beam/beam/length_m", json!(-1.0));
    set(&mut v, "/pairs/0/center_distance_m", json!(-0.1));
    let (code, err) = check_text("several", &v.to_string());
    assert_eq!(code, 2);
    assert!(
        err.contains("beam.length_m") && err.contains("center_distance_m"),
        "{err}"
    );
}

#[test]
fn missing_file_is_a_clear_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .args(["gear", "no/such/file.json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read"));
}

#[test]
fn an_objective_of_zero_weights_is_rejected() {
    let mut v = base();
    set(&mut v, "/design/objective", json!({"tip_ise": 0.0}));
    rejected("zero_weights", v, "design.objective", "every weight is 0");
}

#[test]
fn crossed_n0_bounds_are_rejected() {
    let mut v = base();
    v["design"]["n0_bounds"] = json!([2.0, 1.0]);
    rejected("n0_crossed", v, "design.n0_bounds", "bounds crossed");
}

#[test]
fn design_options_are_checked_before_any_work() {
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_slewgear"))
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(!err.contains("panicked"), "{err}");
        (out.status.code().unwrap_or(-1), err)
    };
    let (code, err) = run(&["design", "problems/one_beam.json", "--threads", "100000000"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--threads"), "{err}");
    // A negative count is the option's value, refused by name (clap took
    // `-1` for a flag and suggested `-- -1`).
    for args in [
        &["design", "problems/one_beam.json", "--threads", "-1"][..],
        &[
            "robust",
            "problems/one_beam_uncertain.json",
            "--design",
            "x",
            "--seed",
            "-1",
        ],
        &[
            "robust",
            "problems/one_beam_uncertain.json",
            "--design",
            "x",
            "--samples",
            "-4",
        ],
        &[
            "sweep",
            "problems/one_beam.json",
            "--vary",
            "slew.required_time_s=5:7:2",
            "--shard",
            "-1/2",
        ],
    ] {
        let (code, err) = run(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        let option = args[args.len() - 2];
        assert!(
            err.contains(option) && !err.contains("-- -"),
            "{args:?}: {err}"
        );
    }
    // An output folder under a file: a bad option, the path named.
    let dir = scratch("file");
    let file = dir.path().join("afile");
    std::fs::write(&file, "x").unwrap();
    let under = file.join("sub");
    let (code, err) = run(&[
        "design",
        "problems/one_beam.json",
        "--quiet",
        "--out",
        under.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains(under.to_str().unwrap()), "{err}");
}

#[test]
fn ks_sharpness_out_of_range() {
    let mut v = base();
    v["design"]["time_maxima"] = json!({"ks": {"rho": 0.0}});
    rejected(
        "ks_rho",
        v,
        "design.time_maxima.ks.rho",
        "must be in [1, 1e4]",
    );
}

#[test]
fn every_time_maxima_form_is_accepted() {
    for form in [
        json!("peaks_then_ks"),
        json!("both"),
        json!("peaks"),
        json!({"ks": {"rho": 100.0}}),
    ] {
        let mut v = base();
        v["design"]["time_maxima"] = form.clone();
        let (code, err) = check_text("time_maxima", &serde_json::to_string(&v).unwrap());
        assert_eq!(code, 0, "{form}: {err}");
    }
    let mut v = base();
    v["design"]["time_maxima"] = json!("fastest");
    rejected(
        "time_maxima_unknown",
        v,
        "design.time_maxima",
        "unknown variant",
    );
}

/// Values a schema admits but no slew can be run with: a horizon of 1e308 s
/// panicked building its windows (capacity overflow), 1e9 s aborted on a
/// 192 GB allocation, a multistart of 10¹² ran out of memory, an rtol of
/// 1e-300 asks for digits below round-off.
#[test]
fn absurd_sizes_are_refused() {
    for (name, pointer, value, reason) in [
        (
            "huge_horizon",
            "/slew/duration_s",
            json!(1e308),
            "outside [0.001, 900] s",
        ),
        (
            "long_horizon",
            "/slew/duration_s",
            json!(1e9),
            "outside [0.001, 900] s",
        ),
        (
            "tiny_required",
            "/slew/required_time_s",
            json!(1e-300),
            "outside [0.001, 900] s",
        ),
        (
            "huge_multistart",
            "/design/multistart",
            json!(1_000_000_000_000u64),
            "must be 1 to 1024",
        ),
        (
            "tiny_rtol",
            "/simulation/rtol",
            json!(1e-300),
            "must be in [1e-14, 0.01]",
        ),
        (
            "loose_rtol",
            "/simulation/rtol",
            json!(0.03),
            "must be in [1e-14, 0.01]",
        ),
    ] {
        let mut v = base();
        set(&mut v, pointer, value);
        let path = pointer[1..].replace('/', ".");
        rejected(name, v, &path, reason);
    }
}

/// `--out` naming a file (or a path under one) is a bad option, refused
/// before any work (exit 2), for every command that writes.
#[test]
fn an_output_folder_that_is_a_file_is_a_bad_option() {
    let dir_guard = scratch("out");
    let dir = dir_guard.path();
    let file = dir.join("afile");
    std::fs::write(&file, "x").unwrap();
    let under = file.join("sub");
    // A folder nothing can be made in (it was exit 1, after the run's work
    // for robust and merge): /proc takes no new entries, even for root.
    let unwritable = std::path::PathBuf::from("/proc/slewgear_out");
    // A link to a folder that does not exist: exit 1 with "File exists"
    // once the command tried to make it.
    let dangling = dir.join("dangling");
    std::os::unix::fs::symlink(dir.join("nowhere/deeper"), &dangling).unwrap();
    for args in [
        vec!["design", "problems/one_beam.json", "--out"],
        vec!["simulate", "problems/one_beam.json", "--out"],
        vec!["gear", "problems/gear_example.json", "--out"],
        vec!["report", "problems/one_beam.json", "--out"],
        vec![
            "robust",
            "problems/one_beam_uncertain.json",
            "--design",
            "results/one_beam_uncertain/result.json",
            "--out",
        ],
        vec!["merge", "results/one_beam-sweep-required_time_s", "--out"],
    ] {
        for out in [&file, &under, &unwritable, &dangling] {
            let o = Command::new(env!("CARGO_BIN_EXE_slewgear"))
                .args(&args)
                .arg(out)
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(
                o.status.code(),
                Some(2),
                "{args:?} {}: {err}",
                out.display()
            );
            assert!(err.contains("--out"), "{args:?}: {err}");
        }
    }
}

/// An LQR the problem's plant and weights cannot have (Q = 0 leaves the
/// undamped modes on the imaginary axis) is the file's fault: exit 2, the
/// file and the field named (it was exit 1 without either).
#[test]
fn an_lqr_the_weights_cannot_give_is_bad_input() {
    let mut v = base();
    let n = v
        .pointer("/control/lqr/q_diag")
        .unwrap()
        .as_array()
        .unwrap()
        .len();
    set(&mut v, "/control/lqr/q_diag", json!(vec![0.0; n]));
    let dir_guard = scratch("lqr");
    let dir = dir_guard.path();
    let f = dir.join("q_zero.json");
    std::fs::write(&f, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    // `check` builds the study as every command does, so it refuses the
    // file too (it said "ok" to a file every command refused).
    for command in ["simulate", "check"] {
        let o = Command::new(env!("CARGO_BIN_EXE_slewgear"))
            .arg(command)
            .arg(&f)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{command}: {err}");
        assert!(
            err.contains("q_zero.json") && err.contains("control.lqr"),
            "{command}: {err}"
        );
    }
}

/// A file holds one JSON object: text after it was read past, and an array
/// of the fields in order was taken for the object. An editor's byte-order
/// mark is no error.
#[test]
fn one_json_object_per_file() {
    let text = serde_json::to_string_pretty(&base()).unwrap();
    let (code, err) = check_text("trailing", &format!("{text}\n{{\"x\": 1}}"));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("text after the object"), "{err}");
    let fields: Vec<Value> = base().as_object().unwrap().values().cloned().collect();
    let (code, err) = check_text("array", &serde_json::to_string(&fields).unwrap());
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not a JSON object"), "{err}");
    let (code, err) = check_text("bom", &format!("\u{feff}{text}"));
    assert_eq!(code, 0, "{err}");
}

/// A pair's ratio must stay within [1e-3, 1e3] over its range: c2 = 1e300
/// rad gave `gear` an arc length of NaN and exit 0.
#[test]
fn a_ratio_no_gear_can_have_is_refused() {
    let mut v = base();
    set(
        &mut v,
        "/pairs/0/law",
        json!({"hyperbolic": {"c1": {"rad": 1.0}, "c2": {"rad": 1e300}}}),
    );
    rejected(
        "huge_ratio",
        v,
        "pairs[0].law.hyperbolic",
        "outside [0.001, 1000]",
    );
}

/// A key given twice in `design.objective` was taken silently (the last
/// won); a mode count near 2⁶⁴ added a second error about a state of
/// dimension 0 (an overflowed 1 + modes).
#[test]
fn a_repeated_objective_key_and_an_absurd_mode_count() {
    let text = std::fs::read_to_string("problems/one_beam.json").unwrap();
    let twice = text.replacen("\"tip_ise\": 1.0", "\"tip_ise\": 0.0, \"tip_ise\": 1.0", 1);
    assert_ne!(twice, text);
    let (code, err) = check_text("objective_twice", &twice);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("design.objective") && err.contains("given twice"),
        "{err}"
    );
    let mut v = base();
    set(&mut v, "/plant/one_beam/beam/modes", json!(u64::MAX));
    let (code, err) = check_text("modes_max", &serde_json::to_string(&v).unwrap());
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("plant.one_beam.beam.modes"), "{err}");
    assert!(!err.contains("q_diag"), "{err}");
}

/// An objective weighting a name that is no metric (a typo) is refused with
/// the name and the metrics it could weight; a metric the slew computes but
/// an objective cannot weight (settling_time, an Option) likewise.
#[test]
fn an_objective_on_an_unknown_metric_names_it_and_the_known_ones() {
    for name in ["tip_isee", "settling_time"] {
        let mut v = base();
        set(
            &mut v,
            "/design/objective",
            json!({ "tip_ise": 1.0, name: 1.0 }),
        );
        let (code, err) = check_text("objective_unknown", &serde_json::to_string(&v).unwrap());
        assert_eq!(code, 2, "{err}");
        assert!(
            err.contains("design.objective") && err.contains(name) && err.contains("tip_rms"),
            "{err}"
        );
    }
}

/// Plants no design can be made for are refused by `check` (they passed
/// it: the diagnosis ran only when the LQR failed, and a 1e12 kg·m² hub
/// gave an LQR whose loop sat at Re λ = 0): a drive without authority, a
/// mass matrix without accurate digits. Gear pairs whose size overflows
/// their arc lengths likewise.
#[test]
fn plants_and_pairs_no_design_can_use_are_refused_by_check() {
    let mut v = base();
    set(
        &mut v,
        "/plant/one_beam/drive/motor/max_voltage_v",
        json!(1e-300),
    );
    rejected("no_authority", v, "plant", "can accelerate its joint");
    let mut v = base();
    set(&mut v, "/plant/one_beam/hub_inertia_kg_m2", json!(1e12));
    rejected("huge_hub", v, "plant", "ill-conditioned");
    for cd in [1e300, 1e-300] {
        let mut v = base();
        set(&mut v, "/pairs/0/center_distance_m", json!(cd));
        rejected("center_distance", v, "pairs[0].center_distance_m", "apart");
    }
}

/// An uncertain parameter given twice (the second silently won), and a
/// range end whose plant no design can use (a robust run then lost every
/// sample), are refused by `check` with the entry's path.
#[test]
fn uncertainty_given_twice_or_ending_in_an_unusable_plant_is_refused() {
    let uncertain = || -> Value {
        serde_json::from_str(&std::fs::read_to_string("problems/one_beam_uncertain.json").unwrap())
            .unwrap()
    };
    let mut v = uncertain();
    let first = v["uncertainty"][0].clone();
    v["uncertainty"].as_array_mut().unwrap().push(first);
    let n = v["uncertainty"].as_array().unwrap().len() - 1;
    rejected(
        "uncertain_twice",
        v,
        &format!("uncertainty[{n}].path"),
        "uncertain already (uncertainty[0])",
    );
    let mut v = uncertain();
    v["uncertainty"].as_array_mut().unwrap().push(json!({
        "path": "plant.one_beam.beam.length_m",
        "distribution": {"uniform": {"lo": 1.0, "hi": 1e12}}
    }));
    let n = v["uncertainty"].as_array().unwrap().len() - 1;
    rejected(
        "uncertain_end",
        v,
        &format!("uncertainty[{n}].distribution"),
        "at its end 1e12",
    );
}

/// A section written as a JSON array of its fields in order was taken
/// (serde's derived structs accept both; `"simulation": ["dopri5", 0.01,
/// 1e-6, 50]` ran with max_steps = 50): refused with its path, in problem
/// and design files alike.
#[test]
fn a_section_written_as_an_array_is_refused() {
    let mut v = base();
    set(&mut v, "/simulation", json!(["dopri5", 0.01, 1e-6, 50]));
    rejected("positional_simulation", v, "simulation", "not an array");
    let mut v = base();
    let limits = v["pairs"][0]["limits"].clone();
    let fields: Vec<Value> = ["band_limit", "min_radius_fraction", "min_convexity_margin"]
        .iter()
        .map(|k| limits[*k].clone())
        .collect();
    set(&mut v, "/pairs/0/limits", Value::Array(fields));
    rejected("positional_limits", v, "pairs[0].limits", "not an array");
    // A design file's law.
    let dir_guard = scratch("cli_pos");
    let dir = dir_guard.path();
    let mut d: Value =
        serde_json::from_str(&std::fs::read_to_string("results/one_beam/design.json").unwrap())
            .unwrap();
    let c = d["laws"][0]["hyperbolic"].clone();
    d["laws"][0]["hyperbolic"] = json!([c["c1"], c["c2"]]);
    let f = dir.join("design.json");
    std::fs::write(&f, d.to_string()).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .args(["simulate", "problems/one_beam.json", "--design"])
        .arg(&f)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("laws[0].hyperbolic") && err.contains("not an array"),
        "{err}"
    );
}

/// Session 16's hostile-input pass: values `check` took that a run could
/// not (memory, a quantised objective, minutes of search, a first step that
/// never passes), each refused with its field.
#[test]
fn limits_a_run_cannot_work_with_are_refused() {
    let mut v = base();
    let gauges: Vec<f64> = (0..17).map(|k| 0.05 * (k + 1) as f64).collect();
    set(
        &mut v,
        "/plant/one_beam/sensors/gauge_positions_m",
        json!(gauges),
    );
    rejected(
        "gauges",
        v,
        "plant.one_beam.sensors.gauge_positions_m",
        "17 gauges: at most 16",
    );
    for w in [1e-318, 1e300] {
        let mut v = base();
        set(&mut v, "/design/objective", json!({"tip_ise": w}));
        rejected(
            "weight",
            v,
            "design.objective.tip_ise",
            "between 1e-100 and 1e100",
        );
    }
    let mut v = base();
    set(
        &mut v,
        "/design/constraints/min_stability_margin_per_s",
        json!(1e300),
    );
    rejected(
        "margin",
        v,
        "design.constraints.min_stability_margin_per_s",
        "1e300 /s: at most 1000 /s",
    );
    let mut v = base();
    set(&mut v, "/simulation/atol", json!(1e-300));
    rejected("atol", v, "simulation.atol", "at least 1e-15 rad");
    // Numbers in messages in e-notation, not 300 digits.
    let mut v = base();
    set(&mut v, "/pairs/0/design_margin", json!({"deg": 1e300}));
    let (code, err) = check_text("margin_huge", &v.to_string());
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("e298"), "{err}");
    assert!(!err.contains("000000000000"), "{err}");
    let mut v = base();
    set(&mut v, "/plant/one_beam/beam/length_m", json!(1e300));
    let (code, err) = check_text("length_huge", &v.to_string());
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not finite"), "{err}");
    assert!(!err.contains("NaN"), "{err}");
}

/// Uncertainty that changes no slew a robust evaluation makes (a design
/// carries its own gains), and a factor of a nominal 0: both were run and
/// reported with a spread of 1e-17 and every constraint holding.
#[test]
fn uncertainty_that_varies_nothing_is_refused() {
    let base: Value =
        serde_json::from_str(&std::fs::read_to_string("problems/one_beam_uncertain.json").unwrap())
            .unwrap();
    let mut v = base.clone();
    v["uncertainty"]
        .as_array_mut()
        .unwrap()
        .push(json!({"path": "control.lqr.r_diag[0]", "distribution": {"uniform": {"lo": 0.1, "hi": 10.0}}}));
    let k = v["uncertainty"].as_array().unwrap().len() - 1;
    rejected(
        "uncertain_control",
        v,
        &format!("uncertainty[{k}].path"),
        "is not a plant parameter, and only those (`plant.…`) can be uncertain: a design carries its own gains",
    );
    // A limit or the slew is the design's brief, and a sweep varies it.
    let mut v = base.clone();
    v["uncertainty"]
        .as_array_mut()
        .unwrap()
        .push(json!({"path": "slew.required_time_s", "distribution": {"uniform": {"lo": 5.0, "hi": 7.0}}}));
    let k = v["uncertainty"].as_array().unwrap().len() - 1;
    rejected(
        "uncertain_slew",
        v,
        &format!("uncertainty[{k}].path"),
        "`slew.required_time_s` is not a plant parameter",
    );
    // The payload's nominal inertia is 0 in this problem.
    let mut v = base;
    v["uncertainty"]
        .as_array_mut()
        .unwrap()
        .push(json!({"path": "plant.one_beam.payload.inertia_kg_m2", "relative": true, "distribution": {"uniform": {"lo": 0.5, "hi": 2.0}}}));
    let k = v["uncertainty"].as_array().unwrap().len() - 1;
    rejected(
        "relative_zero",
        v,
        &format!("uncertainty[{k}].relative"),
        "nominal value is 0",
    );
}

#[test]
fn a_slew_no_band_wrapped_pair_can_make_is_refused() {
    // The driven cam turns the slew plus the margin at both ends whatever
    // the law: 330° + 2 × 5° is beyond the 300° band limit.
    let mut v = base();
    set(&mut v, "/slew/joints/0/target", json!({"deg": 330.0}));
    rejected(
        "slew330",
        v,
        "pairs[0].limits.band_limit",
        "the driven cam turns the slew (330.0°) plus the design margin at both ends (2 × 5.0°), 340.0°",
    );
    // 290° + 10° is exactly the limit: accepted.
    accepted("slew290", "/slew/joints/0/target", json!({"deg": 290.0}));
}

#[test]
fn a_required_time_that_leaves_no_residual_window_is_refused() {
    let mut v = base();
    let t = v["slew"]["duration_s"].as_f64().unwrap();
    for (name, tr) in [("treq_eq", t), ("treq_short", t - 0.05)] {
        set(&mut v, "/slew/required_time_s", json!(tr));
        rejected(
            name,
            v.clone(),
            "slew.required_time_s",
            "the residual limits are checked over [T_req, T], so it needs at least 0.1 s",
        );
    }
}

#[test]
fn two_gauges_at_one_place_are_refused() {
    let mut v = base();
    let x = v["plant"]["one_beam"]["sensors"]["gauge_positions_m"][0].clone();
    set(&mut v, "/plant/one_beam/sensors/gauge_positions_m/2", x);
    rejected(
        "gauge_twice",
        v,
        "plant.one_beam.sensors.gauge_positions_m[2]",
        "repeats plant.one_beam.sensors.gauge_positions_m[0]",
    );
}

#[test]
fn two_gauges_a_rounding_apart_are_refused() {
    let mut v = base();
    let x = v["plant"]["one_beam"]["sensors"]["gauge_positions_m"][0]
        .as_f64()
        .unwrap();
    set(
        &mut v,
        "/plant/one_beam/sensors/gauge_positions_m/1",
        json!(x + 1e-15),
    );
    rejected(
        "gauge_near_twice",
        v,
        "plant.one_beam.sensors.gauge_positions_m[1]",
        "repeats plant.one_beam.sensors.gauge_positions_m[0]",
    );
}

/// A section that names its kind by its only key (the plant, a pair's law)
/// with none or two is told which kinds there are, not "expected value".
#[test]
fn a_kind_section_with_no_kind_or_two_names_the_kinds() {
    let mut v = base();
    set(&mut v, "/plant", json!({}));
    rejected(
        "plant_none",
        v,
        "plant",
        "empty: name one kind (`one_beam` or `two_beam`) as the object's only key",
    );
    // The kinds are asked of the section alone: an error in a section read
    // before it (`control`, `design` sort first) hid them, and a kind with
    // fields was advised as a string (`"one_beam"`, which the schema
    // refuses inside the kind, not at `plant`).
    for (pointer, bad) in [
        ("/control/lqr/q_diag", json!("x")),
        ("/design/objective", json!({"tip_ise": "a"})),
    ] {
        let mut v = base();
        set(&mut v, pointer, bad);
        // The plant first in the text, as in the shipped files (serde
        // reports the first error it reads).
        let rest = v.as_object_mut().unwrap();
        rest.remove("plant");
        let rest = Value::Object(rest.clone()).to_string();
        let text = format!("{{\"plant\": {{}}, {}", &rest[1..]);
        let (code, err) = check_text("plant_none_beside", &text);
        assert_eq!(code, 2, "{err}");
        assert!(
            err.contains(
                "plant: empty: name one kind (`one_beam` or `two_beam`) as the object's only key"
            ),
            "{pointer}: {err}"
        );
    }
    let mut v = base();
    let beam = v["plant"]["one_beam"].clone();
    set(
        &mut v,
        "/plant",
        json!({"one_beam": beam.clone(), "two_beam": beam}),
    );
    rejected(
        "plant_two",
        v,
        "plant",
        "2 kinds given (one_beam, two_beam): name one kind (`one_beam` or `two_beam`)",
    );
    let mut v = base();
    let law = v["pairs"][0]["law"]["hyperbolic"].clone();
    set(
        &mut v,
        "/pairs/0/law",
        json!({"hyperbolic": law, "constant": {"ratio": 1.0}}),
    );
    rejected(
        "law_two",
        v,
        "pairs[0].law",
        "2 kinds given (constant, hyperbolic): name one kind (one of `hyperbolic`, `constant`",
    );
    // A kind without fields is written as a string, and the message says so.
    let mut v = base();
    v["simulation"]["integrator"] = json!({});
    rejected(
        "integrator_none",
        v,
        "simulation.integrator",
        "as a string for a kind without fields (\"auto\"), else as an object's only key",
    );
    // One kind twice (a JSON object keeps one of a repeated key).
    let text = std::fs::read_to_string("problems/one_beam.json").unwrap();
    let beam = base()["plant"]["one_beam"].to_string();
    let twice = text.replacen(
        "\"plant\": {",
        &format!("\"plant\": {{\"one_beam\": {beam},"),
        1,
    );
    let (code, err) = check_text("plant_twice", &twice);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("plant: `one_beam` given twice"), "{err}");
}

/// Overshoot and undershoot limits are fractions of the slew: above 1 is
/// a percentage written as a number (5 for 5 %), refused.
#[test]
fn a_percentage_limit_is_refused() {
    for field in ["max_overshoot", "max_undershoot"] {
        let mut v = base();
        set(&mut v, &format!("/design/constraints/{field}"), json!(5.0));
        rejected(
            field,
            v,
            &format!("design.constraints.{field}"),
            "a fraction of the slew, at most 1 (0.05 for 5 %)",
        );
    }
    accepted(
        "overshoot_1",
        "/design/constraints/max_overshoot",
        json!(1.0),
    );
}

/// A beam a tenth of its length thick is not slender: the Euler–Bernoulli
/// model does not hold (a 1 m block passed `check`, and `simulate` then
/// blamed max_steps).
#[test]
fn a_block_is_no_beam() {
    let mut v = base();
    set(&mut v, "/plant/one_beam/beam/thickness_m", json!(1.0));
    rejected(
        "block",
        v,
        "plant.one_beam.beam.thickness_m",
        "1 m for a 1 m beam: the model is a slender (Euler–Bernoulli) beam",
    );
    accepted("tenth", "/plant/one_beam/beam/thickness_m", json!(0.1));
}

/// A rule checked at both ends of a range says so once.
#[test]
fn an_error_is_listed_once() {
    let mut v = base();
    set(&mut v, "/pairs/0/law/hyperbolic/c1", json!({"rad": 1e300}));
    let (code, err) = check_text("c1_huge", &v.to_string());
    assert_eq!(code, 2, "{err}");
    let line = "the ratio reaches";
    assert_eq!(err.matches(line).count(), 1, "{err}");
}

/// An empty file is called empty.
#[test]
fn an_empty_file_is_called_empty() {
    let (code, err) = check_text("empty", "  \n");
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("empty: the file holds one JSON object"),
        "{err}"
    );
}

/// A start law outside the design's bounds runs from the nearest bound
/// (so a sweep over the bounds keeps its start), and the run says so first.
#[test]
fn a_start_law_outside_the_bounds_is_noted() {
    let mut v = base();
    set(&mut v, "/design/c1_bounds", json!({"rad": [2.0, 10.0]}));
    let dir_guard = scratch("c1start");
    let dir = dir_guard.path();
    let f = dir.join("p.json");
    std::fs::write(&f, v.to_string()).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .args(["design", "--quiet", "--stop-after", "1", "--out"])
        .arg(dir.join("out"))
        .arg(&f)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    let c1 = v["pairs"][0]["law"]["hyperbolic"]["c1"]["rad"]
        .as_f64()
        .unwrap();
    assert!(
        err.starts_with(&format!(
            "note: pairs[0].law.hyperbolic.c1 = {c1} rad lies outside design.c1_bounds [2, 10] rad: case 4 starts from 2 rad"
        )),
        "{err}"
    );
}

/// A valid file whose plant no slew can be integrated for within the step
/// limit is refused by `design` before any optimisation, naming the limit
/// and the fastest mode, exit 2: a beam 1e5 times stiffer than steel (its
/// fastest closed-loop mode near 6.5 kHz takes ~10⁶ verification steps
/// over 10 s; before, exit 1 and "integrator choice: evaluation failed:
/// more than 200000 steps"), and one_beam with `max_steps` 1000, which the
/// scoring slews need more than (a review's case: it passed the first
/// version of the check, which tried the verification's limit only).
#[test]
fn a_plant_too_stiff_for_the_step_limit_is_refused_by_design() {
    let mut stiff = base();
    set(
        &mut stiff,
        "/plant/one_beam/beam/youngs_modulus_pa",
        json!(1e16),
    );
    let mut short = base();
    short["simulation"] = json!({"max_steps": 1000});
    for (name, v) in [("stiff", stiff), ("short", short)] {
        let dir_guard = scratch(&format!("cli_{name}"));
        let dir = dir_guard.path();
        let f = dir.join(format!("{name}.json"));
        std::fs::write(&f, serde_json::to_string_pretty(&v).unwrap()).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_slewgear"))
            .arg("design")
            .arg(&f)
            .arg("--out")
            .arg(dir.join("out"))
            .arg("--quiet")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        // Named by the field to change, after the file.
        let field = format!("{name}.json: simulation.max_steps: case 1's slew");
        for part in [
            &field[..],
            "fastest mode",
            "Hz",
            "raise simulation.max_steps",
        ] {
            assert!(err.contains(part), "{name}: no `{part}` in: {err}");
        }
        assert!(!dir.join("out/result.json").exists(), "{name}");
    }
}

/// c1 and c2 each positive whose quotient rounds to 0 (found by a
/// session-25 probe): before, `check` passed the law, `gear --out` wrote
/// CSV and DXF full of NaN and `simulate` and `design` failed with exit 1.
#[test]
fn a_ratio_that_rounds_to_zero_is_refused() {
    // Under- and overflow (c1 just past the 5° design margin, 0.0873 rad).
    for (c1, c2) in [(1e200, 1e-200), (1e308, 1e-308), (0.0873, 1e306)] {
        let mut v = base();
        set(
            &mut v,
            "/pairs/0/law",
            json!({"hyperbolic": {"c1": {"rad": c1}, "c2": {"rad": c2}}}),
        );
        rejected(
            "ratio_zero",
            v,
            "pairs[0].law.hyperbolic",
            "not a positive finite number",
        );
    }
}

/// The model's clamped–free modes have no curvature at x = L, so a gauge
/// at the tip measures nothing (its G₀ column was 1e-17), with or
/// without a payload; refused as the field it is.
#[test]
fn a_gauge_at_the_tip_is_refused() {
    let mut v = base();
    let length = v["plant"]["one_beam"]["beam"]["length_m"].clone();
    set(
        &mut v,
        "/plant/one_beam/sensors/gauge_positions_m/2",
        length,
    );
    rejected(
        "gauge_tip",
        v,
        "plant.one_beam.sensors.gauge_positions_m[2]",
        "reads zero strain in every mode",
    );
    let mut v: Value =
        serde_json::from_str(&std::fs::read_to_string("problems/two_beam.json").unwrap()).unwrap();
    set(
        &mut v,
        "/plant/two_beam/sensors/0/gauge_positions_fraction/2",
        json!(1.0),
    );
    rejected(
        "gauge_tip_two_beam",
        v,
        "plant.two_beam.sensors[0].gauge_positions_fraction[2]",
        "reads zero strain in every mode",
    );
}

/// T_req = T − 0.1 s leaves exactly the minimum dwell; it was refused
/// because 10 − 9.9 rounds to 0.0999…96. An absurd horizon is named in
/// a readable number (it was printed with all 301 digits).
#[test]
fn the_dwell_and_the_horizon_are_judged_as_written() {
    let mut v = base();
    let t = v["slew"]["duration_s"].as_f64().unwrap();
    set(&mut v, "/slew/required_time_s", json!(t - 0.1));
    let (code, err) = check_text("dwell", &serde_json::to_string_pretty(&v).unwrap());
    assert_eq!(code, 0, "{err}");
    let mut v = base();
    set(&mut v, "/slew/duration_s", json!(1e300));
    let (code, err) = check_text("horizon", &serde_json::to_string_pretty(&v).unwrap());
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("slew.duration_s: 1e300 s is outside"), "{err}");
}

/// A huge array is refused by its length alone (its 100 000 entries are
/// not checked one by one), and a listing of many errors stops after 50
/// with their count (it wrote a line per entry: 64 MB).
#[test]
fn a_flood_of_field_errors_is_cut_short() {
    let mut v = base();
    set(
        &mut v,
        "/plant/one_beam/sensors/gauge_positions_m",
        json!(vec![0.5; 100_000]),
    );
    let (code, err) = check_text("flood", &serde_json::to_string(&v).unwrap());
    assert_eq!(code, 2);
    assert!(
        err.contains("at most 16"),
        "{}",
        &err[..err.len().min(2000)]
    );
    assert!(err.lines().count() <= 3, "{} lines", err.lines().count());
    // A table of 1000 points, each wrong twice (a ratio that is not
    // positive, an angle that does not increase).
    let mut v = base();
    v["pairs"][0]["law"] = json!({"ratio_table": {"angle_unit": "rad",
        "points": vec![[0.5, -1.0]; 1000]}});
    let (code, err) = check_text("flood2", &serde_json::to_string(&v).unwrap());
    assert_eq!(code, 2);
    assert!(err.lines().count() <= 53, "{} lines", err.lines().count());
    assert!(err.contains("more"), "{}", &err[..err.len().min(2000)]);
}

/// Design boxes no design can live in (session 25's probe: `check`
/// passed them and `design` optimised for minutes): gains bounded below
/// the LQR start itself or not at all, and a c2 box where every law's
/// ratio is below the ratio rule's 1e-3.
#[test]
fn design_boxes_without_a_design_are_refused() {
    for f in [0.5, 1e300] {
        let mut v = base();
        set(&mut v, "/design/gain_bound_factor", json!(f));
        rejected(
            "gain_factor",
            v,
            "design.gain_bound_factor",
            "must be in [1, 1e6]",
        );
    }
    let mut v = base();
    set(&mut v, "/design/c2_bounds", json!({"rad": [1e-6, 1e-5]}));
    rejected(
        "c2_box",
        v,
        "design.c2_bounds",
        "every law's ratio stays below",
    );
    let mut v = base();
    set(&mut v, "/design/c2_bounds", json!({"rad": [1e5, 1e6]}));
    rejected(
        "c2_box_high",
        v,
        "design.c2_bounds",
        "at the start is above",
    );
}

/// Inputs a probe found let through (nonsense results, or a parse that took
/// hours), each refused with its field (session 28).
#[test]
fn inputs_that_ran_into_nonsense_or_for_hours_are_refused() {
    // Knots 1e308 apart: the interpolation overflowed (simulate exited 1
    // naming no file, gear printed NaN).
    let mut v = base();
    v["pairs"][0]["law"] = json!({"ratio_table": {"angle_unit": "rad",
        "points": [[-1e308, 1.0], [1e308, 2.0]]}});
    rejected(
        "huge_table_knots",
        v,
        "pairs[0].law.ratio_table.points[0]",
        "within ±100 rad",
    );
    // 100 000 gauges: the count is the error, before the repeat check
    // compared every pair (17 s; 2 000 000 ran for hours).
    let mut v = base();
    v["plant"]["one_beam"]["sensors"]["gauge_positions_m"] = json!(vec![0.1; 100_000]);
    let t = std::time::Instant::now();
    rejected(
        "many_gauges",
        v,
        "gauge_positions_m",
        "100000 gauges: at most",
    );
    assert!(t.elapsed().as_secs_f64() < 10.0, "{:?}", t.elapsed());
    let uncertain = || -> Value {
        serde_json::from_str(&std::fs::read_to_string("problems/one_beam_uncertain.json").unwrap())
            .unwrap()
    };
    // An index written as a field (`.0`) named the `[0]` parameter past the
    // repeat check: robust listed both, and the other ratio lost its entry.
    let mut v = uncertain();
    assert_eq!(
        v["uncertainty"][3]["path"],
        json!("plant.one_beam.beam.damping_ratios[1]")
    );
    v["uncertainty"][3]["path"] = json!("plant.one_beam.beam.damping_ratios.0");
    rejected(
        "index_as_field",
        v,
        "uncertainty[3].path",
        "names no number of this problem file",
    );
    let mut v = uncertain();
    let one = v["uncertainty"][0].clone();
    v["uncertainty"] = json!(vec![one; 20_000]);
    rejected(
        "many_uncertain",
        v,
        "uncertainty",
        "20000 uncertain parameters: at most 256",
    );
    // A beam of 0.5 kg/m³ builds its LQR, but G₀ does not settle the loop:
    // `simulate` and `design` refused it while `check` said ok.
    let mut v = base();
    set(&mut v, "/plant/one_beam/beam/density_kg_m3", json!(0.5));
    let (code, err) = check_text("unsettled_g0", &v.to_string());
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("does not settle the loop"), "{err}");
}
