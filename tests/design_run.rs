//! The one-beam design run end to end: verified constraints, reproducibility
//! across thread counts, and an interrupted run resumed to the same result.

mod common;

use slewgear::design::{run_design, ConstraintKind, DesignError, DesignOptions};

fn json_without_timing(r: &slewgear::design::DesignResult) -> String {
    let mut v = serde_json::to_value(r).unwrap();
    v.as_object_mut().unwrap().remove("timing");
    serde_json::to_string(&v).unwrap()
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

#[test]
fn design_is_verified_reproducible_and_resumable() {
    let p = common::one_beam_problem();
    let base_guard = common::scratch("slewgear_design_");
    let base = base_guard.path();
    // A: uninterrupted, two threads.
    let opts_a = DesignOptions::new(base.join("a"));
    let a = pool(2)
        .install(|| run_design(&p, &opts_a, &mut |_, _| {}))
        .unwrap();
    assert!(
        a.verified,
        "case 4 must satisfy every constraint in the verification run"
    );
    let design = &a.cases[3];
    for c in &design.constraints {
        assert!(
            c.satisfied,
            "{} = {} against {} ({})",
            c.name,
            c.value,
            c.limit,
            c.kind.symbol()
        );
    }
    for g in &design.gears {
        assert!(g.feasible, "{:?}", g.violations);
    }
    assert!(design.metrics.joints[0].gear_range_exit.is_none());
    let opt = design.optimiser.as_ref().unwrap();
    // The best independent optimum found so far is 5.0685e-5 m²·s; 0.1 %
    // above it is the bar.
    assert!(design.objective <= 5.0736e-5, "{}", design.objective);
    assert_eq!(opt.status, slewgear::opt::Status::Converged);
    assert!(opt.kkt_residual <= 1e-5, "KKT {}", opt.kkt_residual);
    assert!(a.verdict.all_converged_and_verified, "{:?}", a.verdict);
    // Active constraints are flagged: case 4 is pressed against its
    // residual_tip limit (MODEL.md §7: the circular LQR case exceeds it).
    assert!(
        design
            .constraints
            .iter()
            .any(|c| c.name.kind == ConstraintKind::ResidualTip && c.active),
        "{:?}",
        design.constraints
    );
    assert!(a.cases[0]
        .constraints
        .iter()
        .all(|c| c.name.kind != ConstraintKind::ResidualTip || !c.active));
    // The default tries the peaks (KS where they fail) and says which form
    // each optimised case's result is in.
    for c in &a.cases[2..] {
        let form = c.optimiser.as_ref().unwrap().time_maxima;
        assert!(
            matches!(
                form,
                slewgear::problem::TimeMaxima::Peaks | slewgear::problem::TimeMaxima::Ks { .. }
            ),
            "case {}: {form:?}",
            c.id
        );
    }
    // `auto` measured the three integrators and kept the one of least work
    // that meets the scoring accuracy (on one_beam DOPRI5 at rtol 1e-7 is
    // ~4e-4 off, DOP853 and lawson5 ~6e-5), and the candidate-peak form
    // scores with it unless it is DOP853.
    let choice = &a.settings.integrator;
    assert!(choice.measured && choice.trials.len() == 3, "{choice:?}");
    let kept = choice
        .trials
        .iter()
        .find(|t| t.method == choice.chosen)
        .unwrap();
    assert!(kept.meets_accuracy, "{choice:?}");
    for t in choice.trials.iter().filter(|t| t.meets_accuracy) {
        assert!(t.work() >= kept.work(), "{choice:?}");
        assert!(t.samples > 0 && t.evaluations > 0, "{choice:?}");
    }
    assert_eq!(
        choice.peaks_form,
        slewgear::design::accuracy::peaks_method(choice.chosen)
    );
    assert_eq!(a.settings.simulation.integrator, choice.chosen);
    assert_eq!(
        a.settings.verification.integrator,
        slewgear::sim::integrator::Method::Dop853
    );
    // Case 1 violates residual_tip (MODEL.md §7: about 1.5e-4 m).
    assert!(!a.cases[0].feasible);
    // Case 5: case 3's pairs with a ZVD-shaped reference, converged and
    // verified, and a shaper that really shapes (three impulses at 0, Δ, 2Δ).
    let shaped = &a.cases[4];
    let o5 = shaped.optimiser.as_ref().unwrap();
    assert!(
        o5.status.is_converged() && o5.kkt_residual <= 1e-5,
        "{o5:?}"
    );
    assert!(shaped.feasible);
    assert_eq!(
        serde_json::to_value(&shaped.laws).unwrap(),
        serde_json::to_value(&a.cases[2].laws).unwrap()
    );
    let sh = shaped.shaper.as_ref().expect("case 5 is shaped");
    assert_eq!(sh.impulses.len(), 3);
    assert!(sh.impulses[1].t > 0.0 && sh.impulses[2].t > sh.impulses[1].t);
    // Gains re-optimised with the shaper in the loop do at least as well
    // as case 3 with its gains (the start point of case 5 is case 3's).
    assert!(shaped.objective <= a.cases[2].objective);
    assert!(a.comparison.noncircular_beats_shaped.is_some());

    // B: interrupted after 25 iterations on one thread, then resumed.
    let mut opts_b = DesignOptions::new(base.join("b"));
    opts_b.stop_after = Some(25);
    let err = pool(1)
        .install(|| run_design(&p, &opts_b, &mut |_, _| {}))
        .unwrap_err();
    assert!(
        matches!(err, DesignError::Interrupted { iterations: 25, .. }),
        "{err}"
    );
    assert!(base.join("b/checkpoint.json").exists());
    let ck: serde_json::Value =
        serde_json::from_slice(&std::fs::read(base.join("b/checkpoint.json")).unwrap()).unwrap();
    let before = ck["seconds"]
        .as_f64()
        .expect("the checkpoint holds the run's time so far");
    assert!(before > 0.0);
    // The stop wrote the checkpoint of its own iteration (between stops
    // they are written at most once a second): it holds all 25 (on one
    // thread; beside it, a concurrent optimisation's next iteration would
    // add its own before stopping).
    let in_progress: u64 = ck["in_progress"]
        .as_object()
        .expect("the stopped optimisation's state")
        .values()
        .map(|s| s["iteration"].as_u64().unwrap())
        .sum();
    assert_eq!(ck["iterations"].as_u64().unwrap() + in_progress, 25);
    opts_b.stop_after = None;
    opts_b.resume = true;
    let resumed_at = std::time::Instant::now();
    let b = pool(1)
        .install(|| run_design(&p, &opts_b, &mut |_, _| {}))
        .unwrap();
    // The resumed run's timing counts the segment before the interruption.
    let segment = resumed_at.elapsed().as_secs_f64();
    // It is before + this call's time (a little under `segment`); one
    // that counted this segment alone would fall short by `before`.
    let own = b.timing.wall_seconds - before;
    assert!(
        own <= segment && own >= 0.9 * segment - 0.05,
        "{:?}: {before} s before the resume, {segment} s since",
        b.timing
    );
    assert_eq!(
        json_without_timing(&a),
        json_without_timing(&b),
        "resumed (1 thread) ≠ uninterrupted (2 threads)"
    );
}

#[test]
fn a_checkpoint_of_another_problem_is_refused() {
    let mut p = common::one_beam_problem();
    let tmp = common::scratch("slewgear_design_ck_");
    let dir = tmp.path().join("out");
    let mut opts = DesignOptions::new(dir.clone());
    opts.stop_after = Some(1);
    assert!(matches!(
        run_design(&p, &opts, &mut |_, _| {}),
        Err(DesignError::Interrupted { .. })
    ));
    p.slew.required_time_s = Some(5.5);
    opts.stop_after = None;
    opts.resume = true;
    let err = run_design(&p, &opts, &mut |_, _| {}).unwrap_err();
    assert!(err.to_string().contains("another problem"), "{err}");
}

#[test]
fn an_edited_checkpoint_is_refused_with_the_field() {
    let p = common::one_beam_problem();
    let tmp = common::scratch("slewgear_design_edit_");
    let dir = tmp.path().join("out");
    // The checksum refuses every edit before its fields are range-checked
    // (`SqpState::validate`, which guards a checksum-valid but inconsistent
    // state, is tested in tests/optimiser_defects.rs).
    for (field, value, expect) in [
        ("trust", serde_json::json!(-1.0), "checksum"),
        ("x", serde_json::json!([1.0]), "checksum"),
        (
            "iteration",
            serde_json::json!(1_000_000_000_000u64),
            "checksum",
        ),
    ] {
        let _ = std::fs::remove_dir_all(&dir);
        let mut opts = DesignOptions::new(dir.clone());
        opts.stop_after = Some(2);
        assert!(matches!(
            run_design(&p, &opts, &mut |_, _| {}),
            Err(DesignError::Interrupted { .. })
        ));
        let path = dir.join("checkpoint.json");
        let mut ck: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        // The first optimisation under way (cases run side by side).
        let running = ck["in_progress"].as_object_mut().unwrap();
        let first = running.keys().next().unwrap().clone();
        running[&first][field] = value;
        std::fs::write(&path, serde_json::to_string(&ck).unwrap()).unwrap();
        opts.stop_after = None;
        opts.resume = true;
        let err = run_design(&p, &opts, &mut |_, _| {}).unwrap_err();
        assert!(matches!(err, DesignError::BadCheckpoint(_)), "{err}");
        assert!(err.to_string().contains(expect), "{field}: {err}");
        assert!(err.to_string().contains("checkpoint.json"), "{err}");
    }
}

/// Cases 3 and 4 (then 4's second start and 5) run side by side and a
/// case's multistart starts run concurrently: the result must not depend
/// on the thread count or on what ran beside each optimisation.
#[test]
fn concurrent_cases_and_starts_are_bit_identical_for_one_and_two_threads() {
    let dir_guard = common::scratch("slewgear_concurrent_");
    let dir = dir_guard.path();
    let f = common::tiny_problem(dir);
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&f).unwrap()).unwrap();
    v["design"]["multistart"] = serde_json::json!(3);
    std::fs::write(&f, serde_json::to_string(&v).unwrap()).unwrap();
    let p = slewgear::problem::load(&f).unwrap();
    let results: Vec<String> = [1, 2]
        .into_iter()
        .map(|threads| {
            let opts = DesignOptions::new(dir.join(format!("t{threads}")));
            let r = pool(threads)
                .install(|| run_design(&p, &opts, &mut |_, _| {}))
                .unwrap();
            let case3 = r.cases[2].optimiser.as_ref().unwrap();
            assert_eq!(case3.starts, 3);
            starts_are_accounted_for(&r, &dir.join(format!("t{threads}")));
            json_without_timing(&r)
        })
        .collect();
    assert!(results[0] == results[1], "1 and 2 threads differ");
}

/// Every optimised case of a multistart run says how each start ended, in
/// result.json and the report; starts_at_best counts the ends that reached
/// the best; a result file whose ends contradict it is refused.
fn starts_are_accounted_for(r: &slewgear::design::DesignResult, out: &std::path::Path) {
    use slewgear::design::StartEnd;
    // Cases 3 and 5 end at one of their starts; case 4's may be its
    // second start from case 3's ratio (then its ends are not given).
    for c in r.cases.iter().filter(|c| c.optimiser.is_some()) {
        let o = c.optimiser.as_ref().unwrap();
        if c.id != 4 || !o.start_ends.is_empty() {
            assert_eq!(o.start_ends.len(), o.starts, "case {}", c.id);
        }
        if o.start_ends.is_empty() {
            continue;
        }
        assert_eq!(
            o.start_ends.iter().filter(|e| e.kept).count(),
            1,
            "case {}",
            c.id
        );
        let kept = StartEnd::kept_objective(&o.start_ends);
        let reached = o.start_ends.iter().filter(|e| e.reached(kept)).count();
        assert_eq!(reached, o.starts_at_best, "case {}", c.id);
        assert!(
            o.start_ends.iter().all(|e| e.evaluations > 0),
            "case {}",
            c.id
        );
    }
    let md = slewgear::report::design::report_markdown(r);
    assert!(md.contains("How each start ended"), "{md}");
    assert!(md.contains("| 3 circular_optimised | 3 |"), "{md}");
    std::fs::create_dir_all(out).unwrap();
    let mut v = serde_json::to_value(r).unwrap();
    let good = out.join("copied_result.json");
    std::fs::write(&good, serde_json::to_string(&v).unwrap()).unwrap();
    slewgear::design::load_result(&good).unwrap_or_else(|e| panic!("{e}"));
    let ends = v["cases"][2]["optimiser"]["start_ends"]
        .as_array_mut()
        .unwrap();
    ends.pop();
    let bad = out.join("bad_result.json");
    std::fs::write(&bad, serde_json::to_string(&v).unwrap()).unwrap();
    let edited = slewgear::design::load_result(&bad).unwrap_or_else(|e| panic!("{e}"));
    let err = slewgear::design::check_result(&edited)
        .unwrap_err()
        .to_string();
    assert!(err.contains("start_ends"), "{err}");
    // No start converged: none at the best, which a run can write and
    // `report` must read back.
    let mut v = serde_json::to_value(r).unwrap();
    let o = &mut v["cases"][2]["optimiser"];
    o["starts_at_best"] = serde_json::json!(0);
    for e in o["start_ends"].as_array_mut().unwrap() {
        e["status"] = serde_json::json!("stalled");
    }
    let none = out.join("none_at_best.json");
    std::fs::write(&none, serde_json::to_string(&v).unwrap()).unwrap();
    let read = slewgear::design::load_result(&none).unwrap_or_else(|e| panic!("{e}"));
    slewgear::design::check_result(&read).unwrap_or_else(|e| panic!("{e}"));
    slewgear::design::check_result(r).unwrap_or_else(|e| panic!("{e}"));
}
