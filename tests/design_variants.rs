//! Design runs on ordinary variants of one_beam (MODEL.md §7b) converge
//! and reach the optima an independent SLSQP script found on them (tip_ise
//! in m²·s; 0.1 % above its figures, 1 % for the payload, whose script
//! modelled the payload's rotary inertia slightly differently).

mod common;

use slewgear::design::{run_design, DesignOptions};

/// A fresh scratch directory `slewgear_<what>_…`, removed when the guard
/// drops (also when the test fails).
fn scratch(what: &str) -> tempfile::TempDir {
    common::scratch(&format!("slewgear_{what}_"))
}

fn design(name: &str) -> slewgear::design::DesignResult {
    let path = format!("problems/{name}.json");
    run(
        name,
        &slewgear::problem::load(std::path::Path::new(&path)).unwrap(),
    )
}

/// A design run of `p` in a fresh temporary folder named by `tag`.
fn run(tag: &str, p: &slewgear::problem::ProblemSpec) -> slewgear::design::DesignResult {
    let tmp = scratch(&format!("variant_{tag}"));
    let dir = tmp.path().join("out");
    run_design(p, &DesignOptions::new(dir), &mut |_, _| {}).unwrap()
}

/// An optimised case converged (KKT ≤ 1e-5, scaled) and its verification
/// slew holds every constraint.
fn assert_converged_and_verified(tag: &str, c: &slewgear::design::CaseResult) {
    let o = c.optimiser.as_ref().unwrap();
    assert!(
        o.status.is_converged() && o.kkt_residual <= 1e-5 && c.feasible,
        "{tag} case {}: {:?}, KKT {:e}, feasible {}",
        c.id,
        o.status,
        o.kkt_residual,
        c.feasible
    );
}

fn check(name: &str, case3: f64, case4: f64, slack: f64) {
    let r = design(name);
    for (id, bar) in [(3usize, case3), (4, case4)] {
        let c = &r.cases[id - 1];
        let o = c.optimiser.as_ref().unwrap();
        assert!(
            o.status.is_converged(),
            "{name} case {id}: {:?}, KKT {:e}",
            o.status,
            o.kkt_residual
        );
        assert!(
            o.kkt_residual <= 1e-5,
            "{name} case {id}: KKT {:e}",
            o.kkt_residual
        );
        assert!(c.feasible, "{name} case {id} failed its verification");
        assert!(
            c.objective <= bar * (1.0 + slack),
            "{name} case {id}: {:e} against {bar:e}",
            c.objective
        );
    }
    assert_converged_and_verified(name, &r.cases[4]);
    assert!(r.verdict.all_converged_and_verified, "{:?}", r.verdict);
    assert_eq!(
        r.comparison.noncircular_beats_circular_optimised,
        Some(true)
    );
}

#[test]
fn payload_variant_converges_to_the_reference_optima() {
    check("one_beam_payload", 1.1235e-3, 5.809e-4, 0.01);
}

#[test]
fn sixty_degree_variant_converges_to_the_reference_optima() {
    check("one_beam_60deg", 3.4663e-5, 2.0480e-5, 0.001);
}

#[test]
fn long_beam_variant_converges_to_the_reference_optima() {
    check("one_beam_long", 7.543e-3, 2.707e-3, 0.001);
}

/// The KS form of the time maxima (`design.time_maxima = {"ks": {"rho":
/// 100}}`) on one_beam: every optimised case converges and verifies (its
/// back-off iterated until the exact maxima meet their limits), case 4
/// within the same bar as the default form, at a fraction of the cost.
#[test]
fn the_ks_form_converges_on_one_beam() {
    let mut p = slewgear::problem::load(std::path::Path::new("problems/one_beam.json")).unwrap();
    if let Some(d) = &mut p.design {
        d.time_maxima = slewgear::problem::TimeMaxima::Ks { rho: 100.0 };
    }
    let tmp = scratch("variant_ks");
    let dir = tmp.path().join("out");
    let r = run_design(&p, &DesignOptions::new(dir), &mut |_, _| {}).unwrap();
    for c in &r.cases[2..] {
        let o = c.optimiser.as_ref().unwrap();
        assert!(
            o.status.is_converged() && o.kkt_residual <= 1e-5,
            "case {}: {o:?}",
            c.id
        );
        assert!(c.feasible, "case {} failed its verification", c.id);
    }
    assert!(
        r.cases[3].objective <= 5.0736e-5,
        "{}",
        r.cases[3].objective
    );
    assert!(r.cases[3].optimiser.as_ref().unwrap().evaluations < 1500);
}

/// The exponential integrator end to end: one_beam in the KS form scored
/// by lawson5 converges and verifies (DOP853 at rtol 1e-10) in every
/// optimised case, reaches the case 4 optimum within 0.1 % of the best
/// known (5.0685e-5), and result.json records the integrator it used.
#[test]
fn one_beam_scored_by_the_exponential_integrator_converges() {
    use slewgear::problem::{IntegratorSpec, TimeMaxima};
    use slewgear::sim::integrator::Method;
    let mut p = slewgear::problem::load(std::path::Path::new("problems/one_beam.json")).unwrap();
    p.simulation.integrator = IntegratorSpec::Lawson5;
    p.design.as_mut().unwrap().time_maxima = TimeMaxima::Ks { rho: 100.0 };
    let tmp = scratch("lawson5");
    let dir = tmp.path().join("out");
    let r = run_design(&p, &DesignOptions::new(dir), &mut |_, _| {}).unwrap();
    assert_eq!(r.settings.integrator.chosen, Method::Lawson5);
    assert!(r.verdict.all_converged_and_verified, "{:?}", r.verdict);
    for id in [3usize, 4, 5] {
        let o = r.cases[id - 1].optimiser.as_ref().unwrap();
        assert!(
            o.status.is_converged() && o.kkt_residual <= 1e-5,
            "case {id}: {:?}",
            o.status
        );
    }
    assert!(
        r.cases[3].objective <= 5.0736e-5,
        "case 4: {:e}",
        r.cases[3].objective
    );
}

/// one_beam with one field changed in the test itself (values no shipped
/// problem has: the run must converge in general, not on a list).
fn design_changed(
    tag: &str,
    change: impl Fn(&mut serde_json::Value),
) -> slewgear::design::DesignResult {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("problems/one_beam.json").unwrap()).unwrap();
    change(&mut v);
    let r = run(tag, &slewgear::problem::parse(&v.to_string()).unwrap());
    for c in &r.cases[2..5] {
        assert_converged_and_verified(tag, c);
    }
    assert!(
        r.verdict.all_converged_and_verified,
        "{tag}: {:?}",
        r.verdict
    );
    r
}

#[test]
fn unshipped_variants_converge_and_verify() {
    design_changed("damped", |v| {
        v["plant"]["one_beam"]["beam"]["damping_ratios"] = serde_json::json!([0.01, 0.01, 0.01]);
    });
    design_changed("light_hub", |v| {
        v["plant"]["one_beam"]["hub_inertia_kg_m2"] = serde_json::json!(0.01);
    });
}

/// A slew from 90° back to 0 is one_beam's mirrored (no gravity, the
/// pair its mirror image, the gains' signs unchanged): each optimised case
/// reaches the positive slew's optimum. The two runs take different
/// floating-point paths, so their converged optima agree to the KKT test's
/// reach, not to the bit: 1e-4 relative (seen 2e-6); a sign slip in the
/// gear, the reference or the target would cost percent.
#[test]
fn a_negative_slew_designs_to_the_mirrored_optimum() {
    let pos = design_changed("positive", |_| {});
    let neg = design_changed("negative", |v| {
        let j = &mut v["slew"]["joints"][0];
        (j["start"]["deg"], j["target"]["deg"]) = (serde_json::json!(90.0), serde_json::json!(0.0));
    });
    for (p, n) in pos.cases[2..5].iter().zip(&neg.cases[2..5]) {
        let rel = (n.objective - p.objective).abs() / p.objective;
        assert!(
            rel <= 1e-4,
            "case {}: {:e} against {:e} ({rel:e})",
            p.id,
            n.objective,
            p.objective
        );
    }
}

/// Convergence under mode refinement: with 0.5 % structural damping, 6
/// modes design to within 5 % of 3 modes in every optimised case (seen:
/// case 3 0.2 %, case 4 1.5 %, case 5 0.1 %; the higher modes' share of
/// the tip is small). Undamped, 6 modes cost 3.3× in tip_ise: modes 4–6
/// have no damping but what the gauges' feedback gives them, and the
/// stability margin (0.05 /s) binds on them — the 3-mode design run on
/// the 6-mode plant has −0.0086 /s — which is the problem as posed, not
/// the model's error, so the comparison is made damped.
#[test]
fn a_damped_design_converges_under_mode_refinement() {
    let damped = |modes: usize| {
        move |v: &mut serde_json::Value| {
            let b = &mut v["plant"]["one_beam"]["beam"];
            b["modes"] = serde_json::json!(modes);
            b["damping_ratios"] = serde_json::json!(vec![0.005; modes]);
            let mut q = vec![1.0];
            q.extend(vec![100.0; modes]);
            q.extend(vec![1.0; modes + 1]);
            v["control"]["lqr"]["q_diag"] = serde_json::json!(q);
        }
    };
    let three = design_changed("modes3_damped", damped(3));
    let six = design_changed("modes6_damped", damped(6));
    for (a, b) in three.cases[2..5].iter().zip(&six.cases[2..5]) {
        let rel = (b.objective - a.objective).abs() / a.objective;
        assert!(
            rel <= 0.05,
            "case {}: 6 modes {:e} against 3 modes {:e} ({rel:e})",
            a.id,
            b.objective,
            a.objective
        );
    }
}

/// The default choice of form (`peaks_then_ks`) runs the candidate peaks,
/// and KS only for a case the peaks did not bring to a converged, verified
/// optimum. On the tiny problem every case the peaks alone converge and
/// verify is theirs bit for bit, at their cost; held to 3 iterations no
/// case converges, and case 3 (which depends on no other case) costs
/// exactly both forms' runs.
#[test]
fn the_default_form_runs_ks_only_where_the_peaks_fail() {
    use slewgear::problem::TimeMaxima;
    let dir_guard = scratch("fallback");
    let dir = dir_guard.path();
    let peaks = slewgear::problem::load(&common::tiny_problem(dir)).unwrap();
    let with = |form: TimeMaxima| {
        let mut p = peaks.clone();
        p.design.as_mut().unwrap().time_maxima = form;
        p
    };
    let fallback = with(TimeMaxima::default());
    assert_eq!(TimeMaxima::default(), TimeMaxima::PeaksThenKs);
    let go = |tag: &str, p: &slewgear::problem::ProblemSpec, iterations: Option<usize>| {
        let mut o = DesignOptions::new(dir.join(tag));
        if let Some(n) = iterations {
            o.optimiser.max_iterations = n;
        }
        run_design(p, &o, &mut |_, _| {}).unwrap()
    };
    let a = go("peaks", &peaks, None);
    let b = go("fallback", &fallback, None);
    let ok = |c: &slewgear::design::CaseResult| {
        c.feasible && c.optimiser.as_ref().unwrap().status.is_converged()
    };
    assert!(
        a.cases[2..5].iter().all(ok),
        "the peaks alone must converge here"
    );
    for (x, y) in a.cases[2..5].iter().zip(&b.cases[2..5]) {
        let (ox, oy) = (x.optimiser.as_ref().unwrap(), y.optimiser.as_ref().unwrap());
        assert_eq!(oy.time_maxima, TimeMaxima::Peaks, "case {}", x.id);
        assert_eq!(ox.x, oy.x, "case {}", x.id);
        assert_eq!(ox.evaluations, oy.evaluations, "case {}", x.id);
    }
    let short = |tag: &str, p| go(tag, p, Some(3)).cases[2].clone();
    let (p3, k3, f3) = (
        short("peaks3", &peaks),
        short("ks3", &with(TimeMaxima::Ks { rho: 100.0 })),
        short("fallback3", &fallback),
    );
    assert!(!ok(&p3), "3 iterations must not converge");
    let cost = |c: &slewgear::design::CaseResult| c.optimiser.as_ref().unwrap().evaluations;
    assert_eq!(cost(&f3), cost(&p3) + cost(&k3));
}

/// Under the default form a warm start whose peaks fail and whose KS
/// run succeeds does not preempt the problem's own start in the peaks:
/// the payload sweep's 1 kg point, started from its base's circular
/// optimum (the committed sweep base's, session 18), crawls in the peaks there
/// (500 iterations), and its KS optimum is 0.9 % above the one the peaks
/// reach from the cold start (3.5528e-3 m²·s). Case 3 must end with the
/// peaks' optimum, not KS's.
#[test]
fn a_warm_ks_result_does_not_preempt_the_cold_peaks() {
    use slewgear::design::run::WarmStart;
    use slewgear::problem::TimeMaxima;
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("problems/one_beam_payload.json").unwrap())
            .unwrap();
    v["plant"]["one_beam"]["payload"]["mass_kg"] = serde_json::json!(1.0);
    let p: slewgear::problem::ProblemSpec = serde_json::from_value(v).unwrap();
    assert_eq!(
        p.design.as_ref().unwrap().time_maxima,
        TimeMaxima::PeaksThenKs
    );
    let tmp = scratch("warm_ks");
    let dir = tmp.path().join("out");
    let mut o = DesignOptions::new(dir);
    o.warm_start = Some(WarmStart {
        case3: Some(vec![
            3.999999999896842,
            7.7686270226337495,
            8.719743627519636,
            -19.999999999998565,
            -19.999999999996668,
            -4.065204602138496,
        ]),
        case4: None,
    });
    let r = run_design(&p, &o, &mut |_, _| {}).unwrap();
    let c3 = &r.cases[2];
    assert_converged_and_verified("warm 1 kg", c3);
    assert_eq!(
        c3.optimiser.as_ref().unwrap().time_maxima,
        TimeMaxima::Peaks
    );
    assert!(c3.objective <= 3.5528e-3 * 1.0001, "{}", c3.objective);
}

/// A 20:1 gearbox (one_beam has 15:1): SQP's case 4 steps along the
/// curved residual rows after T_req, where an accepted trial on the trust
/// box puts back the violation its step removed on the linearisation.
/// Without the correction of such held-back trials case 4 took 3 214
/// slews: 366 iterations, 160 of them with the box alternating between
/// 3.4e-3 (r = 0.84, so it doubles) and 6.8e-3 (r = 0.17, so it halves),
/// the violation 1.4e-6 ↔ 3.2e-7. With it 981. The bar, 1 500, sits
/// between them.
#[test]
fn a_gearbox_variant_is_not_held_back_by_its_curved_rows() {
    let r = design_changed("gearbox_20", |v| {
        v["plant"]["one_beam"]["drive"]["gearbox_reduction"] = serde_json::json!(20.0);
    });
    let slews = r.cases[3].optimiser.as_ref().unwrap().evaluations;
    assert!(slews <= 1500, "case 4 took {slews} slews");
}
