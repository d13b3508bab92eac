//! One test per optimiser defect found on held-out problems (issue #9):
//! phase 1 that needed f, central differences without a one-sided
//! fallback, an activity floor that overrode the settings, `stalled` at an
//! infeasible point, and settings that were validated only by hand. The
//! scale-invariance defect is tested on the whole HS suite in
//! `hock_schittkowski.rs`.

mod common;

use common::hs::Hs;
use slewgear::opt::fd::jacobian;
use slewgear::opt::{
    EvalError, Evaluation, FdSettings, Grg, GrgSettings, NlpProblem, SettingsError, Sqp,
    SqpSettings, Status,
};
use std::sync::atomic::AtomicUsize;

/// min x s.t. x ≥ 1, with f undefined (NaN) for x < 0.5 and the constraint
/// defined everywhere: an infeasible start at x = −1 lies where f is NaN.
struct NanBelowHalf;

impl NlpProblem for NanBelowHalf {
    fn num_vars(&self) -> usize {
        1
    }
    fn num_ineq(&self) -> usize {
        1
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-5.0], vec![5.0])
    }
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        Ok(Evaluation {
            f: if x[0] >= 0.5 { x[0] } else { f64::NAN },
            g: vec![1.0 - x[0]],
            h: vec![],
        })
    }
}

#[test]
fn grg_phase_one_does_not_need_the_objective() {
    let r = Grg::new(GrgSettings::default())
        .unwrap()
        .minimize(&NanBelowHalf, &[-1.0], &mut []);
    assert_eq!(r.status, Status::Converged, "{r:?}");
    assert!((r.x[0] - 1.0).abs() < 1e-7, "x = {}", r.x[0]);
}

/// f = x² where x ≤ 1; the evaluation fails beyond.
struct FailsAboveOne;

impl NlpProblem for FailsAboveOne {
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
        if x[0] > 1.0 {
            return Err(EvalError("diverged".into()));
        }
        Ok(Evaluation {
            f: x[0] * x[0],
            g: vec![],
            h: vec![],
        })
    }
}

#[test]
fn central_differences_fall_back_to_one_side() {
    let x = [1.0 - 1e-9];
    let base = FailsAboveOne.evaluate(&x).unwrap();
    let fd = FdSettings {
        central: true,
        relative_step: Some(1e-6),
    };
    let j = jacobian(
        &FailsAboveOne,
        &x,
        &base,
        1e-16,
        &fd,
        &AtomicUsize::new(0),
        None,
        true,
        None,
    )
    .expect("the backward side evaluates");
    // Backward difference of x²: 2x − h, h = 1e-6.
    assert!((j.df[0] - 2.0).abs() < 2e-6, "df = {}", j.df[0]);
}

/// HS013 (no regular KKT point): a run with activity tolerance 1e-9 must
/// not treat a slack of ~1e-8 as active (the old floor made it 1e-7, and the
/// run stopped `converged` there with a projected gradient of exactly 0).
#[test]
fn the_activity_tolerance_is_the_one_set() {
    struct Hs013;
    impl NlpProblem for Hs013 {
        fn num_vars(&self) -> usize {
            2
        }
        fn num_ineq(&self) -> usize {
            1
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![0.0; 2], vec![f64::INFINITY; 2])
        }
        fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
            Ok(Evaluation {
                f: (x[0] - 2.0).powi(2) + x[1] * x[1],
                g: vec![-((1.0 - x[0]).powi(3) - x[1])],
                h: vec![],
            })
        }
    }
    let set = GrgSettings::builder()
        .activity_tolerance(1e-9)
        .build()
        .unwrap();
    let r = Grg::new(set)
        .unwrap()
        .minimize(&Hs013, &[-2.0, -2.0], &mut []);
    let slack = -r.g[0];
    if r.status == Status::Converged && slack > 1e-9 {
        // Converged with the constraint inactive: then the gradient itself
        // must be (nearly) zero, which it is not near x = (1, 0).
        assert!(r.kkt_residual > 0.0 && r.kkt_residual <= 1e-7, "{r:?}");
        panic!("converged with an inactive constraint at a slack of {slack:e}: {r:?}");
    }
}

/// x ≥ 1 and x ≤ 0: no feasible point.
struct Contradiction;

impl NlpProblem for Contradiction {
    fn num_vars(&self) -> usize {
        1
    }
    fn num_ineq(&self) -> usize {
        2
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-5.0], vec![5.0])
    }
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        Ok(Evaluation {
            f: (x[0] - 3.0).powi(2),
            g: vec![1.0 - x[0], x[0]],
            h: vec![],
        })
    }
}

#[test]
fn an_infeasible_end_is_never_called_stalled_or_converged() {
    let sqp = Sqp::new(SqpSettings::default())
        .unwrap()
        .minimize(&Contradiction, &[2.0], &mut []);
    let grg = Grg::new(GrgSettings::default())
        .unwrap()
        .minimize(&Contradiction, &[2.0], &mut []);
    for r in [sqp, grg] {
        assert!(r.max_violation > 0.1, "{r:?}");
        assert!(
            matches!(
                r.status,
                Status::Infeasible | Status::StalledInfeasible | Status::MaxIterations
            ),
            "{:?} at violation {}",
            r.status,
            r.max_violation
        );
    }
}

#[test]
fn settings_are_validated_when_the_solver_is_built() {
    assert_eq!(
        SqpSettings::builder().kkt_tolerance(-1.0).build(),
        Err(SettingsError::NotPositive {
            field: "kkt_tolerance",
            value: -1.0
        })
    );
    assert_eq!(
        GrgSettings::builder().max_iterations(0).build(),
        Err(SettingsError::ZeroLimit {
            field: "max_iterations"
        })
    );
    let bad = SqpSettings {
        armijo: 2.0,
        ..SqpSettings::default()
    };
    assert!(matches!(
        Sqp::new(bad),
        Err(SettingsError::NotBelowOne {
            field: "armijo",
            ..
        })
    ));
    // A box that starts below the floor it never shrinks under: the run's
    // first checkpoint would be refused on resume.
    assert!(matches!(
        SqpSettings::builder().initial_trust(1e-13).build(),
        Err(SettingsError::BelowMinimum {
            field: "initial_trust",
            ..
        })
    ));
    let bad = GrgSettings {
        feasibility_tolerance: f64::NAN,
        ..GrgSettings::default()
    };
    assert!(Grg::new(bad).is_err());
}

/// A state read from a checkpoint is checked against the problem and the
/// solver's invariants, field by field (a checkpoint's checksum guards
/// against edits; this guards a consistent-looking state that is not).
#[test]
fn a_resumed_state_is_range_checked_field_by_field() {
    let sqp = Sqp::new(SqpSettings::default()).unwrap();
    let p = NanBelowHalf;
    let good = sqp.start(&p, &[2.0]).unwrap();
    assert!(good.validate(&p).is_ok());
    type Edit = Box<dyn Fn(&mut slewgear::opt::SqpState)>;
    let cases: Vec<(Edit, &str)> = vec![
        (Box::new(|s| s.trust = -1.0), "trust"),
        (Box::new(|s| s.x = vec![1.0, 2.0]), "x: length 2"),
        (Box::new(|s| s.x = vec![1e300]), "outside its bounds"),
        (Box::new(|s| s.iteration = 1_000_000_000_000), "history has"),
        (Box::new(|s| s.rho = f64::NAN), "rho"),
        (Box::new(|s| s.e.g = vec![f64::INFINITY]), "e.g[0]"),
    ];
    for (edit, expect) in cases {
        let mut s = good.clone();
        edit(&mut s);
        let err = s.validate(&p).unwrap_err();
        assert!(err.contains(expect), "{expect}: {err}");
    }
}

fn hs074_075_f(x: &[f64]) -> f64 {
    3.0 * x[0] + 1e-6 * x[0].powi(3) + 2.0 * x[1] + 2e-6 / 3.0 * x[1].powi(3)
}

fn hs074_075_h(x: &[f64]) -> Vec<f64> {
    vec![
        1000.0 * (-x[2] - 0.25).sin() + 1000.0 * (-x[3] - 0.25).sin() + 894.8 - x[0],
        1000.0 * (x[2] - 0.25).sin() + 1000.0 * (x[2] - x[3] - 0.25).sin() + 894.8 - x[1],
        1000.0 * (x[3] - 0.25).sin() + 1000.0 * (x[3] - x[2] - 0.25).sin() + 1294.8,
    ]
}

/// HS074 (a = 0.55) and HS075 (a = 0.48), held out of the suite in
/// `hock_schittkowski.rs`: the objective's scale makes the cost of moving
/// x1 equal the starting penalty ρ = 1, so the QP stood still far from
/// feasible.
fn hs074_075(name: &'static str, a: f64, fstar: f64) -> Hs {
    Hs {
        name,
        n: 4,
        f: hs074_075_f,
        g: if a == 0.55 {
            |x| vec![x[2] - x[3] - 0.55, x[3] - x[2] - 0.55]
        } else {
            |x| vec![x[2] - x[3] - 0.48, x[3] - x[2] - 0.48]
        },
        mg: 2,
        h: hs074_075_h,
        mh: 3,
        lo: vec![0.0, 0.0, -a, -a],
        hi: vec![1200.0, 1200.0, a, a],
        x0: vec![0.0; 4],
        fstar,
    }
}

fn hs080() -> Hs {
    Hs {
        name: "HS080",
        n: 5,
        f: |x| (x[0] * x[1] * x[2] * x[3] * x[4]).exp(),
        g: |_| vec![],
        mg: 0,
        h: |x| {
            vec![
                x.iter().map(|v| v * v).sum::<f64>() - 10.0,
                x[1] * x[2] - 5.0 * x[3] * x[4],
                x[0].powi(3) + x[1].powi(3) + 1.0,
            ]
        },
        mh: 3,
        lo: vec![-2.3, -2.3, -3.2, -3.2, -3.2],
        hi: vec![2.3, 2.3, 3.2, 3.2, 3.2],
        x0: vec![-2.0, 2.0, 2.0, -1.0, -1.0],
        fstar: 0.0539498478,
    }
}

/// SQP ended HS074 `stalled_infeasible` and HS075 and HS080 `infeasible`
/// ("a local minimum of the violation") at points where the violation
/// could still fall (HS075's h1 = 283.9 − x1 is met by moving x1 alone):
/// ρ had stayed at 1 because a probe with a larger ρ could not meet the
/// linearised constraints inside the trust box either. Now an infeasible
/// end first asks a QP with ρ at its maximum whether the violation can fall,
/// and raises ρ when it can. Each reaches its published optimum (1e-6
/// relative: the data's own precision) feasible to 1e-6; no run may claim
/// `infeasible`.
#[test]
fn sqp_raises_the_penalty_instead_of_claiming_infeasibility() {
    let sqp = Sqp::new(SqpSettings::default()).unwrap();
    for p in [
        hs074_075("HS074", 0.55, 5126.4981),
        hs074_075("HS075", 0.48, 5174.4129),
        hs080(),
    ] {
        let (name, fstar) = (p.name, p.fstar);
        let r = sqp.minimize(&p, &p.x0, &mut []);
        assert_ne!(r.status, Status::Infeasible, "{name}: {r:?}");
        assert!(
            r.max_violation <= 1e-6,
            "{name}: violation {}",
            r.max_violation
        );
        assert!(
            ((r.f - fstar) / fstar).abs() < 1e-6,
            "{name}: f = {} against {fstar} ({:?})",
            r.f,
            r.status
        );
    }
}

/// The extended Rosenbrock function in n variables with valley walls of
/// steepness a (Σ a(xᵢ₊₁ − xᵢ²)² + (1 − xᵢ)², its minimum 0 at x = 1),
/// declaring a noise level (1e-10, a design run's slews: forward steps of
/// 1e-5) and its own scale. With a = 100, f″ ≈ 800 at the minimum makes
/// the forward differences' error ~4e-3, far above the KKT tolerance.
struct Rosenbrock {
    n: usize,
    a: f64,
    noise: f64,
}

impl Rosenbrock {
    fn standard(n: usize) -> Self {
        Rosenbrock {
            n,
            a: 100.0,
            noise: 1e-10,
        }
    }

    fn gradient(&self, x: &[f64]) -> Vec<f64> {
        let mut g = vec![0.0; self.n];
        for i in 0..self.n - 1 {
            let t = x[i + 1] - x[i] * x[i];
            g[i] += -4.0 * self.a * t * x[i] - 2.0 * (1.0 - x[i]);
            g[i + 1] += 2.0 * self.a * t;
        }
        g
    }
}

impl NlpProblem for Rosenbrock {
    fn num_vars(&self) -> usize {
        self.n
    }
    fn num_ineq(&self) -> usize {
        0
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-5.0; self.n], vec![5.0; self.n])
    }
    fn noise(&self) -> Option<f64> {
        Some(self.noise)
    }
    fn objective_scale(&self) -> Option<f64> {
        Some(1.0)
    }
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        let f = x
            .windows(2)
            .map(|w| self.a * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
            .sum();
        Ok(Evaluation {
            f,
            g: vec![],
            h: vec![],
        })
    }
}

/// `converged` on forward differences too coarse for the KKT test: the
/// standard Rosenbrock function (noise 1e-10) ended `converged` at
/// |∇f|∞ = 4.0e-3, and with walls 100× steeper and noise 1e-8 at f = 0.40,
/// |∇f|∞ = 1.0 — the differences' own error, ½h·f″. The claim is now tested
/// again on central differences at the same step h = √ε when B says the
/// forward ones are too coarse, so a `converged` run's true gradient is
/// within the tolerance plus the central differences' error h²|f‴|/6,
/// |f‴| ≈ 24a near x = 1; allowed twice that, 2(1e-5 + 4h²a) (measured
/// 5.8e-6 and 4.0e-4 against 2.0e-5 and 8.2e-4).
#[test]
fn converged_is_not_claimed_on_differences_too_coarse_for_the_test() {
    let settings = SqpSettings::builder()
        .kkt_tolerance(1e-5)
        .max_iterations(500)
        .build()
        .unwrap();
    for p in [
        Rosenbrock::standard(2),
        Rosenbrock {
            n: 2,
            a: 1e4,
            noise: 1e-8,
        },
    ] {
        let r = Sqp::new(settings.clone())
            .unwrap()
            .minimize(&p, &[-1.2, 1.0], &mut []);
        if r.status == Status::Converged {
            let h2 = p.noise;
            let worst = p
                .gradient(&r.x)
                .iter()
                .fold(0.0, |w: f64, g| w.max(g.abs()));
            assert!(
                worst <= 2.0 * (1e-5 + 4.0 * h2 * p.a),
                "a = {}: converged at |∇f| = {worst:e} (f = {:e})",
                p.a,
                r.f
            );
        } else {
            assert!(
                matches!(r.status, Status::Stalled | Status::MaxIterations),
                "a = {}: {:?}",
                p.a,
                r.status
            );
        }
    }
}

/// A crawl steered by forward-difference error: accepted steps that gain
/// nothing, which only reset B, so the run crawled to `max_iterations`
/// with f stuck at 2e-5 (n = 8, 10, 16; 500 iterations). Central
/// differences are now the crawl's first remedy. At their textbook step
/// ε^⅓ = 4.6e-4 their own error h²f‴/6 left f ≈ 5e-9 and |∇f| ≈ 9e-5
/// (n = 10 `converged` there, n = 8 and 16 `stalled`); at the forward
/// step √ε, as now, each run converges to a true KKT point: |∇f|∞ ≤ 6.1e-6
/// measured, twice the tolerance allowed (the truncation at h = 1e-5 is
/// 4e-8, and the function has no noise).
#[test]
fn a_crawl_on_forward_differences_switches_to_central() {
    let settings = SqpSettings::builder()
        .kkt_tolerance(1e-5)
        .max_iterations(500)
        .build()
        .unwrap();
    for n in [8, 10, 16] {
        let x0: Vec<f64> = (0..n)
            .map(|i| if i % 2 == 0 { -1.2 } else { 1.0 })
            .collect();
        let r =
            Sqp::new(settings.clone())
                .unwrap()
                .minimize(&Rosenbrock::standard(n), &x0, &mut []);
        assert_eq!(r.status, Status::Converged, "n = {n}: {r:?}");
        let worst = Rosenbrock::standard(n)
            .gradient(&r.x)
            .iter()
            .fold(0.0, |w: f64, g| w.max(g.abs()));
        assert!(worst <= 2e-5, "n = {n}: |∇f| = {worst:e} (f = {:e})", r.f);
    }
}

#[test]
fn grg_follows_curved_active_constraints_without_zigzag() {
    // HS034: min −x₁ s.t. x₂ ≥ exp(x₁), x₃ ≥ exp(x₂), x₃ ≤ 10. Once both
    // rows are active their slacks sit at zero with a reduced gradient of
    // exactly 0; left free in the direction QP, round-off lifted them off
    // zero, the next basis made them basic and the step after was cut
    // where they returned to zero, ever shorter: 200 iterations at
    // f = −0.21 (f* = −ln ln 10 = −0.834). Held there, the run follows the
    // curve by restoration.
    let p = common::hs_more::held_out()
        .into_iter()
        .find(|p| p.name == "HS034")
        .unwrap();
    let r = Grg::new(GrgSettings::default())
        .unwrap()
        .minimize(&p, &p.x0, &mut []);
    assert_eq!(r.status, Status::Converged, "{r:?}");
    assert!((r.f - p.fstar).abs() < 1e-6 * p.fstar.abs(), "f = {}", r.f);
    // 28 here; a zigzag needs hundreds.
    assert!(r.iterations <= 60, "{} iterations", r.iterations);
}

/// A derivative context whose replay lies beyond its reach: within
/// half a unit of the base it is the function, farther it reports
/// f = −1000 (as a frozen discretisation far from its base reads peaks
/// that are not there). The function, f = 0.01·x + 1000·max(0, −x − 0.5)³,
/// rises steeply beyond x = −0.5 from the start x = 0.
struct LyingReplay;

impl LyingReplay {
    fn truth(x: f64) -> f64 {
        0.01 * x + 1000.0 * (-x - 0.5).max(0.0).powi(3)
    }
}

impl NlpProblem for LyingReplay {
    fn num_vars(&self) -> usize {
        1
    }
    fn num_ineq(&self) -> usize {
        0
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-10.0], vec![10.0])
    }
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        Ok(Evaluation {
            f: Self::truth(x[0]),
            g: vec![],
            h: vec![],
        })
    }
    fn noise(&self) -> Option<f64> {
        Some(1e-15)
    }
    fn derivative_context(&self, x: &[f64]) -> Option<slewgear::opt::DerivativeContext> {
        Some(Box::new(x[0]))
    }
    fn evaluate_near(
        &self,
        ctx: &slewgear::opt::DerivativeContext,
        x: &[f64],
    ) -> Result<Evaluation, EvalError> {
        let base = *ctx.downcast_ref::<f64>().unwrap();
        let f = if (x[0] - base).abs() <= 0.5 * base.abs().max(1.0) {
            Self::truth(x[0])
        } else {
            -1000.0
        };
        Ok(Evaluation {
            f,
            g: vec![],
            h: vec![],
        })
    }
}

/// A step accepted on a replay beyond the context's reach whose own
/// evaluation then raised the merit a hundredfold stood: SQP went on from
/// x = −1 (f = 125, from f = 0 at the start). Such a step is now
/// rejected, the box shrinks to within reach, and no accepted iterate is
/// above the start by more than max(1, |f₀|) in the scaled objective
/// (0.01 here: the scale is |∇f(x₀)| = 0.01); the run converges to the
/// minimum x* = −0.5 − √(0.01/3000).
#[test]
fn a_far_step_that_its_own_evaluation_refutes_is_rejected() {
    let settings = SqpSettings::builder()
        .initial_trust(1.0)
        .context_refresh(0.5)
        .kkt_tolerance(1e-6)
        .build()
        .unwrap();
    let r = Sqp::new(settings)
        .unwrap()
        .minimize(&LyingReplay, &[0.0], &mut []);
    let worst = r.history.iter().fold(f64::NEG_INFINITY, |w, h| w.max(h.f));
    assert!(worst <= 0.01, "an accepted iterate at f = {worst}: {r:?}");
    assert_eq!(r.status, Status::Converged, "{r:?}");
    let xstar = -0.5 - (0.01f64 / 3000.0).sqrt();
    assert!(
        (r.x[0] - xstar).abs() < 1e-4,
        "x = {} (x* = {xstar})",
        r.x[0]
    );
}

/// A mild Rosenbrock valley in (x, w) beside a variable y ≥ 0 its bound
/// holds until x passes 0.5 and a z ≥ 0 held all through; optimum
/// x = w = 1, y = 0.5, z = 0. Differences step 1e-6 (noise 1e-12).
struct ValleyBesideBounds;

impl NlpProblem for ValleyBesideBounds {
    fn num_vars(&self) -> usize {
        4
    }
    fn num_ineq(&self) -> usize {
        0
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-5.0, -5.0, 0.0, 0.0], vec![5.0, 5.0, 5.0, 5.0])
    }
    fn noise(&self) -> Option<f64> {
        Some(1e-12)
    }
    fn evaluate(&self, v: &[f64]) -> Result<Evaluation, EvalError> {
        let (x, w, y, z) = (v[0], v[1], v[2], v[3]);
        Ok(Evaluation {
            f: 10.0 * (w - x * x).powi(2) + (1.0 - x).powi(2) + (y - x + 0.5).powi(2) + 2.0 * z,
            g: vec![],
            h: vec![],
        })
    }
}

/// At the default KKT tolerance (1e-7) the forward differences' error
/// (½h·f″ ≈ 1.4e-6) holds the test off near the valley's end; rejected
/// steps shrink the box to ~1e-11, central differences come on, then a
/// fresh B — which was never tried: the run ended `stalled` at once with
/// a round-off step (5 of these 40 starts, KKT 1e-7 to 4e-6; 7 once
/// bound-held columns were kept). A remedy now reopens the box and is
/// tried.
#[test]
fn a_remedy_is_tried_from_a_reopened_box() {
    let sqp = Sqp::new(SqpSettings::default()).unwrap();
    for k in 0..40 {
        let x0 = [
            -2.0 + 4.0 * ((k * 37 % 40) as f64) / 40.0,
            -1.0 + 3.0 * ((k * 11 % 40) as f64) / 40.0,
            0.0,
            0.0,
        ];
        let r = sqp.minimize(&ValleyBesideBounds, &x0, &mut []);
        assert_eq!(r.status, Status::Converged, "from {x0:?}: {r:?}");
        // KKT 1e-7 on f/s (s = max(|f(x₀)|, ‖∇f(x₀)‖∞), up to 411): a
        // gradient of 4e-5 against the Hessian's smallest eigenvalue at
        // the optimum, 0.32, is up to 1.3e-4 in x.
        for (got, want) in r.x.iter().zip([1.0, 1.0, 0.5, 0.0]) {
            assert!((got - want).abs() < 5e-4, "from {x0:?}: x = {:?}", r.x);
        }
    }
}

/// HS084's data (Hock & Schittkowski 1981): f and its three two-sided rows
/// are bilinear in x₁ and x₂…x₅ with coefficients up to 9e6.
const A084: [f64; 21] = [
    -24345.0,
    -8720288.849,
    150512.5253,
    -156.6950325,
    476470.3222,
    729482.8271,
    -145421.402,
    2931.1506,
    -40.427932,
    5106.192,
    15711.36,
    -155011.1084,
    4360.53352,
    12.9492344,
    10236.884,
    13176.786,
    -326669.5104,
    7390.68412,
    -27.8986976,
    16643.076,
    30988.146,
];

fn hs084_row(x: &[f64], k: usize) -> f64 {
    A084[k] * x[0]
        + x[0] * (A084[k + 1] * x[1] + A084[k + 2] * x[2] + A084[k + 3] * x[3] + A084[k + 4] * x[4])
}

fn hs084() -> Hs {
    Hs {
        name: "HS084",
        n: 5,
        f: |x| {
            -A084[0]
                - x[0]
                    * (A084[1] + A084[2] * x[1] + A084[3] * x[2] + A084[4] * x[3] + A084[5] * x[4])
        },
        g: |x| {
            let (a, b, c) = (hs084_row(x, 6), hs084_row(x, 11), hs084_row(x, 16));
            vec![-a, a - 294000.0, -b, b - 294000.0, -c, c - 277200.0]
        },
        mg: 6,
        h: common::hs::none,
        mh: 0,
        lo: vec![0.0, 1.2, 20.0, 9.0, 6.5],
        hi: vec![1000.0, 2.4, 60.0, 9.3, 7.0],
        x0: vec![2.52, 2.0, 37.5, 9.25, 6.8],
        fstar: -5280335.133,
    }
}

/// A direction QP that Clarabel reports solved can still be answered
/// worse than a point known to be feasible (d = 0 with the elastic
/// variables at the violations): on HS084 (held out of every suite; rows
/// with gradients of 1e5 and slacks of 3e5) its objective came out
/// +7.5e-7 against 0, with duals on bounds that were not active, so the
/// predicted reduction was negative, no trial was made, and SQP ended
/// `stalled` after four iterations at f = −5.2422e6, 0.7 % above the
/// optimum, whose KKT test it fails. Such a QP is now solved again in
/// scaled variables. HS084 reaches its published optimum to 1e-7
/// (relative; the data's digits), as a KKT point.
#[test]
fn a_direction_qp_worse_than_standing_still_is_solved_again() {
    let p = hs084();
    let r = Sqp::new(SqpSettings::default())
        .unwrap()
        .minimize(&p, &p.x0, &mut []);
    assert_eq!(r.status, Status::Converged, "{r:?}");
    assert!(
        ((r.f - p.fstar) / p.fstar).abs() < 1e-7,
        "f = {} against {}",
        r.f,
        p.fstar
    );
    common::hs::is_kkt_point(&p, &r).unwrap();
}
