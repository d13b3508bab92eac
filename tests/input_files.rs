//! Input paths a hostile user tried (session 11): files that are not
//! regular files, byte-order marks and duplicate keys in design files,
//! gains and uncertainty a problem file cannot have, and errors that must
//! name the file and the field. Each is exit 2 with the reason, never a
//! panic, a hang or an exit 0.

mod common;

use serde_json::{json, Value};
use std::path::Path;
use std::process::{Command, Output};

/// A test's scratch directory, removed when the guard drops (also when
/// the test fails).
fn scratch() -> tempfile::TempDir {
    common::scratch("slewgear_input_files_")
}

use common::slewgear_no_panic as slewgear;

/// Exit 2 and every one of `needles` in stderr.
fn refused(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    for n in needles {
        assert!(err.contains(n), "no `{n}` in: {err}");
    }
}

fn problem(name: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(format!("problems/{name}.json")).unwrap())
        .unwrap()
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let f = dir.join(name);
    std::fs::write(&f, text).unwrap();
    f.display().to_string()
}

#[test]
fn a_device_or_a_fifo_is_not_read() {
    let dir = scratch();
    // /dev/zero never ends (it filled 4 GB in 3 s); a FIFO blocks for ever.
    refused(
        &slewgear(&["check", "/dev/zero"]),
        &["/dev/zero", "not a regular file"],
    );
    let fifo = dir.path().join("fifo.json");
    let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success());
    let f = fifo.display().to_string();
    refused(&slewgear(&["check", &f]), &[&f, "not a regular file"]);
    refused(
        &slewgear(&["simulate", "problems/one_beam.json", "--design", &f]),
        &["not a regular file"],
    );
}

/// The committed one_beam design, as text.
fn design_text() -> String {
    std::fs::read_to_string("results/one_beam/design.json").unwrap()
}

#[test]
fn a_design_file_may_start_with_a_byte_order_mark() {
    let dir = scratch();
    let f = write(
        dir.path(),
        "bom_design.json",
        &format!("\u{feff}{}", design_text()),
    );
    let out = slewgear(&["simulate", "problems/one_beam.json", "--design", &f]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_duplicated_key_in_a_design_file_is_refused() {
    let dir = scratch();
    // serde_json's Value keeps the last of duplicated keys; the typed read
    // refuses them, as for problem files.
    let text = design_text();
    let dup = text.replacen("\"gains\"", "\"gains\": [[0.0]], \"gains\"", 1);
    assert_ne!(dup, text);
    let f = write(dir.path(), "dup_design.json", &dup);
    refused(
        &slewgear(&["simulate", "problems/one_beam.json", "--design", &f]),
        &["duplicate field `gains`"],
    );
    // Also inside a result.json's design.
    let result = std::fs::read_to_string("results/one_beam/result.json").unwrap();
    let dup = result.replacen("\"laws\"", "\"gains\": [[0.0]], \"laws\"", 1);
    let f = write(dir.path(), "dup_result.json", &dup);
    refused(
        &slewgear(&["simulate", "problems/one_beam.json", "--design", &f]),
        &["duplicate field `gains`"],
    );
}

#[test]
fn a_duplicated_key_in_a_result_file_given_to_robust_is_refused() {
    let dir = scratch();
    // `robust` read a result.json's cases from the parsed value, which
    // keeps the last of duplicated keys: a second `gains` in case 3 was
    // the design it evaluated. The typed read refuses it with its path.
    let result = std::fs::read_to_string("results/one_beam_uncertain/result.json").unwrap();
    let cases = result.find("\"cases\"").unwrap();
    let third = result[cases..]
        .match_indices("\"laws\"")
        .nth(2)
        .map(|(i, _)| cases + i)
        .unwrap();
    let dup = format!(
        "{}\"gains\": [[0.0]], {}",
        &result[..third],
        &result[third..]
    );
    let f = write(dir.path(), "dup_robust_result.json", &dup);
    let out = slewgear(&[
        "robust",
        "problems/one_beam_uncertain.json",
        "--design",
        &f,
        "--samples",
        "4",
        "--out",
        &dir.path().join("robust_dup").display().to_string(),
    ]);
    refused(&out, &[&f, "cases[2]", "duplicate field `gains`"]);
}

#[test]
fn problem_file_gains_obey_the_design_files_bound() {
    let dir = scratch();
    let mut p = problem("one_beam");
    let g0 = vec![vec![1e300; 5]];
    p["control"]["gains"] = json!(g0);
    let f = write(dir.path(), "huge_gains.json", &p.to_string());
    refused(
        &slewgear(&["check", &f]),
        &["control.gains[0][0]", "× the largest LQR gain"],
    );
}

#[test]
fn uncertainty_must_give_problems() {
    let dir = scratch();
    // A count cannot be uncertain (a sample of 11.57 modes is no plant).
    let mut p = problem("one_beam_uncertain");
    p["uncertainty"] = json!([{
        "path": "plant.one_beam.beam.modes",
        "distribution": {"uniform": {"lo": 2.0, "hi": 4.0}}
    }]);
    let f = write(dir.path(), "u_modes.json", &p.to_string());
    refused(
        &slewgear(&["check", &f]),
        &["uncertainty[0].path", "a count"],
    );
    // A range whose end is no valid problem (a negative length).
    p["uncertainty"] = json!([{
        "path": "plant.one_beam.beam.length_m",
        "distribution": {"uniform": {"lo": -1.0, "hi": 1.0}}
    }]);
    let f = write(dir.path(), "u_length.json", &p.to_string());
    refused(
        &slewgear(&["check", &f]),
        &["uncertainty[0].distribution", "at its end -1", "length_m"],
    );
}

#[test]
fn design_errors_name_the_file_and_the_field() {
    let dir = scratch();
    // An LQR that fails (no weight on anything): the file and control.lqr.
    let mut p = problem("one_beam");
    let n = p["control"]["lqr"]["q_diag"].as_array().unwrap().len();
    p["control"]["lqr"]["q_diag"] = json!(vec![0.0; n]);
    let f = write(dir.path(), "q_zero.json", &p.to_string());
    let out_dir = dir.path().join("q_zero_out").display().to_string();
    refused(
        &slewgear(&["design", &f, "--out", &out_dir, "--quiet"]),
        &[&f, "control.lqr"],
    );
    // No design section.
    let f = "problems/gear_example.json";
    let out_dir = dir.path().join("gear_out").display().to_string();
    refused(
        &slewgear(&["design", f, "--out", &out_dir, "--quiet"]),
        &[f, "design: missing"],
    );
    // A plant without a control section (and no design, which would ask
    // for one itself): the field, not "no plant".
    let mut p = problem("one_beam");
    p.as_object_mut().unwrap().remove("control");
    p.as_object_mut().unwrap().remove("design");
    let f = write(dir.path(), "no_control.json", &p.to_string());
    let out = slewgear(&["simulate", &f]);
    refused(&out, &[&f, "control: missing"]);
    assert!(!String::from_utf8_lossy(&out.stderr).contains("no plant"));
}

#[test]
fn a_slew_beyond_the_files_step_limit_names_the_setting() {
    let dir = scratch();
    let mut p = problem("one_beam");
    p["simulation"]["max_steps"] = json!(1);
    let f = write(dir.path(), "max_steps_1.json", &p.to_string());
    refused(&slewgear(&["simulate", &f]), &[&f, "simulation.max_steps"]);
}

/// A step limit no slew can use in reasonable time is refused before any
/// slew: 10¹² on a beam 10⁹ times stiffer than steel passed `check`, and
/// `simulate` ran on for days (a helper's probe, killed at 60 s).
#[test]
fn a_step_limit_past_ten_million_is_refused() {
    let dir = scratch();
    let mut p = problem("one_beam");
    p["plant"]["one_beam"]["beam"]["youngs_modulus_pa"] = json!(1e20);
    p["simulation"]["max_steps"] = json!(1_000_000_000_000u64);
    let f = write(dir.path(), "max_steps_1e12.json", &p.to_string());
    for cmd in ["check", "simulate"] {
        refused(
            &slewgear(&[cmd, &f]),
            &[&f, "simulation.max_steps", "outside 1 to 10000000"],
        );
    }
}
