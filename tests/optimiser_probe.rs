//! Problems a second held-out probe (session 25: the Moré–Garbow–Hillstrom
//! set from x₀ and 10·x₀, bound-constrained variants and degenerate rows,
//! 220 runs with an independent KKT check) found a solver wrong on.

use slewgear::opt::{
    EvalError, Evaluation, Grg, GrgSettings, NlpProblem, Sqp, SqpSettings, Status,
};

/// A problem from a function: `n` free variables, `mg` rows g ≤ 0, `mh`
/// rows h = 0.
struct Free {
    n: usize,
    mg: usize,
    mh: usize,
    eval: fn(&[f64]) -> Evaluation,
}

impl NlpProblem for Free {
    fn num_vars(&self) -> usize {
        self.n
    }
    fn num_ineq(&self) -> usize {
        self.mg
    }
    fn num_eq(&self) -> usize {
        self.mh
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![f64::NEG_INFINITY; self.n], vec![f64::INFINITY; self.n])
    }
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        Ok((self.eval)(x))
    }
}

/// min x + y on the circle written as (x² + y² − 1)² = 0: the row's
/// gradient vanishes on the circle, so GRG's restoration cannot remove
/// the last of its residual. From (−0.7, −0.7) GRG reported `converged`
/// with a violation of 3.9e-7, 39× its feasibility tolerance of 1e-8:
/// its phase 2 ended on the KKT test alone.
#[test]
fn converged_is_never_claimed_at_an_infeasible_point() {
    let squared_circle = Free {
        n: 2,
        mg: 0,
        mh: 1,
        eval: |x| {
            let q = x[0] * x[0] + x[1] * x[1] - 1.0;
            Evaluation {
                f: x[0] + x[1],
                g: vec![],
                h: vec![q * q],
            }
        },
    };
    let grg = Grg::new(GrgSettings::default()).unwrap();
    let sqp = Sqp::new(SqpSettings::default()).unwrap();
    for x0 in [[-0.7, -0.7], [-0.5, -0.9], [0.6, -0.9], [-1.2, 0.1]] {
        for (name, r) in [
            ("grg", grg.minimize(&squared_circle, &x0, &mut [])),
            ("sqp", sqp.minimize(&squared_circle, &x0, &mut [])),
        ] {
            if r.status == Status::Converged {
                assert!(r.max_violation <= 1e-8, "{name} from {x0:?}: {r:?}");
            }
        }
    }
    // The probe's run itself: GRG ends there short of feasibility, and
    // says so.
    let r = grg.minimize(&squared_circle, &[-0.7, -0.7], &mut []);
    assert!(r.max_violation > 1e-8, "{r:?}");
    assert_eq!(r.status, Status::StalledInfeasible);
}

/// Osborne's data (Moré, Garbow & Hillstrom 1981, problem 17).
const Y_OSBORNE1: [f64; 33] = [
    0.844, 0.908, 0.932, 0.936, 0.925, 0.908, 0.881, 0.850, 0.818, 0.784, 0.751, 0.718, 0.685,
    0.658, 0.628, 0.603, 0.580, 0.558, 0.538, 0.522, 0.506, 0.490, 0.478, 0.467, 0.457, 0.448,
    0.438, 0.431, 0.424, 0.420, 0.414, 0.411, 0.406,
];

fn osborne1(x: &[f64]) -> Evaluation {
    let f = (0..33)
        .map(|i| {
            let t = 10.0 * i as f64;
            let r = Y_OSBORNE1[i] - (x[0] + x[1] * (-t * x[3]).exp() + x[2] * (-t * x[4]).exp());
            r * r
        })
        .sum();
    Evaluation {
        f,
        g: vec![],
        h: vec![],
    }
}

/// Osborne 1 from its standard start: f* = 5.46489e-5 (MGH). GRG was
/// `converged` at f = 7.73e-5, 41 % above: its forward differences' error
/// on x₄ = 0.0116 (½h·∂²f/∂x₄² = 0.034) cancelled ∂f/∂x₄ = −0.037, and
/// unlike SQP it never checked that error before ending. Both solvers
/// must now end within 1 % of f* or not claim convergence (SQP ends 0.4 %
/// above: 2e-7, which is 5e-10 of the start's scale s = 410, as far as a
/// KKT test relative to the start's f reaches on this flat valley).
#[test]
fn a_kkt_test_on_too_coarse_differences_is_made_again() {
    let p = Free {
        n: 5,
        mg: 0,
        mh: 0,
        eval: osborne1,
    };
    let fstar = 5.46489e-5;
    // The published optimum holds the published f* (a check of the data).
    let xs = [0.3754100, 1.9358459, -1.4646874, 0.0128675, 0.0221227];
    assert!(
        (osborne1(&xs).f - fstar).abs() < 1e-4 * fstar,
        "{:e}",
        osborne1(&xs).f
    );
    let x0 = [0.5, 1.5, -1.0, 0.01, 0.02];
    let grg = Grg::new(GrgSettings::default()).unwrap();
    let sqp = Sqp::new(SqpSettings::default()).unwrap();
    for (name, r) in [
        ("grg", grg.minimize(&p, &x0, &mut [])),
        ("sqp", sqp.minimize(&p, &x0, &mut [])),
    ] {
        if r.status == Status::Converged {
            assert!((r.f - fstar).abs() <= 1e-2 * fstar, "{name}: f = {:e}", r.f);
        }
    }
    assert_eq!(grg.minimize(&p, &x0, &mut []).status, Status::Converged);
}

/// min x + y on the unit circle written twice, h₂ = h₁(1 + x²): the rows
/// are dependent at every feasible point. From (10, 5) SQP was
/// `converged` at (0.866, −0.499), not stationary on the circle (f 0.37
/// against f* = −√2), with λ = (3.0e9, −1.7e9): the residual was the
/// differences' error times multipliers that cancel to 9 digits. A
/// passed KKT test whose rows' terms exceed 1e6 × |∇f| is now not taken.
#[test]
fn multipliers_that_cancel_each_other_are_not_a_kkt_point() {
    let p = Free {
        n: 2,
        mg: 0,
        mh: 2,
        eval: |x| {
            let q = x[0] * x[0] + x[1] * x[1] - 1.0;
            Evaluation {
                f: x[0] + x[1],
                g: vec![],
                h: vec![q, q * (1.0 + x[0] * x[0])],
            }
        },
    };
    let sqp = Sqp::new(SqpSettings::default()).unwrap();
    let grg = Grg::new(GrgSettings::default()).unwrap();
    // The probe's run: not `converged` any more (it ends out of
    // iterations, the multipliers still growing).
    let r = sqp.minimize(&p, &[10.0, 5.0], &mut []);
    assert_ne!(r.status, Status::Converged, "f = {}", r.f);
    for x0 in [[10.0, 5.0], [1.0, 0.5], [-3.0, 2.0]] {
        for (name, r) in [
            ("sqp", sqp.minimize(&p, &x0, &mut [])),
            ("grg", grg.minimize(&p, &x0, &mut [])),
        ] {
            if r.status == Status::Converged {
                assert!(
                    (r.f + 2f64.sqrt()).abs() < 1e-6,
                    "{name} from {x0:?}: converged at f = {} x = {:?}",
                    r.f,
                    r.x
                );
            }
        }
    }
}

/// min |x − (1, 2, 3)|² on xyz ≥ 6, Σx = 6: the unconstrained minimum
/// lies on both rows, so their multipliers are 0 and the inequality's is
/// only the differences' noise. GRG reported λ = −6.7e-9 and −1.7e-8
/// (from the two starts), which `OptResult::check_claims` refuses as a
/// negative inequality multiplier: its own result failed its own check.
#[test]
fn a_degenerate_active_row_reports_no_negative_multiplier() {
    let target = Free {
        n: 3,
        mg: 1,
        mh: 1,
        eval: |x| {
            let d = [x[0] - 1.0, x[1] - 2.0, x[2] - 3.0];
            Evaluation {
                f: d.iter().map(|v| v * v).sum(),
                g: vec![6.0 - x[0] * x[1] * x[2]],
                h: vec![x[0] + x[1] + x[2] - 6.0],
            }
        },
    };
    let set = GrgSettings::default();
    let grg = Grg::new(set.clone()).unwrap();
    for x0 in [[0.0, 0.0, 0.0], [3.0, 3.0, 3.0]] {
        let r = grg.minimize(&target, &x0, &mut []);
        assert_eq!(r.status, Status::Converged, "{x0:?}");
        let growth = slewgear::opt::scaled::kkt_growth(true, r.f / r.objective_scale);
        assert_eq!(
            r.check_claims(set.kkt_tolerance * growth, set.feasibility_tolerance),
            Ok(()),
            "{x0:?}: λ_g = {:?}",
            r.lambda_g
        );
    }
}

/// Rosenbrock's function on the line x + y = 2, which touches the disk
/// x² + y² ≤ 2 at (1, 1), its minimum: ∇f = 0 there, the two rows'
/// gradients are parallel, and the direction QP's multipliers (103,
/// −206) cancel each other. A KKT test on them alone is not taken (the
/// circle-twice test above); the least-norm multipliers of the rows taken
/// as dependent, λ ≈ 0, pass it, so SQP still ends `converged` at (1, 1).
#[test]
fn a_kkt_point_with_dependent_rows_is_still_converged() {
    let tangent = Free {
        n: 2,
        mg: 1,
        mh: 1,
        eval: |x| {
            let (a, b) = (10.0 * (x[1] - x[0] * x[0]), 1.0 - x[0]);
            Evaluation {
                f: a * a + b * b,
                g: vec![x[0] * x[0] + x[1] * x[1] - 2.0],
                h: vec![x[0] + x[1] - 2.0],
            }
        },
    };
    let r = Sqp::new(SqpSettings::default())
        .unwrap()
        .minimize(&tangent, &[-1.2, 1.0], &mut []);
    assert_eq!(r.status, Status::Converged, "{r:?}");
    assert!(
        (r.x[0] - 1.0).abs() < 1e-6 && (r.x[1] - 1.0).abs() < 1e-6,
        "{:?}",
        r.x
    );
}
