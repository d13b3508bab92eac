//! Inputs other than problem files, and the output folder's discipline:
//! design files validated as problem files are (same messages, file and
//! field), laws that must cover the design range, slews the tolerance
//! cannot resolve, checkpoints that are damaged, edited or of random bytes,
//! `--resume` on a finished folder, the folder lock, temporary files a
//! killed run left, and stale results. Every refusal exits 2 with the path.

mod common;

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A fresh scratch directory, removed when the guard drops (also when the
/// test fails).
fn tmp(name: &str) -> tempfile::TempDir {
    common::scratch(&format!("slewgear_inputs_{name}_"))
}

fn run(args: &[&str]) -> Output {
    common::slewgear_no_panic(args)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn one_beam() -> Value {
    serde_json::from_str(&std::fs::read_to_string("problems/one_beam.json").unwrap()).unwrap()
}

fn design_file(law: Value) -> Value {
    json!({
        "problem": "one_beam",
        "laws": [law],
        "gains": [[1.0, 1.7127, -0.2435, -0.0497, -0.0253]]
    })
}

/// `simulate --design` with this design; (exit code, stderr).
fn simulate_design(name: &str, d: &Value) -> (i32, String) {
    let dir_guard = tmp(name);
    let dir = dir_guard.path();
    let f = dir.join("design.json");
    std::fs::write(&f, serde_json::to_string(d).unwrap()).unwrap();
    let o = run(&[
        "simulate",
        "problems/one_beam.json",
        "--design",
        f.to_str().unwrap(),
        "--json",
    ]);
    (o.status.code().unwrap_or(-1), stderr(&o))
}

fn refused(name: &str, d: Value, field: &str, reason: &str) {
    let (code, err) = simulate_design(name, &d);
    assert_eq!(code, 2, "{name}: {err}");
    assert!(err.contains("design.json"), "{name}: no file in {err}");
    assert!(err.contains(field), "{name}: no field `{field}` in {err}");
    assert!(err.contains(reason), "{name}: no `{reason}` in {err}");
}

#[test]
fn design_file_laws_are_validated_like_problem_laws() {
    for (name, pts) in [("empty", json!([])), ("single", json!([[0.0, 1.0]]))] {
        refused(
            &format!("table_{name}"),
            design_file(json!({"ratio_table": {"angle_unit": "deg", "points": pts}})),
            "laws[0].ratio_table.points",
            "at least two",
        );
    }
    refused(
        "table_decreasing",
        design_file(json!({"ratio_table": {"angle_unit": "deg",
            "points": [[-10.0, 1.0], [50.0, 1.2], [40.0, 1.3], [100.0, 1.1]]}})),
        "laws[0].ratio_table.points[2]",
        "increase strictly",
    );
    for r in [0.0, -1.0] {
        refused(
            &format!("constant_{r}"),
            design_file(json!({"constant": {"ratio": r}})),
            "laws[0].constant.ratio",
            "positive",
        );
    }
    // A table past the size cap: refused at once, where its checks would
    // have taken minutes.
    let huge: Vec<[f64; 2]> = (0..=3000)
        .map(|i| [-5.0 + i as f64 * 100.0 / 3000.0, 1.0 + 0.5 * (i % 2) as f64])
        .collect();
    refused(
        "table_huge",
        design_file(json!({"ratio_table": {"angle_unit": "deg", "points": huge}})),
        "laws[0].ratio_table.points",
        "at most 1000",
    );
    refused(
        "table_short",
        design_file(json!({"ratio_table": {"angle_unit": "deg",
            "points": [[0.0, 1.0], [1.0, 1.1]]}})),
        "laws[0].ratio_table.points",
        "design range",
    );
    // A table over the whole design range (90° ± 5°) is a design.
    let (code, err) = simulate_design(
        "table_ok",
        &design_file(json!({"ratio_table": {"angle_unit": "deg",
            "points": [[-5.0, 1.3], [45.0, 1.0], [95.0, 0.8]]}})),
    );
    assert_eq!(code, 0, "{err}");
}

#[test]
fn a_problem_table_must_cover_the_design_range() {
    let dir_guard = tmp("problem_table");
    let dir = dir_guard.path();
    let mut p = one_beam();
    p["pairs"][0]["law"] = json!({"ratio_table": {"angle_unit": "deg",
        "points": [[0.0, 1.0], [1.0, 1.1]]}});
    let f = dir.join("p.json");
    std::fs::write(&f, serde_json::to_string(&p).unwrap()).unwrap();
    for cmd in ["check", "gear", "simulate"] {
        let o = run(&[cmd, f.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{cmd}: {}", stderr(&o));
        assert!(stderr(&o).contains("pairs[0].law.ratio_table.points"));
        assert!(stderr(&o).contains("design range"), "{}", stderr(&o));
    }
}

#[test]
fn sensors_the_output_feedback_cannot_see_are_refused() {
    // A potentiometer at 1e-12 V/rad (1e-11 is seen: the cut-off is
    // relative) or gauges at 1e300 V/strain left G₀ without position
    // feedback: the slew never moved, and `simulate` exited 0.
    let dir_guard = tmp("sensors");
    let dir = dir_guard.path();
    for (field, value) in [
        ("potentiometer_v_per_rad", 1e-12),
        ("strain_gauge_v_per_strain", 1e300),
        ("tachometer_v_s_per_rad", 1e300),
    ] {
        let mut p = one_beam();
        p["plant"]["one_beam"]["sensors"][field] = json!(value);
        let f = dir.join(format!("{field}.json"));
        std::fs::write(&f, serde_json::to_string(&p).unwrap()).unwrap();
        let o = run(&["simulate", f.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{field}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("does not settle") && stderr(&o).contains("sensor gains"),
            "{field}: {}",
            stderr(&o)
        );
    }
    // Gains of the user's own are what runs then, not G₀: not refused.
    let mut p = one_beam();
    p["plant"]["one_beam"]["sensors"]["potentiometer_v_per_rad"] = json!(1e-12);
    p["control"]["gains"] = json!([[1.0, 1.7, -0.24, -0.05, -0.025]]);
    let f = dir.join("own_gains.json");
    std::fs::write(&f, serde_json::to_string(&p).unwrap()).unwrap();
    let o = run(&["simulate", f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

#[test]
fn a_slew_below_the_tolerance_is_refused() {
    let dir_guard = tmp("tiny_slew");
    let dir = dir_guard.path();
    let mut p = one_beam();
    p["slew"]["joints"][0]["target"] = json!({"deg": 1e-9});
    let f = dir.join("p.json");
    std::fs::write(&f, serde_json::to_string(&p).unwrap()).unwrap();
    let o = run(&["check", f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("slew.joints[0].target"));
    assert!(stderr(&o).contains("atol"), "{}", stderr(&o));
}

/// A short problem (2 s horizon, fast to design) in `dir`.
fn quick_problem(dir: &Path) -> PathBuf {
    let mut p = one_beam();
    p["slew"]["duration_s"] = json!(2.0);
    p["slew"]["required_time_s"] = json!(1.5);
    p["name"] = json!("quick");
    let f = dir.join("quick.json");
    std::fs::write(&f, serde_json::to_string(&p).unwrap()).unwrap();
    f
}

fn design(problem: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "design",
        problem.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    run(&args)
}

/// An interrupted run's checkpoint (`--stop-after`), then damaged copies.
#[test]
fn damaged_edited_and_random_checkpoints_are_refused() {
    let dir_guard = tmp("checkpoints");
    let dir = dir_guard.path();
    let prob = quick_problem(dir);
    let out = dir.join("out");
    let o = design(&prob, &out, &["--stop-after", "3"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let ck = out.join("checkpoint.json");
    let good = std::fs::read(&ck).unwrap();
    let mut edited: Value = serde_json::from_slice(&good).unwrap();
    // A value inside every range check, but not what the run wrote.
    let running = edited["in_progress"].as_object_mut().unwrap();
    let first = running.keys().next().unwrap().clone();
    let it = running[&first]["trust"].as_f64().unwrap();
    running[&first]["trust"] = json!(it * 0.5);
    let mut old_format: Value = serde_json::from_slice(&good).unwrap();
    old_format["format"] = json!("slewgear-checkpoint-1");
    let random: Vec<u8> = (0..4096u32)
        .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
        .collect();
    for (name, bytes, why) in [
        ("edited", serde_json::to_vec(&edited).unwrap(), "checksum"),
        ("format", serde_json::to_vec(&old_format).unwrap(), "format"),
        ("random", random, "not a slewgear checkpoint"),
        (
            "truncated",
            good[..good.len() / 2].to_vec(),
            "not a slewgear checkpoint",
        ),
    ] {
        std::fs::write(&ck, &bytes).unwrap();
        let o = design(&prob, &out, &["--resume"]);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("checkpoint.json"),
            "{name}: {}",
            stderr(&o)
        );
        assert!(stderr(&o).contains(why), "{name}: {}", stderr(&o));
    }
    // A link whose target is gone is a checkpoint that cannot be read, not
    // a run that never made one (it started afresh).
    std::fs::remove_file(&ck).unwrap();
    std::os::unix::fs::symlink(dir.join("gone.json"), &ck).unwrap();
    let o = design(&prob, &out, &["--resume"]);
    assert_eq!(o.status.code(), Some(2), "dangling: {}", stderr(&o));
    assert!(
        stderr(&o).contains("checkpoint.json: cannot read"),
        "dangling: {}",
        stderr(&o)
    );
    std::fs::remove_file(&ck).unwrap();
    // The intact checkpoint resumes to the end.
    std::fs::write(&ck, &good).unwrap();
    let o = design(&prob, &out, &["--resume"]);
    let finished = o.status.code();
    assert!(matches!(finished, Some(0) | Some(4)), "{}", stderr(&o));
    assert!(out.join("result.json").exists());
    assert!(!ck.exists());
    // Resuming a finished folder does nothing, says so, and exits as the
    // run did.
    let before = std::fs::metadata(out.join("result.json"))
        .unwrap()
        .modified()
        .unwrap();
    let o = design(&prob, &out, &["--resume"]);
    assert_eq!(o.status.code(), finished, "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("nothing to resume"));
    let after = std::fs::metadata(out.join("result.json"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(before, after, "the finished result was redone");
    // A bad checkpoint beside a finished run is refused before anything of
    // that run is removed.
    std::fs::write(&ck, b"{\"garbage\": 1}").unwrap();
    let o = design(&prob, &out, &["--resume"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("not a slewgear checkpoint"),
        "{}",
        stderr(&o)
    );
    for kept in ["result.json", "design.json", "report.md", "report.html"] {
        assert!(
            out.join(kept).exists(),
            "{kept} was removed by a refused resume"
        );
    }
}

#[test]
fn the_output_folder_is_locked_cleaned_and_never_left_stale() {
    let dir_guard = tmp("folder");
    let dir = dir_guard.path();
    let prob = quick_problem(dir);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    // A live holder (pid 1 always runs): refused with its pid.
    std::fs::write(out.join(".slewgear.lock"), "1").unwrap();
    let o = design(&prob, &out, &["--stop-after", "1"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("pid 1"), "{}", stderr(&o));
    // A folder where the lock goes: the --out given cannot be used (exit 2,
    // not 1: the machine did not fail).
    let odd = dir.join("odd");
    std::fs::create_dir_all(odd.join(".slewgear.lock")).unwrap();
    let o = design(&prob, &odd, &["--stop-after", "1"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains(".slewgear.lock"), "{}", stderr(&o));
    // A stale lock, a killed run's temporaries and an older result: the
    // lock is taken over, the temporaries removed, the old result removed
    // before the (interrupted) run writes anything.
    std::fs::write(out.join(".slewgear.lock"), "4294967295").unwrap();
    std::fs::write(out.join(".checkpoint.json.tmp12345"), "half").unwrap();
    std::fs::write(out.join(".tip.svg.tmp12345"), "half").unwrap();
    std::fs::write(out.join("result.json"), "{\"old\": true}").unwrap();
    std::fs::write(out.join("report.md"), "old").unwrap();
    // Not this problem's result: refused unless --force.
    let o = design(&prob, &out, &["--stop-after", "1"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("result.json") && stderr(&o).contains("--force"),
        "{}",
        stderr(&o)
    );
    let o = design(&prob, &out, &["--stop-after", "1", "--force"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["checkpoint.json".to_string()], "{names:?}");
}

/// The default folder is `results/<file stem>`, whatever the problem's
/// `name` says: a copied problem file does not write over the original's.
#[test]
fn the_default_folder_follows_the_problem_file() {
    let dir_guard = tmp("stem");
    let dir = dir_guard.path();
    let prob = quick_problem(dir);
    let mine = dir.join("mine.json");
    std::fs::copy(&prob, &mine).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .current_dir(dir)
        .args(["design", "mine.json", "--quiet", "--stop-after", "1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(dir.join("results/mine/checkpoint.json").exists());
    assert!(!dir.join("results/quick").exists());
}

#[test]
fn an_output_path_under_a_file_names_the_path() {
    let dir_guard = tmp("under_file");
    let dir = dir_guard.path();
    let prob = quick_problem(dir);
    let file = dir.join("plain_file");
    std::fs::write(&file, "x").unwrap();
    let out = file.join("out");
    let o = design(&prob, &out, &[]);
    assert_ne!(o.status.code(), Some(0));
    assert!(
        stderr(&o).contains(file.to_str().unwrap()),
        "{}",
        stderr(&o)
    );
}

/// Plants the LQR cannot handle because they are numerically degenerate
/// are refused (exit 2) saying what is wrong with the plant, not only that
/// a Riccati solve failed.
#[test]
fn degenerate_plants_are_named_for_what_is_wrong() {
    let dir_guard = tmp("degenerate");
    let dir = dir_guard.path();
    let cases = [
        (
            "payload",
            "/plant/one_beam/payload",
            json!({"mass_kg": 1e6, "inertia_kg_m2": 1.0}),
            "can accelerate its joint",
        ),
        (
            "gear_hi",
            "/plant/one_beam/drive/gearbox_reduction",
            json!(1e9),
            "ill-conditioned",
        ),
        (
            "gear_lo",
            "/plant/one_beam/drive/gearbox_reduction",
            json!(1e-9),
            "can accelerate its joint",
        ),
    ];
    for (name, pointer, value, why) in cases {
        let mut p = one_beam();
        match p.pointer_mut(pointer) {
            Some(v) => *v = value,
            None => p["plant"]["one_beam"]["payload"] = value,
        }
        let f = dir.join(format!("{name}.json"));
        std::fs::write(&f, serde_json::to_string(&p).unwrap()).unwrap();
        let o = run(&["simulate", f.to_str().unwrap(), "--json"]);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains(why), "{name}: {}", stderr(&o));
    }
}

fn without_timing(path: &Path) -> Value {
    let mut v: Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("timing");
    v
}

/// With two starts per case, the checkpoint follows every iteration of
/// every start: a run interrupted again and again (every 40 iterations)
/// and resumed each time ends with the uninterrupted run's result.
#[test]
fn multistart_runs_are_checkpointed_and_resume_to_the_same_result() {
    let dir_guard = tmp("multistart");
    let dir = dir_guard.path();
    let mut p = one_beam();
    p["slew"]["duration_s"] = json!(2.0);
    p["slew"]["required_time_s"] = json!(1.5);
    p["name"] = json!("quick2");
    p["design"]["multistart"] = json!(2);
    let prob = dir.join("quick2.json");
    std::fs::write(&prob, serde_json::to_string(&p).unwrap()).unwrap();
    let a = dir.join("a");
    let o = design(&prob, &a, &[]);
    let code = o.status.code();
    assert!(matches!(code, Some(0) | Some(4)), "{}", stderr(&o));
    let b = dir.join("b");
    let mut stop = 40;
    let mut interruptions = 0;
    loop {
        let s = stop.to_string();
        let o = design(&prob, &b, &["--resume", "--stop-after", &s]);
        match o.status.code() {
            Some(3) => {
                interruptions += 1;
                let ck: Value =
                    serde_json::from_slice(&std::fs::read(b.join("checkpoint.json")).unwrap())
                        .unwrap();
                // Stopped during an optimisation (its state is kept) or
                // between two (nothing of the next one began yet).
                let running = ck["in_progress"].as_object().map(|m| m.len());
                let done = ck["completed"].as_object().map(|m| m.len());
                assert!(
                    running.is_some_and(|n| n > 0) || done.is_some_and(|n| n > 0),
                    "in_progress {running:?}, completed {done:?}"
                );
                stop += 40;
            }
            c => {
                assert_eq!(c, code, "{}", stderr(&o));
                break;
            }
        }
        assert!(interruptions < 200);
    }
    assert!(interruptions >= 2, "{interruptions}");
    let (ra, rb) = (
        without_timing(&a.join("result.json")),
        without_timing(&b.join("result.json")),
    );
    assert_eq!(ra, rb);
    assert_eq!(ra["cases"][2]["optimiser"]["starts"], json!(2));
}

/// `--threads` accepts 1 to 4 per core; the largest accepted count gives
/// the same result.json (timing aside) as one thread.
#[test]
fn thread_counts_are_bounded_by_the_machine_and_do_not_change_results() {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let max = 4 * cores;
    let dir_guard = tmp("threads");
    let dir = dir_guard.path();
    let prob = quick_problem(dir);
    let too_many = (max + 1).to_string();
    let o = design(&prob, &dir.join("x"), &["--threads", &too_many]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("per core"), "{}", stderr(&o));
    let mut results = Vec::new();
    for n in [1, max] {
        let out = dir.join(format!("t{n}"));
        let o = design(&prob, &out, &["--threads", &n.to_string()]);
        assert!(
            matches!(o.status.code(), Some(0) | Some(4)),
            "{}",
            stderr(&o)
        );
        results.push(without_timing(&out.join("result.json")));
    }
    assert_eq!(results[0], results[1]);
}

/// A real SIGINT (and a real SIGTERM) mid-run: the run writes its
/// checkpoint, exits 3, and `--resume` ends with the uninterrupted run's
/// result.json.
#[test]
fn a_signal_stops_the_run_resumably() {
    let dir_guard = tmp("signal");
    let dir = dir_guard.path();
    let prob = quick_problem(dir);
    let a = dir.join("a");
    let o = design(&prob, &a, &[]);
    let code = o.status.code();
    assert!(matches!(code, Some(0) | Some(4)), "{}", stderr(&o));
    for (k, signal) in [libc::SIGINT, libc::SIGTERM].into_iter().enumerate() {
        let b = dir.join(format!("b{k}"));
        let mut child = Command::new(env!("CARGO_BIN_EXE_slewgear"))
            .args([
                "design",
                prob.to_str().unwrap(),
                "--out",
                b.to_str().unwrap(),
                "--quiet",
            ])
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Signal once the optimiser is iterating (its checkpoint exists).
        let ck = b.join("checkpoint.json");
        let t0 = std::time::Instant::now();
        while !ck.exists() {
            if t0.elapsed().as_secs() >= 120 {
                // Not left running (writing into the scratch directory).
                let _ = child.kill();
                let _ = child.wait();
                panic!("no checkpoint appeared");
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        // SAFETY: kill(2) on our own child's pid.
        assert_eq!(unsafe { libc::kill(child.id() as i32, signal) }, 0);
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(3), "signal {signal}: {err}");
        assert!(err.contains("--resume"), "{err}");
        let o = design(&prob, &b, &["--resume"]);
        assert_eq!(o.status.code(), code, "{}", stderr(&o));
        assert_eq!(
            without_timing(&a.join("result.json")),
            without_timing(&b.join("result.json"))
        );
    }
}

/// A file named `...json` has the stem `..`: its default folder would have
/// been `results/..`, the current folder, whose report.md a run deleted.
/// And a problem without a design section leaves no folder behind.
#[test]
fn a_default_folder_is_always_a_folder_of_its_own() {
    let dir_guard = tmp("dots");
    let dir = dir_guard.path();
    let prob = quick_problem(dir);
    std::fs::copy(&prob, dir.join("...json")).unwrap();
    std::fs::write(dir.join("report.md"), "mine").unwrap();
    for cmd in ["design", "report"] {
        let o = Command::new(env!("CARGO_BIN_EXE_slewgear"))
            .current_dir(dir)
            .args([cmd, "...json", "--quiet"])
            .output()
            .unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{cmd}: {err}");
        assert!(err.contains("no folder of its own"), "{cmd}: {err}");
        assert!(!err.contains("panicked"), "{cmd}: {err}");
    }
    assert_eq!(
        std::fs::read_to_string(dir.join("report.md")).unwrap(),
        "mine"
    );
    assert!(!dir.join("checkpoint.json").exists());
    let out = dir.join("geom");
    let o = run(&[
        "design",
        "problems/gear_example.json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("design section"), "{}", stderr(&o));
    assert!(!out.exists());
}

/// The amplifier saturates at e_max: the refined peak of its flat top used
/// to come out above it (24.0012 V of 24 with the gains ×10; ×5, used
/// here, 24.0004 V before the clamp). ×6 and more swing the beam's tip
/// past its length, a slew that fails (`tests/diverged.rs`).
#[test]
fn the_peak_voltage_never_exceeds_the_amplifier() {
    let mut d: Value =
        serde_json::from_str(&std::fs::read_to_string("results/one_beam/design.json").unwrap())
            .unwrap();
    for row in d["gains"].as_array_mut().unwrap() {
        for g in row.as_array_mut().unwrap() {
            *g = json!(g.as_f64().unwrap() * 5.0);
        }
    }
    let dir_guard = tmp("volt");
    let dir = dir_guard.path();
    let f = dir.join("design.json");
    std::fs::write(&f, d.to_string()).unwrap();
    let o = run(&[
        "simulate",
        "problems/one_beam.json",
        "--design",
        f.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let peak = v["metrics"]["peak_voltage"].as_f64().unwrap();
    let e_max = one_beam()["plant"]["one_beam"]["drive"]["motor"]["max_voltage_v"]
        .as_f64()
        .unwrap();
    assert!(peak <= e_max, "{peak} V above {e_max} V");
    // It does saturate (the test would pass vacuously otherwise).
    assert!(peak > 0.999 * e_max, "{peak} V");
}

/// `--resume` on a folder holding this problem's finished run exits as
/// that run did: 4 when a case did not converge or verify (it said 0, and
/// a retry loop of `--resume` read success), 0 when every case did.
#[test]
fn resuming_a_finished_run_gives_its_own_exit_code() {
    let dir_guard = tmp("resume_done");
    let dir = dir_guard.path();
    let good: Value = serde_json::from_str(
        &std::fs::read_to_string("results/one_beam_payload/result.json").unwrap(),
    )
    .unwrap();
    let mut failed = good.clone();
    let sentence =
        "case 3 (circular_optimised) did not converge: stalled, KKT 1.90e-3 after 9 iterations";
    failed["verdict"] = json!({"all_converged_and_verified": false, "problems": [sentence]});
    for (v, code) in [(&good, 0), (&failed, 4)] {
        std::fs::write(dir.join("result.json"), v.to_string()).unwrap();
        let o = run(&[
            "design",
            "problems/one_beam_payload.json",
            "--out",
            dir.to_str().unwrap(),
            "--resume",
            "--quiet",
        ]);
        assert_eq!(o.status.code(), Some(code), "{}", stderr(&o));
        assert!(String::from_utf8_lossy(&o.stdout).contains("nothing to resume"));
        if code == 4 {
            assert!(stderr(&o).contains(sentence), "{}", stderr(&o));
        }
    }
}
