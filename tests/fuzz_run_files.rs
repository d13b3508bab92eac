//! The structure-aware fuzzer (tests/common/fuzz.rs) on the files a run
//! reads back: checkpoints (`design --resume`) and a sweep's shard and
//! point records (`merge`). Mutated checkpoints are fed both as they are
//! (the checksum refuses them) and signed again, so the validation behind
//! the checksum is reached. Whatever the file, the command exits with a
//! code it documents — never a panic (101), never a hang.
//!
//! In `cargo test` it runs 64 cases per target with a fixed seed; the long
//! run is `PROPTEST_CASES=8000 PROPTEST_RNG_SEED=<n> cargo test --release
//! --test fuzz_run_files`.

mod common;

use common::fuzz::{config, mutate};
use common::{copy_dir, tiny_problem};
use proptest::prelude::*;
use serde_json::Value;
use slewgear::design::run::checkpoint_digest;
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// A run that takes longer than this is a hang (the cases stop after two
/// iterations or merge a few files: seconds).
const HANG: Duration = Duration::from_secs(120);

fn run_bounded(args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if t.elapsed() > HANG {
            let _ = child.kill();
            // Reaped before the panic drops the scratch directory.
            let _ = child.wait();
            panic!("slewgear {args:?} hung for {HANG:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

struct Fixture {
    /// The scratch directory of the fixture and of every case; a static is
    /// never dropped, so [`remove_fixture_dir`] removes it at exit.
    dir: tempfile::TempDir,
    problem: PathBuf,
    /// (checkpoint JSON, the iteration count the run stopped at).
    checkpoints: Vec<(Value, usize)>,
    /// A finished two-point sweep folder.
    sweep: PathBuf,
}

static FIXTURE: OnceLock<Fixture> = OnceLock::new();

/// Run by `exit` once the test harness is done (after passing and failing
/// tests alike).
extern "C" fn remove_fixture_dir() {
    if let Some(f) = FIXTURE.get() {
        let _ = std::fs::remove_dir_all(f.dir.path());
    }
}

fn fixture() -> &'static Fixture {
    FIXTURE.get_or_init(|| {
        // Dropped (removed) if building the fixture panics.
        let guard = common::scratch("slewgear_fuzzrun_");
        let dir = guard.path();
        let problem = tiny_problem(dir);
        let p = problem.to_str().unwrap();
        let mut checkpoints = Vec::new();
        // Early in case 3, and later with finished cases in `completed`.
        for stop in [2usize, 90] {
            let out = dir.join(format!("stop{stop}"));
            let o = run_bounded(&[
                "design",
                p,
                "--out",
                out.to_str().unwrap(),
                "--quiet",
                "--stop-after",
                &stop.to_string(),
            ]);
            assert_eq!(
                o.status.code(),
                Some(3),
                "{}",
                String::from_utf8_lossy(&o.stderr)
            );
            let ck: Value =
                serde_json::from_slice(&std::fs::read(out.join("checkpoint.json")).unwrap())
                    .unwrap();
            checkpoints.push((ck, stop));
        }
        let sweep = dir.join("sweep");
        let o = run_bounded(&[
            "sweep",
            p,
            "--vary",
            "slew.required_time_s=5:6:2",
            "--out",
            sweep.to_str().unwrap(),
            "--quiet",
        ]);
        assert!(
            matches!(o.status.code(), Some(0 | 4)),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        // SAFETY: registers a plain function with no arguments, which
        // libc calls once, at process exit.
        assert_eq!(unsafe { libc::atexit(remove_fixture_dir) }, 0);
        Fixture {
            dir: guard,
            problem,
            checkpoints,
            sweep,
        }
    })
}

fn case_dir(tag: &str) -> PathBuf {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = N.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    let d = fixture().dir.path().join(format!("{tag}{k}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `design --resume` of the fixture's problem from checkpoint `ck` in
/// `out`, stopped again after `stop` iterations.
fn resume_from(ck: &Value, out: &std::path::Path, stop: usize) -> Output {
    std::fs::write(out.join("checkpoint.json"), serde_json::to_vec(ck).unwrap()).unwrap();
    run_bounded(&[
        "design",
        fixture().problem.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--resume",
        "--quiet",
        "--stop-after",
        &stop.to_string(),
    ])
}

fn no_panic(o: &Output, allowed: &[i32]) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        o.status.code().is_some_and(|c| allowed.contains(&c)),
        "exit {:?}: {err}",
        o.status.code()
    );
}

proptest! {
    #![proptest_config(config())]

    /// Resuming from a mutated checkpoint: refused by name (2), or resumed
    /// and stopped again (3), or finished (0, 4).
    #[test]
    fn mutated_checkpoints_are_refused_or_resumed(
        which in 0usize..2,
        picks in proptest::collection::vec((0usize..100_000, 0usize..100), 1..4),
        resign in any::<bool>(),
    ) {
        let f = fixture();
        let (ck, stop) = &f.checkpoints[which];
        let mut v = mutate(ck, &picks);
        if resign {
            let sum = checkpoint_digest(&v);
            if let Some(c) = v.get_mut("checksum") {
                *c = Value::String(sum);
            }
        }
        let out = case_dir("ck");
        let o = resume_from(&v, &out, stop + 2);
        no_panic(&o, &[0, 2, 3, 4]);
        if std::env::var_os("FUZZ_REPORT").is_some() {
            // For the long run's account: what each case came to.
            let err = String::from_utf8_lossy(&o.stderr);
            let why = err.split(": ").nth(2).unwrap_or("").chars().take(50).collect::<String>();
            eprintln!("fuzz-outcome resign={resign} exit={:?} {why}", o.status.code());
        }
        if o.status.code() == Some(2) {
            let err = String::from_utf8_lossy(&o.stderr);
            prop_assert!(err.contains("checkpoint"), "{}", err);
        }
        let _ = std::fs::remove_dir_all(&out);
    }

    /// Merging a sweep whose shard manifest or a point record is mutated:
    /// merged (0, 4) or refused by name (2).
    #[test]
    fn mutated_sweep_records_are_merged_or_refused(
        which in 0usize..3,
        picks in proptest::collection::vec((0usize..100_000, 0usize..100), 1..4),
    ) {
        let f = fixture();
        let d = case_dir("sw");
        copy_dir(&f.sweep, &d);
        let file = match which {
            0 => d.join("shard.json"),
            1 => d.join("points/p0000/point.json"),
            _ => d.join("points/p0001/point.json"),
        };
        let v: Value = serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
        std::fs::write(&file, serde_json::to_vec(&mutate(&v, &picks)).unwrap()).unwrap();
        let o = run_bounded(&["merge", d.to_str().unwrap()]);
        no_panic(&o, &[0, 2, 4]);
        let _ = std::fs::remove_dir_all(&d);
    }
}

/// A signed checkpoint whose finished run (`completed`) has the wrong
/// number of variables, or one outside its bounds, is refused by name: the
/// short x panicked in `SlewDesign::decode` and the out-of-bounds one was
/// reported as a converged design.
#[test]
fn a_finished_run_in_a_checkpoint_is_checked_against_its_problem() {
    let f = fixture();
    // The first stop (in steps of 10 iterations) whose checkpoint holds a
    // finished case (the whole tiny run takes ~100 iterations).
    let (ck, stop, key) = (10..400)
        .step_by(10)
        .find_map(|stop| {
            let out = case_dir("stop");
            let o = run_bounded(&[
                "design",
                f.problem.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--quiet",
                "--stop-after",
                &stop.to_string(),
            ]);
            if o.status.code() != Some(3) {
                return None;
            }
            let ck: Value =
                serde_json::from_slice(&std::fs::read(out.join("checkpoint.json")).ok()?).ok()?;
            let key = ck["completed"].as_object()?.keys().next()?.clone();
            Some((ck, stop, key))
        })
        .expect("some stop of the tiny run holds a finished case");
    let (ck, stop) = (&ck, &stop);
    type Edit = fn(&mut Value);
    let edits: [(&str, Edit); 2] = [
        ("short x", |x| {
            x.as_array_mut().unwrap().truncate(1);
        }),
        ("x out of bounds", |x| x[0] = Value::from(1e6)),
    ];
    for (what, edit) in edits {
        let mut v = ck.clone();
        edit(&mut v["completed"][&key]["x"]);
        let sum = checkpoint_digest(&v);
        v["checksum"] = Value::String(sum);
        // An earlier run's result in the folder (this problem's): a
        // checkpoint refused inside the run leaves it where it was.
        let dir = case_dir("done");
        let earlier = serde_json::json!({"problem_hash": v["problem_hash"]}).to_string();
        std::fs::write(dir.join("result.json"), &earlier).unwrap();
        let o = resume_from(&v, &dir, stop + 2);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        assert!(
            err.contains("checkpoint") && err.contains(&key),
            "{what}: {err}"
        );
        assert_eq!(
            std::fs::read_to_string(dir.join("result.json"))
                .ok()
                .as_deref(),
            Some(earlier.as_str()),
            "{what}: the earlier result was not put back"
        );
    }
    // Claims a finished run's own numbers contradict, re-signed: each was
    // carried into result.json (exit 0), where `report` then refused it.
    let claims: [(&str, Edit, &str); 6] = [
        (
            "converged far from a KKT point",
            |c| {
                c["status"] = Value::from("converged");
                c["kkt_residual"] = Value::from(5.0);
            },
            "kkt_residual",
        ),
        (
            "negative multiplier",
            |c| c["lambda_g"][0] = Value::from(-7.5),
            "lambda_g[0]",
        ),
        (
            "violation its g does not give",
            |c| c["max_violation"] = Value::from(10.0),
            "max_violation",
        ),
        ("agreement past the starts", |_| {}, "agreement"),
        // Session 25's probe: each of these was resumed to a result.
        (
            "a status its own violation contradicts",
            |c| {
                let feasible = c["max_violation"].as_f64().unwrap() <= 1e-6;
                let other = if feasible { "infeasible" } else { "stalled" };
                c["status"] = Value::from(other);
            },
            "at max_violation",
        ),
        (
            "converged with multipliers on inactive rows",
            |c| {
                c["status"] = Value::from("converged");
                c["kkt_residual"] = Value::from(0.0);
                let g: Vec<f64> = c["g"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect();
                for (l, gi) in c["lambda_g"].as_array_mut().unwrap().iter_mut().zip(g) {
                    *l = Value::from(if gi < -1e-3 { 1e100 } else { 0.0 });
                }
                // Feasible, so the converged claim's other tests pass.
                c["max_violation"] = Value::from(0.0);
                for gi in c["g"].as_array_mut().unwrap() {
                    *gi = Value::from(gi.as_f64().unwrap().min(-1e-2));
                }
                for hi in c["h"].as_array_mut().unwrap() {
                    *hi = Value::from(0.0);
                }
            },
            "λ·|g|",
        ),
    ];
    for (what, edit, needle) in claims {
        let mut v = ck.clone();
        edit(&mut v["completed"][&key]);
        if what.starts_with("agreement") {
            v["agreement"][&key] = Value::from(999);
        }
        let sum = checkpoint_digest(&v);
        v["checksum"] = Value::String(sum);
        let o = resume_from(&v, &case_dir("claims"), stop + 2);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        assert!(
            err.contains("checkpoint") && err.contains(needle),
            "{what}: {err}"
        );
    }
}

/// A signed checkpoint whose optimiser state in progress breaks the
/// solver's invariants is refused by name, not resumed: a negative
/// inequality multiplier, a B that is not positive definite, a derivative
/// base outside the bounds, values its point does not evaluate to (each
/// resumed before).
#[test]
fn an_optimiser_state_in_a_checkpoint_keeps_its_invariants() {
    let f = fixture();
    let (ck, stop) = &f.checkpoints[0];
    let key = ck["in_progress"]
        .as_object()
        .and_then(|m| m.keys().next().cloned())
        .expect("a state in progress");
    type Edit = fn(&mut Value);
    let edits: [(&str, Edit, &str); 20] = [
        (
            "negative multiplier",
            |s| s["lambda_g"][0] = Value::from(-1.0),
            "lambda_g[0]",
        ),
        (
            "indefinite B",
            |s| {
                // nalgebra writes a matrix as [data (column-major), rows, cols].
                let data = s["b"][0].as_array_mut().unwrap();
                for v in data.iter_mut() {
                    *v = Value::from(-v.as_f64().unwrap());
                }
            },
            "positive definite",
        ),
        // The QP's regularisation makes even a zero B factor (a re-signed
        // one was resumed).
        (
            "a zero B",
            |s| {
                for v in s["b"][0].as_array_mut().unwrap().iter_mut() {
                    *v = Value::from(0.0);
                }
            },
            "b has no positive diagonal entry",
        ),
        (
            "a trust box of nothing",
            |s| s["trust"] = Value::from(5e-324),
            "trust = 5e-324: the box never shrinks below",
        ),
        (
            "base outside the bounds",
            |s| s["base_x"][0] = Value::from(1e6),
            "base_x",
        ),
        // A count that wraps when the run adds to it (it reached
        // result.json as a small count), and a noise of no problem's.
        (
            "evaluations at 2⁶⁴ − 1",
            |s| s["evaluations"] = Value::from(u64::MAX),
            "evaluations",
        ),
        ("noise 0.9", |s| s["noise"] = Value::from(0.9), "noise"),
        // Claims no run writes (a fresh-user review re-signed them and
        // the run went on: 175 evaluations reached result.json where the
        // same run made 435).
        (
            "fewer evaluations than its history",
            |s| s["evaluations"] = Value::from(3),
            "evaluations = 3: fewer than iteration",
        ),
        (
            "negative seconds",
            |s| s["seconds"] = Value::from(-5.0),
            "seconds = -5",
        ),
        // A wall time of 1e308 s reached result.json and the console as
        // 309 digits; a trust box past its initial size changed the run.
        (
            "seconds of 1e308",
            |s| s["seconds"] = Value::from(1e308),
            "seconds = 1e308: a wall time is a number from 0 to 1e9",
        ),
        (
            "a trust box past its initial size",
            |s| s["trust"] = Value::from(12345.5),
            "trust = 12345.5: the box never grows past its initial 1",
        ),
        ("negative KKT", |s| s["kkt"] = Value::from(-1.0), "kkt = -1"),
        (
            "a crawl past its limit",
            |s| s["slow_iterations"] = Value::from(1_000_000_000u64),
            "slow_iterations",
        ),
        // Kept Jacobian columns: one flag per variable, each at most
        // KEPT_MAX (3) steps old.
        (
            "kept flags of the wrong length",
            |s| s["kept"] = serde_json::json!([1]),
            "kept: length 1",
        ),
        (
            "a column kept past its limit",
            |s| {
                let n = s["x"].as_array().unwrap().len();
                let mut k = vec![0u8; n];
                k[0] = 9;
                s["kept"] = serde_json::json!(k);
            },
            "kept[0] = 9",
        ),
        // The own evaluations of disagreeing discretisation checks, and
        // the futile ones in a row (a run ends at 4).
        (
            "a disagreement with a negative infeasibility",
            |s| s["disagreed"] = serde_json::json!([[0.5, -1.0]]),
            "disagreed[0]",
        ),
        (
            "futile checks past their limit",
            |s| s["futile_checks"] = Value::from(5),
            "futile_checks = 5: a run ends at 4",
        ),
        // Values the point does not evaluate to (each resumed before, and
        // the run went on from them to another result).
        (
            "an edited objective",
            |s| s["e"]["f"] = Value::from(0.5 * s["e"]["f"].as_f64().unwrap()),
            "e.f = ",
        ),
        (
            "an edited constraint value",
            |s| s["e"]["g"][0] = Value::from(s["e"]["g"][0].as_f64().unwrap() + 0.25),
            "e.g[0] = ",
        ),
        (
            "futile checks without the disagreements",
            |s| s["futile_checks"] = Value::from(2),
            "futile_checks = 2: more than the 0 disagreement(s)",
        ),
    ];
    for (what, edit, needle) in edits {
        let mut v = ck.clone();
        edit(&mut v["in_progress"][&key]);
        let sum = checkpoint_digest(&v);
        v["checksum"] = Value::String(sum);
        let o = resume_from(&v, &case_dir("state"), stop + 2);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        assert!(
            err.contains("checkpoint") && err.contains(needle),
            "{what}: {err}"
        );
    }
    // The checkpoint's own fields past what any run writes: the finished
    // optimisations' count, and the run's wall time so far.
    for (field, value, needle) in [
        (
            "iterations",
            Value::from(1u64 << 63),
            "iterations: 9223372036854775808",
        ),
        ("seconds", Value::from(1e308), "seconds = 1e308"),
    ] {
        let mut v = ck.clone();
        v[field] = value;
        v["checksum"] = Value::String(checkpoint_digest(&v));
        let o = resume_from(&v, &case_dir("state"), stop + 2);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(needle), "{err}");
    }
}
