//! The optimiser's derivatives come from replays of a frozen discretisation
//! (MODEL.md §7): the step sequence and samples of a base slew, reused at
//! nearby points. That is only sound if a replay's derivative is the
//! derivative of the slew itself. Checked here, for every integrator, on
//! one_beam's design optimum in the KS form: the objective's and the
//! near-active rows' central differences by replay (h = 1e-6) against
//! central differences of fresh DOP853 slews (h = 1e-4), the reference.

mod common;

use slewgear::design::problem::GearVariables;
use slewgear::design::SlewDesign;
use slewgear::opt::{Evaluation, NlpProblem};
use slewgear::problem::TimeMaxima;
use slewgear::sim::integrator::Method;
use slewgear::study::Study;

/// Relative agreement required, of a gradient's largest component. The
/// reference is converged: fresh DOP853 slews at rtol 1e-10 give the same
/// differences at h = 1e-4 and 1e-5 to 1e-6 (measured), and each
/// integrator's replays met it to 1.1e-4 (DOPRI5, DOP853) and 4e-4
/// (Lawson5). A replay that froze something the design moves (the
/// exponential integrator's linear part A, a sample time, a step size)
/// errs by O(1) of the part it froze.
const AGREEMENT: f64 = 1e-3;

/// x of one_beam's committed case 4 (c1, c2 and the gains).
fn case4_optimum() -> Vec<f64> {
    let text = std::fs::read_to_string("results/one_beam/result.json").unwrap();
    let r: serde_json::Value = serde_json::from_str(&text).unwrap();
    let case = r["cases"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["id"] == 4)
        .unwrap();
    case["optimiser"]["x"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

#[test]
fn replayed_derivatives_are_the_fresh_slews_for_every_integrator() {
    let mut p = common::one_beam_problem();
    p.simulation.rtol = 1e-10;
    p.simulation.atol = 1e-12;
    if let Some(d) = p.design.as_mut() {
        d.time_maxima = TimeMaxima::Ks { rho: 100.0 };
    }
    let x0 = case4_optimum();
    let study_of = |method: Method| {
        let mut s = Study::new(&p).unwrap();
        s.set_integrator(method);
        s
    };
    // The reference: fresh DOP853 slews either side.
    let reference_study = study_of(Method::Dop853);
    let reference = SlewDesign::new(&reference_study, GearVariables::Hyperbolic, 1.0).unwrap();
    assert_eq!(reference.num_vars(), x0.len());
    let base = reference.evaluate(&x0).unwrap();
    // The rows an optimum's KKT test weighs: within 0.05 of active.
    let rows: Vec<usize> = (0..base.g.len()).filter(|&i| base.g[i] > -0.05).collect();
    assert!(!rows.is_empty(), "no near-active row");
    let at = |j: usize, h: f64| {
        let mut x = x0.clone();
        x[j] += h;
        x
    };
    let column = |p: &Evaluation, m: &Evaluation, h: f64| {
        let mut c = vec![(p.f - m.f) / (2.0 * h)];
        c.extend(rows.iter().map(|&i| (p.g[i] - m.g[i]) / (2.0 * h)));
        c
    };
    let fresh: Vec<Vec<f64>> = (0..x0.len())
        .map(|j| {
            let hf = 1e-4;
            let (fp, fm) = (
                reference.evaluate(&at(j, hf)).unwrap(),
                reference.evaluate(&at(j, -hf)).unwrap(),
            );
            column(&fp, &fm, hf)
        })
        .collect();
    for method in [Method::Dopri5, Method::Dop853, Method::Lawson5] {
        let study = study_of(method);
        let dp = SlewDesign::new(&study, GearVariables::Hyperbolic, 1.0).unwrap();
        let ctx = dp.derivative_context(&x0).unwrap();
        let replay: Vec<Vec<f64>> = (0..x0.len())
            .map(|j| {
                let h = 1e-6;
                let (rp, rm) = (
                    dp.evaluate_near(&ctx, &at(j, h)).unwrap(),
                    dp.evaluate_near(&ctx, &at(j, -h)).unwrap(),
                );
                column(&rp, &rm, h)
            })
            .collect();
        // Each function's gradient is compared in its own scale: its
        // largest component (the variables' effects span decades).
        for k in 0..=rows.len() {
            let scale = fresh.iter().map(|c| c[k].abs()).fold(0.0, f64::max);
            assert!(scale > 0.0, "function {k} has a zero gradient");
            for j in 0..x0.len() {
                let (r, f) = (replay[j][k], fresh[j][k]);
                let what = if k == 0 {
                    "f".to_string()
                } else {
                    format!("row {}", rows[k - 1])
                };
                assert!(
                    (r - f).abs() <= AGREEMENT * scale,
                    "{method:?}: d/dx{j} of {what}: replay {r:e}, reference {f:e} (scale {scale:e})"
                );
            }
        }
    }
}

/// The optimiser's slews sample the motion signals only for an objective
/// that weighs one of their peaks: with `peak_current` in the objective
/// the scoring evaluation is the full one to the bit (not NaN), and with
/// `tip_ise` alone it gives the same f and g as the full one.
#[test]
fn scoring_slews_sample_what_the_objective_weighs() {
    use slewgear::design::problem::Record;
    use slewgear::problem::Metric;
    let x0 = case4_optimum();
    for weights in [
        vec![(Metric::TipIse, 1.0)],
        vec![(Metric::TipIse, 1.0), (Metric::PeakCurrent, 1e-4)],
    ] {
        let mut p = common::one_beam_problem();
        if let Some(d) = p.design.as_mut() {
            d.objective = weights.iter().copied().collect();
        }
        let study = Study::new(&p).unwrap();
        let dp = SlewDesign::new(&study, GearVariables::Hyperbolic, 1.0).unwrap();
        let (plant, g) = dp.point(&x0);
        let form = TimeMaxima::Peaks;
        let scoring = dp
            .evaluate_with(&plant, &g, None, form, None, Record::Scoring)
            .unwrap();
        let full = dp
            .evaluate_with(&plant, &g, None, form, None, Record::Metrics)
            .unwrap();
        assert_eq!(scoring.objective.to_bits(), full.objective.to_bits());
        assert_eq!(scoring.rows, full.rows, "{weights:?}");
        let current = scoring.outcome.metrics.joints[0].peak_current;
        let motion = weights.iter().any(|(m, _)| m.needs_motion());
        assert_eq!(current.is_nan(), !motion, "{weights:?}: {current}");
    }
}
