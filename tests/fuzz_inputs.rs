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

mod common;

use common::fuzz::{config, mutate};
use proptest::prelude::*;
use serde_json::{json, Value};
use slewgear::problem::{self, DesignFileSpec};
use slewgear::sim::RunOptions;
use slewgear::study::Study;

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
