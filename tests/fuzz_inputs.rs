//! A structure-aware fuzzer of the input parsers, on proptest: valid files
//! (shipped problems, a design file) with one to four values scaled by a
//! plausible factor (×1e-3 … ×1e3, ×−1) or replaced by hostile ones (zero,
//! negative, huge, tiny, wrong types, empty containers), or keys removed. Whatever parses must pass validation or be
//! refused with field errors, and an accepted problem must build its study
//! and simulate, or fail with a typed error — never panic.
//!
//! In `cargo test` it runs 64 cases per target with a fixed seed; the long
//! run is `PROPTEST_CASES=20000 PROPTEST_RNG_SEED=<n> cargo test --release
//! --test fuzz_inputs`.

use proptest::prelude::*;
use serde_json::{json, Value};
use slewgear::problem::{self, DesignFileSpec};
use slewgear::sim::RunOptions;
use slewgear::study::Study;

fn config() -> ProptestConfig {
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<u64>().ok());
    ProptestConfig {
        cases: env("PROPTEST_CASES").map_or(64, |c| c as u32),
        rng_seed: proptest::test_runner::RngSeed::Fixed(env("PROPTEST_RNG_SEED").unwrap_or(7)),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// JSON pointers of every leaf and every object member of `v`.
fn pointers(v: &Value, at: String, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, c) in m {
                let p = format!("{at}/{k}");
                out.push(p.clone());
                pointers(c, p, out);
            }
        }
        Value::Array(a) => {
            for (i, c) in a.iter().enumerate() {
                let p = format!("{at}/{i}");
                out.push(p.clone());
                pointers(c, p, out);
            }
        }
        _ => {}
    }
}

fn hostile(k: usize) -> Option<Value> {
    let v = [
        json!(0.0),
        json!(-1.0),
        json!(1e300),
        json!(-1e300),
        json!(1e-300),
        json!(0),
        json!(18446744073709551615u64),
        json!("x"),
        json!(null),
        json!(true),
        json!([]),
        json!({}),
        json!([[0.0, 1.0]]),
        json!({"deg": 1e308}),
        json!({"rad": -0.0}),
    ];
    // The last index removes the member.
    v.get(k % (v.len() + 1)).cloned()
}

/// `base` with the values at the chosen pointers replaced (or removed).
fn mutate(base: &Value, picks: &[(usize, usize)]) -> Value {
    let mut ptrs = Vec::new();
    pointers(base, String::new(), &mut ptrs);
    let mut v = base.clone();
    for &(p, h) in picks {
        let ptr = &ptrs[p % ptrs.len()];
        // Half the picks scale a number (a plausible but off value, which
        // reaches the models and the slew); the rest are hostile.
        const SCALES: [f64; 7] = [1e-3, 0.1, 0.5, 2.0, 10.0, 1e3, -1.0];
        if h < 50 {
            if let Some(Value::Number(n)) = v.pointer(ptr).cloned() {
                let x = n.as_f64().unwrap_or(0.0) * SCALES[h % SCALES.len()];
                if let Some(slot) = v.pointer_mut(ptr) {
                    *slot = json!(x);
                }
                continue;
            }
        }
        match hostile(h) {
            Some(new) => {
                if let Some(slot) = v.pointer_mut(ptr) {
                    *slot = new;
                }
            }
            None => {
                let (parent, key) = ptr.rsplit_once('/').unwrap();
                match v.pointer_mut(parent) {
                    Some(Value::Object(m)) => {
                        m.remove(key);
                    }
                    Some(Value::Array(a)) => {
                        if let Ok(i) = key.parse::<usize>() {
                            if i < a.len() {
                                a.remove(i);
                            }
                        }
                    }
                    _ => {}
                }
            }
        }
    }
    v
}

fn shipped() -> Vec<Value> {
    ["one_beam", "two_beam", "gear_example", "one_beam_payload"]
        .iter()
        .map(|n| {
            serde_json::from_str(&std::fs::read_to_string(format!("problems/{n}.json")).unwrap())
                .unwrap()
        })
        .collect()
}

/// A short slew keeps a fuzz case cheap; the plant is what is fuzzed.
fn short(mut p: problem::ProblemSpec) -> problem::ProblemSpec {
    if let Some(t) = &mut p.slew.duration_s {
        *t = t.min(1.0);
    }
    if let Some(t) = &mut p.slew.required_time_s {
        *t = t.min(0.8);
    }
    p
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn mutated_problems_are_refused_or_run(
        which in 0usize..4,
        picks in proptest::collection::vec((0usize..10_000, 0usize..100), 1..5),
    ) {
        let base = &shipped()[which];
        let text = serde_json::to_string(&mutate(base, &picks)).unwrap();
        match problem::parse(&text) {
            Err(errs) => prop_assert!(!errs.is_empty()),
            Ok(p) => {
                let p = short(p);
                if problem::validate(&p).is_empty() {
                    if let Ok(study) = Study::new(&p) {
                        let g = study.default_gains();
                        // Either a slew or a typed error.
                        let _ = study.run(&study.circular(), &g, RunOptions::default(), None);
                    }
                }
            }
        }
    }

    #[test]
    fn mutated_design_files_are_refused_or_applied(
        picks in proptest::collection::vec((0usize..10_000, 0usize..100), 1..4),
    ) {
        let base = json!({
            "problem": "one_beam",
            "laws": [{"hyperbolic": {"c1": {"rad": 1.2}, "c2": {"rad": 1.9854}}}],
            "gains": [[1.0, 1.7127, -0.2435, -0.0497, -0.0253]]
        });
        let p = short(problem::load(std::path::Path::new("problems/one_beam.json")).unwrap());
        let study = Study::new(&p).unwrap();
        let text = serde_json::to_string(&mutate(&base, &picks)).unwrap();
        if let Ok(d) = serde_json::from_str::<DesignFileSpec>(&text) {
            if let Ok((plant, g)) = study.apply_design(&d) {
                let _ = study.run(&plant, &g, RunOptions::default(), None);
            }
        }
    }
}
