//! One test per optimiser defect found on held-out problems (issue #9):
//! phase 1 that needed f, central differences without a one-sided
//! fallback, an activity floor that overrode the settings, `stalled` at an
//! infeasible point, and settings that were validated only by hand. The
//! scale-invariance defect is tested on the whole HS suite in
//! `hock_schittkowski.rs`.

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
