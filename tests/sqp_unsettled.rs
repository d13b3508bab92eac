//! SQP over a derivative context (a frozen discretisation) whose
//! convergence tests pass on each context and fail on the point's own:
//! the run ends `unsettled` when, after three such disagreements in a row
//! without progress in the merit, a fourth point fails the KKT test on
//! its own discretisation; it goes on while they progress, and converges
//! where that last point is a KKT point of its own. The
//! design run's candidate-peak form met this on a 1.2 m, 3 cm beam
//! (w_narrow12): two points, each the other's missed peak, from iteration
//! 100 to the limit of 500, then the KS form from the start.

use slewgear::opt::{
    DerivativeContext, EvalError, Evaluation, NlpProblem, Sqp, SqpSettings, SqpState, Status,
};

/// One variable; a context made at base b replays (x − c(b))² + k(b), and
/// a point's own evaluation is its own context's replay, (x − c(x))² +
/// k(x) (k = 0 but for `Detour`).
/// `Flip`: c(b) = 1 for b < 0 and −1 otherwise, so each context's minimum
/// is where the other context holds (the truth is a V with its kink at
/// 0). `Halving`: c(b) = 1 + (b − 1)/2, so each context's minimum is
/// half-way from its base to 1 (the truth, ¼(x − 1)², has its minimum at
/// 1): every disagreement lands nearer. `Detour`: from x₀ = −2 the
/// contexts' minima are 1, −1, 2, −3 and 3, each point's own value worse
/// than the first's (4, 9, 25, 36, then 10 at x = 3), and x = 3 is a
/// minimum of its own evaluation, (x − 3)² + 10, that only its offset
/// tells from the last context's.
#[derive(Clone, Copy)]
enum Replay {
    Flip,
    Halving,
    Detour,
}

impl Replay {
    fn centre(self, b: f64) -> f64 {
        match self {
            Replay::Flip if b < 0.0 => 1.0,
            Replay::Flip => -1.0,
            Replay::Halving => 1.0 + 0.5 * (b - 1.0),
            Replay::Detour => match b {
                b if b < -2.5 => 3.0,
                b if b < -1.5 => 1.0,
                b if b < -0.5 => 2.0,
                b if b < 0.5 => 0.0,
                b if b < 1.5 => -1.0,
                b if b < 2.5 => -3.0,
                _ => 3.0,
            },
        }
    }
    fn offset(self, b: f64) -> f64 {
        match self {
            Replay::Detour if b >= 2.5 => 10.0,
            _ => 0.0,
        }
    }
    fn value(self, base: f64, x: f64) -> Evaluation {
        Evaluation {
            f: (x - self.centre(base)).powi(2) + self.offset(base),
            g: vec![],
            h: vec![],
        }
    }
}

impl NlpProblem for Replay {
    fn num_vars(&self) -> usize {
        1
    }
    fn num_ineq(&self) -> usize {
        0
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-5.0], vec![5.0])
    }
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        Ok(self.value(x[0], x[0]))
    }
    fn noise(&self) -> Option<f64> {
        Some(1e-14)
    }
    fn derivative_context(&self, x: &[f64]) -> Option<DerivativeContext> {
        Some(Box::new(x[0]))
    }
    fn evaluate_near(&self, ctx: &DerivativeContext, x: &[f64]) -> Result<Evaluation, EvalError> {
        Ok(self.value(*ctx.downcast_ref::<f64>().unwrap(), x[0]))
    }
}

/// A context that reaches everywhere (no step is "far"), so contexts are
/// made only by the convergence test's check of the point's own.
fn sqp() -> Sqp {
    let settings = SqpSettings::builder()
        .context_refresh(100.0)
        .build()
        .unwrap();
    Sqp::new(settings).unwrap()
}

/// Before, the flip went on to the iteration limit (200) switching
/// contexts; now it ends `unsettled` after the first disagreement, three
/// that did not improve on it and a fourth whose point fails the KKT test
/// on its own discretisation, reporting the point's own values and
/// residual (there ∇f = ±4 in the unscaled units: far above any
/// tolerance, where the context's passing test measured below 1e-7).
#[test]
fn a_cycle_between_discretisations_ends_unsettled() {
    for x0 in [-2.0, -0.5, 0.3, 2.5] {
        let r = sqp().minimize(&Replay::Flip, &[x0], &mut []);
        assert_eq!(r.status, Status::Unsettled, "from {x0}: {r:?}");
        // Five contexts' runs of a few iterations each.
        assert!(r.iterations <= 50, "from {x0}: {} iterations", r.iterations);
        // The values are the point's own (its own context's), not a replay.
        // (To round-off: the solver divides f by its scale and back.)
        let own = Replay::Flip.value(r.x[0], r.x[0]).f;
        assert!((r.f - own).abs() <= 1e-14 * own, "from {x0}: {r:?}");
        assert!(r.kkt_residual > 1e-2, "from {x0}: KKT {}", r.kkt_residual);
        assert!(!r.status.is_converged());
    }
}

/// Four futile disagreements do not end a run at a point that is a KKT
/// point of its own discretisation: the detour's fifth point, x = 3,
/// converges (a first version ended it `unsettled` without testing it).
#[test]
fn a_kkt_point_of_its_own_converges_after_futile_disagreements() {
    let sqp = sqp();
    let mut last = String::new();
    let state = sqp.start(&Replay::Detour, &[-2.0]).unwrap();
    let r = sqp.run(&Replay::Detour, state, &mut [], &mut |s| {
        last = serde_json::to_string(s).unwrap();
        true
    });
    assert_eq!(r.status, Status::Converged, "{r:?}");
    assert!((r.x[0] - 3.0).abs() < 1e-6, "x = {}", r.x[0]);
    // The last checkpoint, before the iteration that ended the run, holds
    // four disagreements, three of them futile; the fifth, at x = 3 (own
    // f = 10 against the context's 0), is the fourth futile one.
    let state: SqpState = serde_json::from_str(&last).unwrap();
    assert_eq!(state.disagreed.len(), 4, "{:?}", state.disagreed);
    assert_eq!(state.futile_checks, 3);
}

/// Disagreements that each improve the merit do not end a run: the
/// halving replay disagrees at least four times on its way (so a limit on
/// disagreements alone would cut it) and converges near the truth's
/// minimum x = 1. How near is set by the agreement test, not the KKT
/// tolerance: the last context agrees with the point's own to 1e-3 in
/// the scaled f (the scale is |∇f(x₀)| = 3 from x₀ = −2), so
/// ¼(x − 1)²/3 ≤ 1e-3, |x − 1| ≤ 0.11.
#[test]
fn disagreements_that_progress_go_on_to_convergence() {
    let sqp = sqp();
    for x0 in [-2.0, -0.5, 3.0] {
        let mut last = String::new();
        let state = sqp.start(&Replay::Halving, &[x0]).unwrap();
        let r = sqp.run(&Replay::Halving, state, &mut [], &mut |s| {
            last = serde_json::to_string(s).unwrap();
            true
        });
        assert_eq!(r.status, Status::Converged, "from {x0}: {r:?}");
        assert!((r.x[0] - 1.0).abs() <= 0.11, "from {x0}: x = {}", r.x[0]);
        let state: SqpState = serde_json::from_str(&last).unwrap();
        assert!(
            state.disagreed.len() >= 4,
            "from {x0}: {} disagreements",
            state.disagreed.len()
        );
    }
}

/// Every checkpoint of a run through disagreements (the points and the
/// count of futile ones) validates and resumes to the same end, bit for
/// bit.
#[test]
fn checkpoints_through_disagreements_resume_bit_for_bit() {
    let sqp = sqp();
    let mut seen = false;
    for p in [Replay::Flip, Replay::Halving, Replay::Detour] {
        let x0 = [-2.0];
        let mut saved = Vec::new();
        let state = sqp.start(&p, &x0).unwrap();
        let full = sqp.run(&p, state, &mut [], &mut |s| {
            saved.push(serde_json::to_string(s).unwrap());
            true
        });
        seen |= saved.iter().any(|j| j.contains("\"futile_checks\""));
        for (k, json) in saved.iter().enumerate() {
            let state: SqpState = serde_json::from_str(json).unwrap();
            if let Err(e) = state.validate(&p) {
                panic!("checkpoint {k} refused: {e}");
            }
            let resumed = sqp.run(&p, state, &mut [], &mut |_| true);
            assert_eq!(resumed.status, full.status, "checkpoint {k}");
            assert_eq!(resumed.iterations, full.iterations, "checkpoint {k}");
            assert_eq!(resumed.evaluations, full.evaluations, "checkpoint {k}");
            assert_eq!(
                resumed.x[0].to_bits(),
                full.x[0].to_bits(),
                "checkpoint {k}"
            );
        }
    }
    assert!(seen, "no checkpoint with a futile disagreement");
}
