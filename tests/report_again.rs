//! `slewgear report`: a finished run's report drawn again from its
//! result.json is the report the run wrote, byte for byte; every committed
//! result.json reads back losslessly; and a result that is damaged, of
//! another format or of another problem is refused (exit 2) with the file
//! and the field path.

mod common;

use common::{slewgear, tiny_problem};
use std::path::Path;

/// A fresh scratch directory, removed when the guard drops (also when the
/// test fails).
fn tmp(name: &str) -> tempfile::TempDir {
    common::scratch(&format!("slewgear_report_{name}_"))
}

/// Every file of `dir` but result.json and design.json, by name.
fn drawn(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.file_type().unwrap().is_file())
        .map(|e| (e.file_name().to_string_lossy().into_owned(), e.path()))
        .filter(|(n, _)| n != "result.json" && n != "design.json" && !n.starts_with('.'))
        .map(|(n, p)| (n, std::fs::read(p).unwrap()))
        .collect();
    v.sort();
    v
}

#[test]
fn a_report_drawn_again_is_the_one_the_run_wrote() {
    let d_guard = tmp("again");
    let d = d_guard.path();
    let problem = tiny_problem(d);
    let out = d.join("run");
    common::design_run(&problem, &out);
    let written = drawn(&out);
    let result = std::fs::read(out.join("result.json")).unwrap();
    assert!(written.iter().any(|(n, _)| n == "report.md"));
    assert!(written.iter().any(|(n, _)| n == "tip.svg"));
    assert!(written.iter().any(|(n, _)| n == "pitch_driving.dxf"));
    // Everything drawn is deleted, then drawn again.
    for (n, _) in &written {
        std::fs::remove_file(out.join(n)).unwrap();
    }
    let o = slewgear(&[
        "report",
        problem.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let again = drawn(&out);
    assert_eq!(
        written.iter().map(|f| &f.0).collect::<Vec<_>>(),
        again.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for ((n, a), (_, b)) in written.iter().zip(&again) {
        assert!(a == b, "{n} differs when drawn again");
    }
    assert_eq!(std::fs::read(out.join("result.json")).unwrap(), result);
}

/// The committed two-joint run and the one with a robust case 6 are drawn
/// again, byte for byte, by this build: every check `report` makes of a
/// result (the cases' optimiser accounts among them: two pairs' variable
/// names, case 5's gains alone, case 6's robust design) holds on them.
#[test]
fn committed_two_joint_and_robust_runs_are_drawn_again() {
    for name in ["two_beam", "one_beam_uncertain"] {
        let d_guard = tmp(&format!("committed_{name}"));
        let d = d_guard.path();
        let src = Path::new("results").join(name);
        let written = drawn(&src);
        std::fs::copy(src.join("result.json"), d.join("result.json")).unwrap();
        let o = slewgear(&[
            "report",
            &format!("problems/{name}.json"),
            "--out",
            d.to_str().unwrap(),
            "--quiet",
        ]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        // What report draws (design.json and design_robust.json are the
        // run's own) is what the run drew.
        let again = drawn(d);
        assert!(again.iter().any(|(n, _)| n == "report.md"), "{name}");
        assert!(
            again.len() + 2 >= written.len(),
            "{name}: {} files",
            again.len()
        );
        for (n, b) in &again {
            let a = written.iter().find(|(m, _)| m == n).map(|(_, a)| a);
            assert!(a == Some(b), "{name}: {n} differs when drawn again");
        }
    }
}

/// Each committed result.json deserialises into the result type and
/// serialises back to the same bytes: no field is lost or rounded, so a
/// report drawn from it can only be the run's.
#[test]
fn committed_results_read_back_losslessly() {
    let mut n = 0;
    for e in std::fs::read_dir("results").unwrap() {
        let f = e.unwrap().path().join("result.json");
        if !f.exists() {
            continue;
        }
        let r = slewgear::design::load_result(&f).unwrap_or_else(|e| panic!("{e}"));
        let text = serde_json::to_string_pretty(&r).unwrap();
        assert!(
            text.as_bytes() == std::fs::read(&f).unwrap(),
            "{} does not round-trip",
            f.display()
        );
        n += 1;
    }
    assert!(n >= 8, "only {n} committed results found");
}

#[test]
fn damaged_and_foreign_results_are_refused_with_file_and_field() {
    let d_guard = tmp("bad");
    let d = d_guard.path();
    let problem = d.join("one_beam_payload.json");
    std::fs::copy("problems/one_beam_payload.json", &problem).unwrap();
    let good: serde_json::Value =
        serde_json::from_slice(&std::fs::read("results/one_beam_payload/result.json").unwrap())
            .unwrap();
    let mut wrong_gains = good.clone();
    wrong_gains["cases"][3]["gains"][0][1] = serde_json::json!("large");
    let mut short_gains = good.clone();
    short_gains["cases"][3]["gains"][0] = serde_json::json!([1.0]);
    short_gains["design"]["gains"][0] = serde_json::json!([1.0]);
    let mut other_format = good.clone();
    other_format["format"] = serde_json::json!("slewgear-sweep-1");
    let mut no_cases = good.clone();
    no_cases.as_object_mut().unwrap().remove("cases");
    let mut other_hash = good.clone();
    other_hash["problem_hash"] = serde_json::json!("0123456789abcdef");
    let mut no_cases_at_all = good.clone();
    no_cases_at_all["cases"] = serde_json::json!([]);
    let mut no_case_4 = good.clone();
    no_case_4["cases"].as_array_mut().unwrap().remove(3);
    let mut two_laws = good.clone();
    let law = two_laws["cases"][3]["laws"][0].clone();
    two_laws["cases"][3]["laws"] = serde_json::json!([law.clone(), law]);
    // Well-formed gains of another design: not what the case's variables
    // give; and metrics that are not the case's slew's.
    let mut other_gains = good.clone();
    let g = other_gains["cases"][3]["gains"][0][0].as_f64().unwrap();
    other_gains["cases"][3]["gains"][0][0] = serde_json::json!(1.01 * g);
    other_gains["design"]["gains"][0][0] = serde_json::json!(1.01 * g);
    let mut other_metrics = good.clone();
    let m = other_metrics["cases"][3]["metrics"]["joints"][0]["tip_ise"]
        .as_f64()
        .unwrap();
    other_metrics["cases"][3]["metrics"]["joints"][0]["tip_ise"] = serde_json::json!(1.01 * m);
    let mut design_not_case_4 = good.clone();
    design_not_case_4["design"]["gains"][0][0] = serde_json::json!(0.0);
    let mut loose_verification = good.clone();
    loose_verification["settings"]["verification"]["max_steps"] = serde_json::json!(1u64 << 40);
    let mut other_name = good.clone();
    other_name["problem"] = serde_json::json!("two_beam");
    let mut no_outputs = good.clone();
    no_outputs["outputs"] = serde_json::json!([]);
    let mut lost_optimiser = good.clone();
    lost_optimiser["cases"][2]["optimiser"] = serde_json::Value::Null;
    // The optimiser's bookkeeping, printed by the report as it stands.
    let mut more_at_best = good.clone();
    more_at_best["cases"][2]["optimiser"]["starts_at_best"] = serde_json::json!(77);
    let mut negative_price = good.clone();
    negative_price["cases"][2]["optimiser"]["constraint_multipliers"][0] = serde_json::json!(-1e6);
    let mut negative_time = good.clone();
    negative_time["timing"]["wall_seconds"] = serde_json::json!(-5.5);
    // 1e308 s reached the console as 309 digits; an optimisation longer
    // than the run that held it.
    let mut endless_time = good.clone();
    endless_time["timing"]["wall_seconds"] = serde_json::json!(1e308);
    // The integrator's choice as the report prints it: an accuracy no run
    // uses, a trial's verdict against its own errors.
    let mut loose_accuracy = good.clone();
    loose_accuracy["settings"]["integrator"]["accuracy"] = serde_json::json!(1e308);
    let mut flipped_trial = good.clone();
    let meets = flipped_trial["settings"]["integrator"]["trials"][0]["meets_accuracy"]
        .as_bool()
        .unwrap();
    flipped_trial["settings"]["integrator"]["trials"][0]["meets_accuracy"] =
        serde_json::json!(!meets);
    // The candidate-peak form's integrator follows from the choice; a
    // trial's work is what the choice ranks.
    let mut other_peaks_form = good.clone();
    other_peaks_form["settings"]["integrator"]["peaks_form"] = serde_json::json!("dop853");
    let mut cheaper_trial = good.clone();
    for t in cheaper_trial["settings"]["integrator"]["trials"]
        .as_array_mut()
        .unwrap()
    {
        if t["method"] == "dop853" {
            t["evaluations"] = serde_json::json!(1);
            t["samples"] = serde_json::json!(1);
        }
    }
    let mut inside_out_time = good.clone();
    inside_out_time["timing"]["optimisation_seconds"] =
        serde_json::json!(good["timing"]["wall_seconds"].as_f64().unwrap() + 1.0);
    // A case's name and description are the run's (the report prints
    // them), a count beyond any run's is named by its own field, and the
    // file is one object.
    let mut renamed_case = good.clone();
    renamed_case["cases"][3]["name"] = serde_json::json!("bogus");
    let mut redescribed_case = good.clone();
    redescribed_case["cases"][2]["description"] = serde_json::json!("the best");
    let mut endless_iterations = good.clone();
    endless_iterations["cases"][3]["optimiser"]["iterations"] = serde_json::json!(1u64 << 60);
    let in_array = serde_json::json!([good.clone()]);
    let mut few_evaluations = good.clone();
    few_evaluations["cases"][2]["optimiser"]["evaluations"] = serde_json::json!(0);
    // The optimiser's account against its own design (session 16: each
    // was printed by the report as it stood).
    let mut bound_renamed = good.clone();
    bound_renamed["cases"][3]["optimiser"]["at_bounds"] =
        serde_json::json!([["G[9][9]", -1e300, "lower"]]);
    let mut short_x = good.clone();
    short_x["cases"][3]["optimiser"]["x"] = serde_json::json!([1.0]);
    let mut moved_x = good.clone();
    let x0 = moved_x["cases"][3]["optimiser"]["x"][0].as_f64().unwrap();
    moved_x["cases"][3]["optimiser"]["x"][0] = serde_json::json!(1.01 * x0);
    let mut no_backoff = good.clone();
    no_backoff["cases"][2]["optimiser"]["extra_backoff"] = serde_json::json!([]);
    let mut many_refinements = good.clone();
    many_refinements["cases"][2]["optimiser"]["refinements"] = serde_json::json!(1u64 << 60);
    let mut wrapped_count = good.clone();
    wrapped_count["cases"][2]["optimiser"]["evaluations"] = serde_json::json!(u64::MAX);
    let mut no_threads = good.clone();
    no_threads["timing"]["threads"] = serde_json::json!(0);
    // A gain of 1e308 spun nalgebra's unbounded Schur iteration for ever.
    let mut huge_gain = good.clone();
    huge_gain["cases"][2]["gains"][0][0] = serde_json::json!(1e308);
    // Numbers that follow from the slews, edited: the report would draw them.
    let mut edited_objective = good.clone();
    edited_objective["cases"][3]["objective"] = serde_json::json!(-5.0);
    let mut edited_constraint = good.clone();
    edited_constraint["cases"][3]["constraints"][0]["value"] = serde_json::json!(123.0);
    let mut edited_comparison = good.clone();
    edited_comparison["comparison"]["design_over_circular_optimised"] = serde_json::json!(1e308);
    // A converged run's design file said to be unconverged (or the other
    // way round: the field follows from the verdict).
    let mut edited_unconverged = good.clone();
    edited_unconverged["design"]["unconverged"] = serde_json::json!(["invented"]);
    // The best objective is reached by one start at least.
    let mut no_start_at_best = good.clone();
    no_start_at_best["cases"][3]["optimiser"]["starts_at_best"] = serde_json::json!(0);
    let mut edited_verdict = good.clone();
    edited_verdict["verdict"]["all_converged_and_verified"] = serde_json::json!(false);
    edited_verdict["verdict"]["problems"] = serde_json::json!(["invented"]);
    // Constraints that are no constraint, or another structure's.
    let mut unknown_constraint = good.clone();
    unknown_constraint["cases"][3]["constraints"][0]["name"] = serde_json::json!("bogus");
    let mut other_constraint = good.clone();
    other_constraint["cases"][3]["constraints"][0]["name"] =
        serde_json::json!("convexity_driving_2");
    // Settings this build does not run with, and numbers that follow from
    // the laws (the gears' checks) or from the shaper's mode.
    let mut loose_tolerance = good.clone();
    loose_tolerance["settings"]["optimiser"]["feasibility_tolerance"] = serde_json::json!(1e308);
    let mut other_rtol = good.clone();
    other_rtol["settings"]["simulation"]["rtol"] = serde_json::json!(-1e-7);
    let mut flipped_gears = good.clone();
    let was = flipped_gears["cases"][3]["gears"][0]["feasible"]
        .as_bool()
        .unwrap();
    flipped_gears["cases"][3]["gears"][0]["feasible"] = serde_json::json!(!was);
    let mut foreign_price = good.clone();
    foreign_price["cases"][3]["prices"][0]["constraint"] = serde_json::json!("cam_extent_3");
    let mut edited_shaper = good.clone();
    edited_shaper["cases"][4]["shaper"]["impulses"][1]["amplitude"] = serde_json::json!(1e308);
    // A status its own numbers contradict.
    let mut false_status = good.clone();
    false_status["cases"][3]["optimiser"]["kkt_residual"] = serde_json::json!(0.5);
    // Prices and summaries a run never writes (a helper's probe: each was
    // printed in report.md, exit 0).
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v = good.clone();
        f(&mut v);
        v.to_string()
    };
    let price_edits: Vec<(&str, String, &str)> = vec![
        (
            "a negative price multiplier",
            edit(&|v| v["cases"][3]["prices"][0]["multiplier"] = serde_json::json!(-1.0)),
            "cases[3].prices: not the constraints whose multiplier",
        ),
        (
            "a negative price per unit",
            edit(&|v| v["cases"][3]["prices"][0]["per_unit"] = serde_json::json!(-1.0)),
            "cases[3].prices[0].per_unit",
        ),
        (
            "a price in percent that is not its per-unit price's",
            edit(&|v| v["cases"][3]["prices"][0]["percent_per_percent"] = serde_json::json!(-50.0)),
            "cases[3].prices[0].percent_per_percent",
        ),
        (
            "a price listed twice",
            edit(&|v| {
                let p = v["cases"][3]["prices"][0].clone();
                v["cases"][3]["prices"].as_array_mut().unwrap().push(p);
            }),
            "cases[3].prices: not the constraints whose multiplier",
        ),
        (
            "a negative KKT residual",
            edit(&|v| v["cases"][3]["optimiser"]["kkt_residual"] = serde_json::json!(-1.0)),
            "cases[3].optimiser.kkt_residual",
        ),
        (
            "a continuation past the history",
            edit(&|v| {
                v["cases"][3]["optimiser"]["continuations"] =
                    serde_json::json!([[9999, "refinement"]])
            }),
            "cases[3].optimiser.continuations[0]",
        ),
        (
            "an unknown field",
            edit(&|v| v["cases"][3]["zzz"] = serde_json::json!(1)),
            "unknown field `zzz`",
        ),
        // The first price doubled (in range): it is the one named, not the
        // correct ones after it (the run's case-1 objective is the one
        // most prices imply).
        (
            "the first price's per-unit value doubled",
            edit(&|v| {
                let p = &mut v["cases"][2]["prices"][0]["per_unit"];
                *p = serde_json::json!(2.0 * p.as_f64().unwrap());
            }),
            "cases[2].prices[0].per_unit",
        ),
        // An output label dropped is named as that, before G's shape.
        (
            "an output label dropped",
            edit(&|v| {
                v["outputs"].as_array_mut().unwrap().pop();
            }),
            "outputs:",
        ),
    ];
    let cases: Vec<(&str, String, &str)> = price_edits
        .into_iter()
        .chain(vec![
            (
                "a feasibility tolerance of 1e308",
                loose_tolerance.to_string(),
                "settings.optimiser",
            ),
            (
                "a negative rtol",
                other_rtol.to_string(),
                "settings.simulation",
            ),
            (
                "a gear check flipped",
                flipped_gears.to_string(),
                "cases[3].gears",
            ),
            (
                "a price of a third joint's constraint",
                foreign_price.to_string(),
                "cases[3].prices",
            ),
            (
                "a shaper impulse of 1e308",
                edited_shaper.to_string(),
                "cases[4].shaper",
            ),
            (
                "a constraint name that is none",
                unknown_constraint.to_string(),
                "cases[3].constraints[0].name",
            ),
            (
                "a two-joint constraint in a one-joint result",
                other_constraint.to_string(),
                "cases[3].constraints: not the constraints of a 1-joint design",
            ),
            (
                "a converged status with a KKT residual of 0.5",
                false_status.to_string(),
                "cases[3].optimiser.status",
            ),
            (
                "a gain of 1e308",
                huge_gain.to_string(),
                "cases[2].gains[0][0]",
            ),
            (
                "an edited objective",
                edited_objective.to_string(),
                "cases[3].objective",
            ),
            (
                "an edited constraint",
                edited_constraint.to_string(),
                "cases[3].constraints",
            ),
            (
                "an edited comparison",
                edited_comparison.to_string(),
                "comparison",
            ),
            ("an edited verdict", edited_verdict.to_string(), "verdict"),
            (
                "a case renamed",
                renamed_case.to_string(),
                "cases[3].name: `bogus`: case 4 is `design`",
            ),
            (
                "a case described otherwise",
                redescribed_case.to_string(),
                "cases[2].description: `the best`: case 3 is \"the best circular design",
            ),
            (
                "2⁶⁰ iterations",
                endless_iterations.to_string(),
                "cases[3].optimiser.iterations",
            ),
            (
                "the result inside an array",
                in_array.to_string(),
                "not a JSON object",
            ),
            (
                "no start at the best",
                no_start_at_best.to_string(),
                "cases[3].optimiser: 0 of 1 starts at the best",
            ),
            (
                "a design file's unconverged list that is not the verdict's",
                edited_unconverged.to_string(),
                "design.unconverged: not the verdict's problems",
            ),
            ("not JSON", "{\"format\":".into(), "not JSON"),
            (
                "a gain that is no number",
                wrong_gains.to_string(),
                "cases[3].gains[0][1]",
            ),
            (
                "G of the wrong shape",
                short_gains.to_string(),
                "cases[3].gains: G must be",
            ),
            ("another format", other_format.to_string(), "format"),
            ("no cases", no_cases.to_string(), "cases"),
            ("another problem's hash", other_hash.to_string(), "hash"),
            (
                "an empty case list",
                no_cases_at_all.to_string(),
                "cases: the ids are []",
            ),
            (
                "no case 4",
                no_case_4.to_string(),
                "cases: the ids are [1, 2, 3, 5]",
            ),
            (
                "two laws for one pair",
                two_laws.to_string(),
                "cases[3].laws",
            ),
            (
                "gains that are not the case's variables'",
                other_gains.to_string(),
                "cases[3].optimiser.x: does not give",
            ),
            (
                "metrics that are not the case's slew's",
                other_metrics.to_string(),
                "cases[3].metrics: the case's slew does not reproduce",
            ),
            (
                "a design that is not case 4",
                design_not_case_4.to_string(),
                "design: not case 4's laws and gains",
            ),
            (
                "verification settings of no build",
                loose_verification.to_string(),
                "settings.verification",
            ),
            (
                "an optimised case without its optimiser",
                lost_optimiser.to_string(),
                "cases[2].optimiser: missing",
            ),
            (
                "another problem's name (the report's title)",
                other_name.to_string(),
                "problem: `two_beam`",
            ),
            (
                "the gains' output labels removed",
                no_outputs.to_string(),
                "outputs:",
            ),
            (
                "more starts at the best than starts",
                more_at_best.to_string(),
                "starts at the best",
            ),
            (
                "a negative price",
                negative_price.to_string(),
                "cases[2].optimiser.constraint_multipliers[0]",
            ),
            (
                "a negative wall time",
                negative_time.to_string(),
                "timing.wall_seconds",
            ),
            (
                "a wall time of 1e308 s",
                endless_time.to_string(),
                "timing.wall_seconds: 1e308 is not a duration",
            ),
            (
                "an accuracy of 1e308",
                loose_accuracy.to_string(),
                "settings.integrator.accuracy: 1e308",
            ),
            (
                "a trial's verdict flipped",
                flipped_trial.to_string(),
                "settings.integrator.trials[0].meets_accuracy",
            ),
            (
                "another integrator for the candidate-peak form",
                other_peaks_form.to_string(),
                "settings.integrator.peaks_form",
            ),
            (
                "a trial made cheaper than the choice",
                cheaper_trial.to_string(),
                "settings.integrator.chosen",
            ),
            (
                "an optimisation longer than its run",
                inside_out_time.to_string(),
                "timing.optimisation_seconds",
            ),
            (
                "fewer evaluations than iterations",
                few_evaluations.to_string(),
                "cases[2].optimiser.evaluations",
            ),
            (
                "a variable at a bound that is none",
                bound_renamed.to_string(),
                "cases[3].optimiser.at_bounds",
            ),
            (
                "fewer variables than the design",
                short_x.to_string(),
                "cases[3].optimiser.x: 1 values",
            ),
            (
                "variables that are not the case's laws",
                moved_x.to_string(),
                "cases[3].optimiser.x: does not give",
            ),
            (
                "no back-offs",
                no_backoff.to_string(),
                "cases[2].optimiser.extra_backoff",
            ),
            (
                "more refinement rounds than a run makes",
                many_refinements.to_string(),
                "cases[2].optimiser.refinements",
            ),
            (
                "a count past any run's",
                wrapped_count.to_string(),
                "cases[2].optimiser.evaluations",
            ),
            ("no threads", no_threads.to_string(), "timing.threads"),
        ])
        .collect();
    for (what, text, needle) in cases {
        let out = d.join("out");
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(out.join("result.json"), text).unwrap();
        let o = slewgear(&[
            "report",
            problem.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains("result.json"), "{what}: no file named: {err}");
        assert!(err.contains(needle), "{what}: `{needle}` not in: {err}");
        assert!(!err.contains("panicked"), "{what}: {err}");
    }
    // A mistyped folder is refused and not created.
    let typo = d.join("no_such_run");
    let o = slewgear(&[
        "report",
        problem.to_str().unwrap(),
        "--out",
        typo.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!typo.exists());
    // No result at all.
    let empty = d.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let o = slewgear(&[
        "report",
        problem.to_str().unwrap(),
        "--out",
        empty.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("result.json"));
}

/// A failed case's NaN (an optimiser that never evaluated: objective,
/// KKT residual and violation NaN), which JSON holds as null, reads back
/// as NaN and is written as null again.
#[test]
fn a_failed_cases_nan_reads_back() {
    let mut v: serde_json::Value =
        serde_json::from_slice(&std::fs::read("results/one_beam_payload/result.json").unwrap())
            .unwrap();
    for f in ["objective", "kkt_residual", "max_violation"] {
        v["cases"][2]["optimiser"][f] = serde_json::Value::Null;
    }
    v["cases"][2]["optimiser"]["history"][0]["f"] = serde_json::Value::Null;
    let d_guard = tmp("nan");
    let d = d_guard.path();
    let f = d.join("result.json");
    std::fs::write(&f, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    let r = slewgear::design::load_result(&f).unwrap_or_else(|e| panic!("{e}"));
    let o = r.cases[2].optimiser.as_ref().unwrap();
    assert!(o.objective.is_nan() && o.kkt_residual.is_nan() && o.max_violation.is_nan());
    assert!(o.history[0].f.is_nan());
    // As values (no key order); NaN is null in both.
    assert!(
        serde_json::to_value(&r).unwrap() == v,
        "does not write back the same"
    );
}
