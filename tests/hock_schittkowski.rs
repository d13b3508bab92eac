//! The SQP and GRG optimisers on problems of the Hock–Schittkowski
//! collection, with their published starting points and optima,
//! finite-difference gradients: the development set below, a held-out set
//! (`common::hs_more`), a third set added later still
//! (`common::hs_third`), a fourth from a probe (`common::hs_fourth`) and a fifth
//! from another (`common::hs_fifth`). Tolerance: f to 1e-6 relative (absolute where
//! f* = 0) and violation ≤ 1e-6 on every regular problem.

mod common;

use slewgear::opt::{
    EvalError, Evaluation, Grg, GrgSettings, NlpProblem, OptResult, Sqp, SqpSettings, Status,
};

use common::hs::{is_honest, is_kkt_point, max_violation_of, none, Hs, Modified, INF};
use common::hs_fifth::{fifth, F_AT_START};
use common::hs_fourth::fourth;
use common::hs_more::{held_out, LOCAL_SOLUTIONS};
use common::hs_third::{third, DOCUMENTED_OTHER};

pub fn problems() -> Vec<Hs> {
    vec![
        Hs {
            name: "HS001",
            n: 2,
            f: |x| 100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2),
            g: none,
            mg: 0,
            h: none,
            mh: 0,
            lo: vec![-INF, -1.5],
            hi: vec![INF, INF],
            x0: vec![-2.0, 1.0],
            fstar: 0.0,
        },
        Hs {
            name: "HS006",
            n: 2,
            f: |x| (1.0 - x[0]).powi(2),
            g: none,
            mg: 0,
            h: |x| vec![10.0 * (x[1] - x[0] * x[0])],
            mh: 1,
            lo: vec![-INF; 2],
            hi: vec![INF; 2],
            x0: vec![-1.2, 1.0],
            fstar: 0.0,
        },
        Hs {
            name: "HS007",
            n: 2,
            f: |x| (1.0 + x[0] * x[0]).ln() - x[1],
            g: none,
            mg: 0,
            h: |x| vec![(1.0 + x[0] * x[0]).powi(2) + x[1] * x[1] - 4.0],
            mh: 1,
            lo: vec![-INF; 2],
            hi: vec![INF; 2],
            x0: vec![2.0, 2.0],
            fstar: -3f64.sqrt(),
        },
        Hs {
            name: "HS010",
            n: 2,
            f: |x| x[0] - x[1],
            g: |x| vec![-(-3.0 * x[0] * x[0] + 2.0 * x[0] * x[1] - x[1] * x[1] + 1.0)],
            mg: 1,
            h: none,
            mh: 0,
            lo: vec![-INF; 2],
            hi: vec![INF; 2],
            x0: vec![-10.0, 10.0],
            fstar: -1.0,
        },
        Hs {
            name: "HS011",
            n: 2,
            f: |x| (x[0] - 5.0).powi(2) + x[1] * x[1] - 25.0,
            g: |x| vec![-(-x[0] * x[0] + x[1])],
            mg: 1,
            h: none,
            mh: 0,
            lo: vec![-INF; 2],
            hi: vec![INF; 2],
            x0: vec![4.9, 0.1],
            fstar: -8.498464223,
        },
        Hs {
            name: "HS012",
            n: 2,
            f: |x| 0.5 * x[0] * x[0] + x[1] * x[1] - x[0] * x[1] - 7.0 * x[0] - 7.0 * x[1],
            g: |x| vec![-(25.0 - 4.0 * x[0] * x[0] - x[1] * x[1])],
            mg: 1,
            h: none,
            mh: 0,
            lo: vec![-INF; 2],
            hi: vec![INF; 2],
            x0: vec![0.0, 0.0],
            fstar: -30.0,
        },
        Hs {
            name: "HS021",
            n: 2,
            f: |x| 0.01 * x[0] * x[0] + x[1] * x[1] - 100.0,
            g: |x| vec![-(10.0 * x[0] - x[1] - 10.0)],
            mg: 1,
            h: none,
            mh: 0,
            lo: vec![2.0, -50.0],
            hi: vec![50.0, 50.0],
            x0: vec![-1.0, -1.0],
            fstar: -99.96,
        },
        Hs {
            name: "HS028",
            n: 3,
            f: |x| (x[0] + x[1]).powi(2) + (x[1] + x[2]).powi(2),
            g: none,
            mg: 0,
            h: |x| vec![x[0] + 2.0 * x[1] + 3.0 * x[2] - 1.0],
            mh: 1,
            lo: vec![-INF; 3],
            hi: vec![INF; 3],
            x0: vec![-4.0, 1.0, 1.0],
            fstar: 0.0,
        },
        Hs {
            name: "HS035",
            n: 3,
            f: |x| {
                9.0 - 8.0 * x[0] - 6.0 * x[1] - 4.0 * x[2]
                    + 2.0 * x[0] * x[0]
                    + 2.0 * x[1] * x[1]
                    + x[2] * x[2]
                    + 2.0 * x[0] * x[1]
                    + 2.0 * x[0] * x[2]
            },
            g: |x| vec![-(3.0 - x[0] - x[1] - 2.0 * x[2])],
            mg: 1,
            h: none,
            mh: 0,
            lo: vec![0.0; 3],
            hi: vec![INF; 3],
            x0: vec![0.5; 3],
            fstar: 1.0 / 9.0,
        },
        Hs {
            name: "HS038",
            n: 4,
            f: |x| {
                100.0 * (x[1] - x[0] * x[0]).powi(2)
                    + (1.0 - x[0]).powi(2)
                    + 90.0 * (x[3] - x[2] * x[2]).powi(2)
                    + (1.0 - x[2]).powi(2)
                    + 10.1 * ((x[1] - 1.0).powi(2) + (x[3] - 1.0).powi(2))
                    + 19.8 * (x[1] - 1.0) * (x[3] - 1.0)
            },
            g: none,
            mg: 0,
            h: none,
            mh: 0,
            lo: vec![-10.0; 4],
            hi: vec![10.0; 4],
            x0: vec![-3.0, -1.0, -3.0, -1.0],
            fstar: 0.0,
        },
        Hs {
            name: "HS043",
            n: 4,
            f: |x| {
                x[0] * x[0] + x[1] * x[1] + 2.0 * x[2] * x[2] + x[3] * x[3]
                    - 5.0 * x[0]
                    - 5.0 * x[1]
                    - 21.0 * x[2]
                    + 7.0 * x[3]
            },
            g: |x| {
                vec![
                    -(8.0 - x[0] * x[0] - x[1] * x[1] - x[2] * x[2] - x[3] * x[3] - x[0] + x[1]
                        - x[2]
                        + x[3]),
                    -(10.0 - x[0] * x[0] - 2.0 * x[1] * x[1] - x[2] * x[2] - 2.0 * x[3] * x[3]
                        + x[0]
                        + x[3]),
                    -(5.0 - 2.0 * x[0] * x[0] - x[1] * x[1] - x[2] * x[2] - 2.0 * x[0]
                        + x[1]
                        + x[3]),
                ]
            },
            mg: 3,
            h: none,
            mh: 0,
            lo: vec![-INF; 4],
            hi: vec![INF; 4],
            x0: vec![0.0; 4],
            fstar: -44.0,
        },
        Hs {
            name: "HS044",
            n: 4,
            f: |x| x[0] - x[1] - x[2] - x[0] * x[2] + x[0] * x[3] + x[1] * x[2] - x[1] * x[3],
            g: |x| {
                vec![
                    -(8.0 - x[0] - 2.0 * x[1]),
                    -(12.0 - 4.0 * x[0] - x[1]),
                    -(12.0 - 3.0 * x[0] - 4.0 * x[1]),
                    -(8.0 - 2.0 * x[2] - x[3]),
                    -(8.0 - x[2] - 2.0 * x[3]),
                    -(5.0 - x[2] - x[3]),
                ]
            },
            mg: 6,
            h: none,
            mh: 0,
            lo: vec![0.0; 4],
            hi: vec![INF; 4],
            x0: vec![0.0; 4],
            fstar: -15.0,
        },
        Hs {
            name: "HS048",
            n: 5,
            f: |x| (x[0] - 1.0).powi(2) + (x[1] - x[2]).powi(2) + (x[3] - x[4]).powi(2),
            g: none,
            mg: 0,
            h: |x| {
                vec![
                    x[0] + x[1] + x[2] + x[3] + x[4] - 5.0,
                    x[2] - 2.0 * (x[3] + x[4]) + 3.0,
                ]
            },
            mh: 2,
            lo: vec![-INF; 5],
            hi: vec![INF; 5],
            x0: vec![3.0, 5.0, -3.0, 2.0, -2.0],
            fstar: 0.0,
        },
        Hs {
            name: "HS071",
            n: 4,
            f: |x| x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2],
            g: |x| vec![-(x[0] * x[1] * x[2] * x[3] - 25.0)],
            mg: 1,
            h: |x| vec![x.iter().map(|v| v * v).sum::<f64>() - 40.0],
            mh: 1,
            lo: vec![1.0; 4],
            hi: vec![5.0; 4],
            x0: vec![1.0, 5.0, 5.0, 1.0],
            fstar: 17.0140173,
        },
        Hs {
            name: "HS076",
            n: 4,
            f: |x| {
                x[0] * x[0] + 0.5 * x[1] * x[1] + x[2] * x[2] + 0.5 * x[3] * x[3] - x[0] * x[2]
                    + x[2] * x[3]
                    - x[0]
                    - 3.0 * x[1]
                    + x[2]
                    - x[3]
            },
            g: |x| {
                vec![
                    x[0] + 2.0 * x[1] + x[2] + x[3] - 5.0,
                    3.0 * x[0] + x[1] + 2.0 * x[2] - x[3] - 4.0,
                    -(x[1] + 4.0 * x[2] - 1.5),
                ]
            },
            mg: 3,
            h: none,
            mh: 0,
            lo: vec![0.0; 4],
            hi: vec![INF; 4],
            x0: vec![0.5; 4],
            fstar: -4.681818181,
        },
    ]
}

/// A solver run from a start.
type Solve = Box<dyn Fn(&dyn NlpProblem, &[f64]) -> OptResult>;

/// The two solvers, with default settings.
fn solvers() -> Vec<(&'static str, Solve)> {
    let sqp = Sqp::new(SqpSettings::default()).unwrap();
    let grg = Grg::new(GrgSettings::default()).unwrap();
    vec![
        ("sqp", Box::new(move |p, x0| sqp.minimize(p, x0, &mut []))),
        ("grg", Box::new(move |p, x0| grg.minimize(p, x0, &mut []))),
    ]
}

fn solve(p: &Hs) -> OptResult {
    Sqp::new(SqpSettings::default())
        .unwrap()
        .minimize(p, &p.x0, &mut [])
}

/// Published optima are given to 9–10 digits; compare to 1e-6 relative.
fn f_ok(p: &Hs, f: f64) -> bool {
    if p.fstar == 0.0 {
        f.abs() < 1e-6
    } else {
        ((f - p.fstar) / p.fstar).abs() < 1e-6
    }
}

/// scipy 1.x SLSQP's `nfev` with its default finite differences on the same
/// problems and starts (tools/slsqp_counts.py).
const SLSQP_NFEV: [(&str, usize); 15] = [
    ("HS001", 63),
    ("HS006", 29),
    ("HS007", 46),
    ("HS010", 37),
    ("HS011", 28),
    ("HS012", 32),
    ("HS021", 7),
    ("HS028", 17),
    ("HS035", 25),
    ("HS038", 458),
    ("HS043", 57),
    ("HS044", 35),
    ("HS048", 27),
    ("HS071", 30),
    ("HS076", 35),
];

#[test]
fn regular_problems_reach_their_published_optima() {
    for (name, solve) in solvers() {
        let mut failures = Vec::new();
        let (mut total, mut slsqp) = (0, 0);
        println!(
            "{name}: {:<7} {:>12} {:>14} {:>10} {:>6} {:>6} {:>6}",
            "problem", "status", "f", "viol", "iters", "evals", "slsqp"
        );
        for p in problems() {
            let r = solve(&p, &p.x0);
            let reference = SLSQP_NFEV.iter().find(|(n, _)| *n == p.name).unwrap().1;
            total += r.evaluations;
            slsqp += reference;
            println!(
                "{name}: {:<7} {:>12?} {:>14.9} {:>10.2e} {:>6} {:>6} {:>6}",
                p.name, r.status, r.f, r.max_violation, r.iterations, r.evaluations, reference
            );
            if !(f_ok(&p, r.f) && r.max_violation <= 1e-6 && r.status == Status::Converged) {
                failures.push(format!(
                    "{}: f = {} (f* = {}), violation {:e}, {:?}",
                    p.name, r.f, p.fstar, r.max_violation, r.status
                ));
            }
        }
        println!("{name}: evaluations {total}, SLSQP {slsqp}");
        assert!(failures.is_empty(), "{name}: {failures:#?}");
        if name == "sqp" {
            // The goal was at most 1.5× SLSQP's count; SQP needs
            // about SLSQP's own (917 against 926 before the start's scale
            // guess checked a gradient-set scale with backward differences,
            // 934 since; 957 before trials held back on the trust box were
            // corrected). A guard 2 % above SLSQP's count.
            assert!(
                total as f64 <= 1.02 * slsqp as f64,
                "{total} evaluations against SLSQP's {slsqp}"
            );
        }
    }
}

#[test]
fn held_out_problems_reach_their_published_optima() {
    // A second set the solvers were never tuned on: every run converges to
    // a KKT point (checked independently) at the published optimum, or at
    // the named local solution its start leads to; f to 1e-6 relative as
    // above (the published figures have 10 digits).
    for (name, solve) in solvers() {
        let mut failures = Vec::new();
        for p in held_out() {
            let r = solve(&p, &p.x0);
            let local = LOCAL_SOLUTIONS
                .iter()
                .find(|(n, _)| *n == p.name)
                .is_some_and(|(_, f)| ((r.f - f) / f).abs() < 1e-6);
            let kkt = is_kkt_point(&p, &r);
            println!(
                "{name}: {:<6} {:>12?} {:>14.9} {:>6} {:>6} {kkt:?}",
                p.name, r.status, r.f, r.iterations, r.evaluations
            );
            if r.status != Status::Converged || !(f_ok(&p, r.f) || local) || kkt.is_err() {
                failures.push(format!(
                    "{}: {:?}, f = {} (f* = {}), {kkt:?}",
                    p.name, r.status, r.f, p.fstar
                ));
            }
        }
        assert!(failures.is_empty(), "{name}: {failures:#?}");
    }
}

/// All three sets: the honesty tests run on every problem.
fn all_problems() -> Vec<Hs> {
    problems()
        .into_iter()
        .chain(held_out())
        .chain(third().into_iter().map(|c| c.p))
        .collect()
}

#[test]
fn scaled_objectives_give_the_same_answer_and_honest_statuses() {
    // The objective times 1e-6 or 1e+6: the KKT test is relative to the
    // start's scale, so status and x match the unscaled run. The runs differ
    // by round-off only, but round-off moves the last iterates along a flat
    // valley (HS001): x agrees to 1e-4 relative, the accuracy a KKT
    // tolerance of 1e-7 gives on these problems' conditioning. HS046's
    // minimum is degenerate (quartic and sextic terms: f ≈ 1e-15 leaves x
    // free to ~f^(1/6) ≈ 3e-3), so there the objective is compared instead.
    //
    // GRG's HS106 (third set) is held to honesty only: its runs are
    // identical to iteration 3, then their line searches part by
    // round-off, and on this badly scaled problem whether it ends within
    // 200 iterations depends on the path (74, 150, over 200).
    //
    // SQP's HS106 converges in every scaling, but its rows of 1e6 make the
    // optimum ill-conditioned: the three runs end 1e-4 apart in x along a
    // valley over which f changes by 3e-8 of itself, so f is compared
    // there (1e-7 relative, below what the KKT tolerance resolves).
    const DEGENERATE: [&str; 1] = ["HS046"];
    const PATH_DEPENDENT: [(&str, &str); 1] = [("grg", "HS106")];
    const ILL_CONDITIONED: [(&str, &str); 1] = [("sqp", "HS106")];
    for (name, solve) in solvers() {
        for p in all_problems() {
            let base = solve(&p, &p.x0);
            for k in [1e-6, 1e6] {
                let m = Modified {
                    p: &p,
                    k,
                    nan_ball: None,
                };
                let r = solve(&m, &p.x0);
                is_honest(&m, &r).unwrap_or_else(|e| panic!("{name} {} ×{k}: {e}", p.name));
                if PATH_DEPENDENT.contains(&(name, p.name)) {
                    continue;
                }
                assert_eq!(r.status, base.status, "{name} {} ×{k}", p.name);
                if ILL_CONDITIONED.contains(&(name, p.name)) {
                    assert!(
                        ((r.f / k - base.f) / base.f).abs() <= 1e-7,
                        "{name} {} ×{k}: f {} vs {}",
                        p.name,
                        r.f / k,
                        base.f
                    );
                    continue;
                }
                if DEGENERATE.contains(&p.name) {
                    assert!(
                        (r.f / k - base.f).abs() <= 1e-8,
                        "{name} {} ×{k}: f {} vs {}",
                        p.name,
                        r.f / k,
                        base.f
                    );
                    continue;
                }
                for (a, b) in r.x.iter().zip(&base.x) {
                    assert!(
                        (a - b).abs() <= 1e-4 * b.abs().max(1.0),
                        "{name} {} ×{k}: {:?} vs {:?}",
                        p.name,
                        r.x,
                        base.x
                    );
                }
            }
        }
    }
}

#[test]
fn perturbed_starts_end_at_kkt_points_or_say_why_not() {
    // Starts moved by ±30 % of max(1, |x0|) in a fixed pseudo-random pattern.
    for (name, solve) in solvers() {
        for p in all_problems() {
            for seed in 0..3u64 {
                let x0: Vec<f64> = p
                    .x0
                    .iter()
                    .enumerate()
                    .map(|(i, v)| {
                        let u = ((i as u64 * 2654435761 + seed * 40503 + 7) % 1000) as f64 / 1000.0;
                        (v + 0.6 * (u - 0.5) * v.abs().max(1.0)).clamp(p.lo[i], p.hi[i])
                    })
                    .collect();
                for k in [1e-6, 1.0, 1e6] {
                    let m = Modified {
                        p: &p,
                        k,
                        nan_ball: None,
                    };
                    let r = solve(&m, &x0);
                    is_honest(&m, &r).unwrap_or_else(|e| {
                        panic!("{name} {} seed {seed} ×{k}: {e} ({:?})", p.name, r.status)
                    });
                }
            }
        }
    }
}

/// Records every point evaluated.
struct Logged<'a>(&'a Hs, std::sync::Mutex<Vec<Vec<f64>>>);

impl NlpProblem for Logged<'_> {
    fn num_vars(&self) -> usize {
        self.0.n
    }
    fn num_ineq(&self) -> usize {
        self.0.mg
    }
    fn num_eq(&self) -> usize {
        self.0.mh
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.0.bounds()
    }
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        self.1.lock().unwrap().push(x.to_vec());
        self.0.evaluate(x)
    }
}

#[test]
fn a_nan_region_at_the_first_trial_point_is_survived_honestly() {
    // f is NaN in a ball around the first trial point that does not
    // contain the run's end (`nan_ball`).
    for (name, solve) in solvers() {
        for p in all_problems() {
            let Some(ball) = nan_ball(&p, &solve) else {
                continue;
            };
            let m = Modified {
                p: &p,
                k: 1.0,
                nan_ball: Some(ball),
            };
            let r = solve(&m, &p.x0);
            assert_ne!(r.status, Status::EvaluationFailed, "{name} {}", p.name);
            is_honest(&m, &r).unwrap_or_else(|e| panic!("{name} {}: {e} ({:?})", p.name, r.status));
        }
    }
}

#[test]
fn hs071_multipliers_satisfy_stationarity() {
    let p = problems().into_iter().find(|p| p.name == "HS071").unwrap();
    let r = solve(&p);
    assert_eq!(r.status, Status::Converged);
    // Published multipliers (Ipopt's HS071 example, L = f + λᵀc with
    // c1 = x1x2x3x4 ≥ 25, c2 = Σx² = 40): λ = (−0.55229366, 0.16146856).
    // Here g = 25 − x1x2x3x4 ≤ 0 flips the first sign.
    assert!(
        (r.lambda_g[0] - 0.55229366).abs() < 1e-4,
        "{:?}",
        r.lambda_g
    );
    assert!(
        (r.lambda_h[0] - 0.16146856).abs() < 1e-4,
        "{:?}",
        r.lambda_h
    );
    // Stationarity ∇f + λ_g∇g + λ_h∇h − μ = 0 with analytic gradients.
    let x = &r.x;
    let df = [
        x[3] * (2.0 * x[0] + x[1] + x[2]),
        x[0] * x[3],
        x[0] * x[3] + 1.0,
        x[0] * (x[0] + x[1] + x[2]),
    ];
    let dg = [
        -x[1] * x[2] * x[3],
        -x[0] * x[2] * x[3],
        -x[0] * x[1] * x[3],
        -x[0] * x[1] * x[2],
    ];
    for i in 0..4 {
        let s = df[i] + r.lambda_g[0] * dg[i] + r.lambda_h[0] * 2.0 * x[i] - r.bound_multipliers[i];
        assert!(s.abs() < 1e-4, "component {i}: {s}");
    }
    // x1 sits at its lower bound 1 with a positive bound multiplier.
    assert!((r.x[0] - 1.0).abs() < 1e-7 && r.bound_multipliers[0] > 0.0);
}

#[test]
fn hs013_without_a_regular_kkt_point_ends_feasible_near_the_cusp() {
    // min (x1 − 2)² + x2² s.t. (1 − x1)³ − x2 ≥ 0, x ≥ 0; x* = (1, 0), f* = 1,
    // where the constraint gradients are linearly dependent (no KKT
    // multipliers exist). What the solver does: it approaches the cusp along
    // the constraint, whose gradient (−3(1 − x1)², −1)·… nearly loses its x1
    // component, and stops feasible near (1, 0) once the projected reduced
    // gradient is small — with a huge multiplier, the signature of the
    // missing regular KKT point (the exact multiplier diverges as x1 → 1).
    let p = Hs {
        name: "HS013",
        n: 2,
        f: |x| (x[0] - 2.0).powi(2) + x[1] * x[1],
        g: |x| vec![-((1.0 - x[0]).powi(3) - x[1])],
        mg: 1,
        h: none,
        mh: 0,
        lo: vec![0.0; 2],
        hi: vec![INF; 2],
        x0: vec![-2.0, -2.0],
        fstar: 1.0,
    };
    let r = solve(&p);
    println!(
        "HS013: {:?} f = {} x = {:?} violation {:e} evals {}",
        r.status, r.f, r.x, r.max_violation, r.evaluations
    );
    assert!(r.max_violation <= 1e-6);
    assert!((r.f - 1.0).abs() < 2e-2, "f = {}", r.f);
    assert!((r.x[0] - 1.0).abs() < 1e-2 && r.x[1].abs() < 1e-6);
    assert!(r.lambda_g[0] > 1e3, "λ = {:?}", r.lambda_g);
}

#[test]
fn results_are_bit_identical_across_thread_counts() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            problems()
                .iter()
                .map(|p| {
                    let r = solve(p);
                    (
                        r.f.to_bits(),
                        r.x.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                        r.evaluations,
                    )
                })
                .collect::<Vec<_>>()
        })
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn interrupted_run_resumes_bit_for_bit_through_json() {
    let p = problems().into_iter().find(|p| p.name == "HS071").unwrap();
    let grg = Grg::new(GrgSettings::default()).unwrap();
    let full = grg.minimize(&p, &p.x0, &mut []);
    let mut saved = None;
    let state = grg.start(&p, &p.x0).unwrap();
    let part = grg.run(&p, state, &mut [], &mut |s| {
        if s.iteration == 6 {
            saved = Some(serde_json::to_string(s).unwrap());
            false
        } else {
            true
        }
    });
    assert_eq!(part.status, Status::Interrupted);
    let state: slewgear::opt::GrgState = serde_json::from_str(&saved.unwrap()).unwrap();
    let resumed = grg.run(&p, state, &mut [], &mut |_| true);
    assert_eq!(resumed.status, full.status);
    assert_eq!(resumed.iterations, full.iterations);
    assert_eq!(resumed.evaluations, full.evaluations);
    assert_eq!(resumed.f.to_bits(), full.f.to_bits());
    assert!(resumed
        .x
        .iter()
        .zip(&full.x)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
}

#[test]
fn multistart_is_deterministic_and_keeps_the_best() {
    use slewgear::opt::multistart::{multistart, starting_points};
    // A two-minimum problem: f = (x² − 1)² + 0.1x on [−2, 2]; the global
    // minimum is near x = −1.02, a local one near x = 0.97.
    let p = Hs {
        name: "double_well",
        n: 1,
        f: |x| (x[0] * x[0] - 1.0).powi(2) + 0.1 * x[0],
        g: none,
        mg: 0,
        h: none,
        mh: 0,
        lo: vec![-2.0],
        hi: vec![2.0],
        x0: vec![1.5],
        fstar: 0.0,
    };
    let starts = starting_points(&p.x0, &p.lo, &p.hi, 6);
    assert_eq!(starts.len(), 6);
    assert_eq!(starts[0], p.x0);
    let grg = Grg::new(GrgSettings::default()).unwrap();
    let single = grg.minimize(&p, &p.x0, &mut []);
    assert!(single.x[0] > 0.0, "from 1.5 GRG finds the local minimum");
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| multistart(&grg, &p, &starts))
    };
    let (r1, b1) = run(1);
    let (r2, b2) = run(2);
    assert_eq!(b1, b2);
    assert_eq!(r1[b1].x[0].to_bits(), r2[b2].x[0].to_bits());
    assert!(
        r1[b1].x[0] < -1.0 && r1[b1].f < single.f,
        "best {:?}",
        r1[b1].x
    );
}

/// Failed evaluations shorten the step; they never abort the run. Here the
/// "simulation" fails for x > 1.5 (as a slew that blows up would), the
/// unconstrained optimum x = 2 lies beyond, and the best reachable point is
/// the edge of the region that evaluates.
struct FailsBeyond;

impl NlpProblem for FailsBeyond {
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
        if x[0] > 1.5 {
            Err(EvalError("diverged".into()))
        } else {
            Ok(Evaluation {
                f: (x[0] - 2.0).powi(2),
                g: vec![],
                h: vec![],
            })
        }
    }
}

#[test]
fn failed_evaluations_shorten_the_step_and_never_abort() {
    let r = Grg::new(GrgSettings::default())
        .unwrap()
        .minimize(&FailsBeyond, &[0.0], &mut []);
    assert_ne!(r.status, Status::EvaluationFailed);
    assert!(r.f.is_finite());
    assert!(r.x[0] <= 1.5 && r.x[0] > 1.4, "x = {}", r.x[0]);
    assert!(r.history.iter().all(|h| h.f.is_finite()));
}

#[test]
fn the_third_sets_published_points_hold_their_optima() {
    // The transcriptions checked at the published x*: f(x*) = f* to the
    // digits printed (x* has 6–10, hence 1e-5 relative) and feasible to
    // the same (HS081's x* is printed to 6 digits: 1.6e-5 in its rows).
    for c in third() {
        let Some(xs) = &c.xstar else { continue };
        let e = c.p.evaluate(xs).unwrap();
        let err = if c.p.fstar == 0.0 {
            e.f.abs()
        } else {
            ((e.f - c.p.fstar) / c.p.fstar).abs()
        };
        assert!(
            err < 1e-5,
            "{}: f(x*) = {} against {}",
            c.p.name,
            e.f,
            c.p.fstar
        );
        assert!(
            max_violation_of(&e) < 2e-5,
            "{}: x* violates by {:e}",
            c.p.name,
            max_violation_of(&e)
        );
    }
}

/// Runs of the third set that do not end at the published optimum or a
/// documented other one: (solver, problem, the status each must report,
/// why). Every other run must converge there.
/// - HS025's published start lies on a plateau: the gradient there is
///   6e-10 of f (central differences), so both solvers stop at once at a
///   point that is first-order stationary to any difference's resolution
///   (f = 32.835; from (100, 12.5, 2) both reach f ≈ 1e-11).
/// - (HS106 with SQP was listed here until session 28, `stalled`: at a
///   feasible point its direction QP, on rows of 1e6, came back worse than
///   standing still; such a QP is now solved again in scaled variables,
///   and the run converges to the true optimum, 7049.2480.)
/// - HS108 (GRG): phase 1 ends at a degenerate point (x₉ = 0 where two
///   rows and a bound are active with parallel gradients); the
///   multipliers are of 1e7 and cancel, and GRG crawls to its iteration
///   limit (SQP solves it).
const THIRD_SET_LIMITS: [(&str, &str, Status); 3] = [
    ("sqp", "HS025", Status::Converged),
    ("grg", "HS025", Status::Converged),
    ("grg", "HS108", Status::MaxIterations),
];

#[test]
fn the_third_set_reaches_published_or_documented_optima() {
    for (name, solve) in solvers() {
        let mut failures = Vec::new();
        for c in third() {
            let p = &c.p;
            let r = solve(p, &p.x0);
            let limit = THIRD_SET_LIMITS
                .iter()
                .find(|(s, n, _)| *s == name && *n == p.name);
            if let Some((_, _, status)) = limit {
                if r.status != *status || is_honest(p, &r).is_err() {
                    failures.push(format!(
                        "{}: {:?} (documented {status:?})",
                        p.name, r.status
                    ));
                }
                continue;
            }
            let other = DOCUMENTED_OTHER
                .iter()
                .any(|(n, f)| *n == p.name && ((r.f - f) / f).abs() < 1e-6);
            let kkt = is_kkt_point(p, &r);
            if r.status != Status::Converged || !(f_ok(p, r.f) || other) || kkt.is_err() {
                failures.push(format!(
                    "{}: {:?}, f = {} (f* = {}), {kkt:?}",
                    p.name, r.status, r.f, p.fstar
                ));
            }
        }
        assert!(failures.is_empty(), "{name}: {failures:#?}");
    }
}

/// The fourth set (session 28's probe; never tuned on), both solvers. From
/// the published start each run `converged` with f within 1e-6 of f* (the
/// published digits) at a KKT point (an independent difference of the
/// Lagrangian); with the objective ×1e-6 and ×1e6 the same status and f;
/// from the start moved by ±3 % (a fixed pattern) a KKT point or a status
/// that says why not (SQP's HS099 ends `stalled` at f* to 6e-10, GRG's
/// HS101 at its iteration limit, infeasible: both honest).
#[test]
fn the_fourth_set_converges_to_its_optima_in_every_scaling() {
    let mut failures = Vec::new();
    for (name, solve) in solvers() {
        for c in fourth() {
            let p = &c.p;
            let moved = moved_start(p);
            for (what, k, x0) in [
                ("start", 1.0, &p.x0),
                ("×1e-6", 1e-6, &p.x0),
                ("×1e6", 1e6, &p.x0),
                ("moved start", 1.0, &moved),
            ] {
                let m = Modified {
                    p,
                    k,
                    nan_ball: None,
                };
                let r = solve(&m, x0);
                let f = r.f / k;
                let ok = if what == "moved start" {
                    is_honest(&m, &r).is_ok()
                        && (r.status != Status::Converged || is_kkt_point(&m, &r).is_ok())
                } else {
                    r.status == Status::Converged && f_ok(p, f) && is_kkt_point(&m, &r).is_ok()
                };
                if !ok {
                    failures.push(failure(name, what, &m, &r));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The fifth set's published points: f(x*) = f* to the digits x* is
/// printed with (1e-5 relative, absolute where f* = 0), x* feasible to
/// 2e-5 and inside its box (to 1e-9: HS116's x₁₀ = 0.0999999999985 is
/// printed below its bound 0.1), and f(x0) where the book prints it.
#[test]
fn the_fifth_sets_published_points_hold_their_optima() {
    for c in fifth() {
        let p = &c.p;
        let e0 = p.evaluate(&p.x0).unwrap();
        assert_eq!((e0.g.len(), e0.h.len()), (p.mg, p.mh), "{}", p.name);
        if let Some((_, f0)) = F_AT_START.iter().find(|(n, _)| *n == p.name) {
            assert!(((e0.f - f0) / f0).abs() < 1e-5, "{} f(x0) {}", p.name, e0.f);
        }
        let Some(xs) = &c.xstar else { continue };
        let e = p.evaluate(xs).unwrap();
        let err = if p.fstar == 0.0 {
            e.f.abs()
        } else {
            ((e.f - p.fstar) / p.fstar).abs()
        };
        let in_box = (0..p.n).all(|i| {
            xs[i] >= p.lo[i] - 1e-9 * p.lo[i].abs().max(1.0)
                && xs[i] <= p.hi[i] + 1e-9 * p.hi[i].abs().max(1.0)
        });
        assert!(
            err < 1e-5 && max_violation_of(&e) < 2e-5 && in_box,
            "{}: f(x*) {} violation {:e} in box {in_box}",
            p.name,
            e.f,
            max_violation_of(&e)
        );
    }
}

/// Runs of the fifth set that do not end `converged` at f*, each checked
/// by hand (session 34), with the status and f each ends at (f to `rel`
/// relative, or absolute where the pinned f is 0; NaN: any f). HS054: the
/// first step, which meets the equality row (violation 5 600 at the
/// start), also carries x₅ onto the flat tail of −exp(−h/2), a stationary
/// plateau at f = 0 (SQP), or leaves x₃ ≈ 4e6 and x₆ = 5e7 where their
/// gradients per unit are below the KKT tolerance (GRG, f = −0.867409).
/// HS059's start lies outside the box; both solvers reach PROB.FOR's
/// documented second solution (f = −6.754566). HS097: SQP ends at a
/// vertex whose reduced costs are all positive (f = 4.071246), a local
/// minimum. HS105: the published x* is not stationary (∂f/∂x₈ = 0.015
/// there); the runs end 5e-6 below f* or at a bound-constrained point 2e-6
/// above. HS116 (13 variables, scales 1–1000): another local solution
/// (SQP, 2.7e-5 above f*), or the iteration limit. HS057 with the
/// objective ×1e-6 (SQP): stalled at f* to 6e-11, its KKT residual at the
/// round-off of forward differences.
#[allow(clippy::type_complexity)] // a table: solver, problem, run, status, f, rel
const FIFTH_OTHER: [(&str, &str, &str, Status, f64, f64); 16] = [
    ("sqp", "HS054", "*", Status::Converged, 0.0, 1e-9),
    (
        "grg",
        "HS054",
        "start",
        Status::MaxIterations,
        -0.867409,
        1e-5,
    ),
    ("grg", "HS054", "×1e-6", Status::Converged, -0.867409, 1e-5),
    ("grg", "HS054", "×1e6", Status::Converged, -0.867409, 1e-5),
    ("sqp", "HS059", "*", Status::Converged, -6.754566019, 1e-8),
    ("grg", "HS059", "*", Status::Converged, -6.754566019, 1e-8),
    ("sqp", "HS097", "*", Status::Converged, 4.071246357, 1e-8),
    ("sqp", "HS105", "*", Status::Converged, 1138.416240, 1e-5),
    ("grg", "HS105", "*", Status::Converged, 1138.416240, 1e-5),
    ("sqp", "HS116", "start", Status::Converged, 97.591035, 1e-6),
    (
        "sqp",
        "HS116",
        "×1e-6",
        Status::MaxIterations,
        f64::NAN,
        0.0,
    ),
    ("sqp", "HS116", "×1e6", Status::MaxIterations, f64::NAN, 0.0),
    (
        "grg",
        "HS116",
        "start",
        Status::MaxIterations,
        f64::NAN,
        0.0,
    ),
    (
        "grg",
        "HS116",
        "×1e-6",
        Status::MaxIterations,
        f64::NAN,
        0.0,
    ),
    ("grg", "HS116", "×1e6", Status::MaxIterations, f64::NAN, 0.0),
    (
        "sqp",
        "HS057",
        "×1e-6",
        Status::Stalled,
        0.028459669721,
        1e-9,
    ),
];

/// The fifth set (a probe of session 34, never tuned on), both solvers:
/// from the published start, with the objective ×1e-6 and ×1e6, `converged`
/// at f* (1e-6 relative) at a KKT point, but for the runs `FIFTH_OTHER`
/// lists, which end with the status and f it pins; from the start moved by ±3 % and with f NaN in a ball around the
/// first trial point, an honest status. Every run honest (`is_honest`:
/// `converged` is a KKT point, `stalled` feasible), `evaluation_failed`
/// only at a point where f is not finite, and a NaN f only with `stalled`
/// and no KKT residual (GRG's phase 1, which does not use f, may end
/// feasible inside the ball — HS068, HS069 — where its differences of f
/// are 0: a residual of 0 was reported there).
#[test]
fn the_fifth_set_converges_or_says_why_not() {
    let mut failures = Vec::new();
    for (name, solve) in solvers() {
        for c in fifth() {
            let p = &c.p;
            let moved = moved_start(p);
            let ball = nan_ball(p, &solve);
            let mut runs = vec![
                ("start", 1.0, &p.x0, None),
                ("×1e-6", 1e-6, &p.x0, None),
                ("×1e6", 1e6, &p.x0, None),
                ("moved", 1.0, &moved, None),
            ];
            if ball.is_some() {
                runs.push(("nan", 1.0, &p.x0, ball));
            }
            for (what, k, x0, nan_ball) in runs {
                let m = Modified { p, k, nan_ball };
                let r = solve(&m, x0);
                let f = r.f / k;
                // (The exemptions are of the published start and its
                // scalings; a moved or NaN-ball run is held to honesty.)
                let published = !matches!(what, "moved" | "nan");
                let other = FIFTH_OTHER.iter().find(|(s, n, w, ..)| {
                    published && *s == name && *n == p.name && (*w == "*" || *w == what)
                });
                // An exempted run ends as pinned: its status, and f where
                // one is given.
                let as_pinned = other.is_none_or(|(.., st, fp, rel)| {
                    r.status == *st
                        && (fp.is_nan()
                            || if *fp == 0.0 {
                                f.abs() <= *rel
                            } else {
                                ((f - fp) / fp).abs() <= *rel
                            })
                });
                let at_optimum =
                    r.status == Status::Converged && f_ok(p, f) && is_kkt_point(&m, &r).is_ok();
                let failed_honestly = r.status != Status::EvaluationFailed
                    || m.evaluate(&r.x).map_or(true, |e| !e.f.is_finite());
                let nan_only_stalled = r.f.is_finite()
                    || (!r.kkt_residual.is_finite()
                        && matches!(r.status, Status::Stalled | Status::EvaluationFailed));
                let ok = is_honest(&m, &r).is_ok()
                    && failed_honestly
                    && nan_only_stalled
                    && as_pinned
                    && (other.is_some() || matches!(what, "moved" | "nan") || at_optimum);
                if !ok {
                    failures.push(failure(name, what, &m, &r));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The start moved by up to ±3 % of each coordinate (0.1 where it is 0)
/// in a fixed pattern, inside the bounds: the fourth and fifth sets'
/// perturbed start.
fn moved_start(p: &Hs) -> Vec<f64> {
    p.x0.iter()
        .enumerate()
        .map(|(i, v)| {
            let u = ((i as u64 * 2654435761 + 7) % 1000) as f64 / 1000.0 - 0.5;
            let w = if *v != 0.0 { v.abs() } else { 0.1 };
            (v + 0.06 * u * w).clamp(p.lo[i], p.hi[i])
        })
        .collect()
}

/// A failed run of a set's test: solver, problem, run, status, f against
/// f*, and the KKT and honesty checks.
fn failure(solver: &str, what: &str, m: &Modified<'_>, r: &OptResult) -> String {
    format!(
        "{solver} {} {what}: {:?}, f = {} (f* = {}), {:?}, {:?}",
        m.p.name,
        r.status,
        r.f / m.k,
        m.p.fstar,
        is_kkt_point(m, r),
        is_honest(m, r)
    )
}

/// The NaN ball of a problem for a solver: f is NaN within a quarter of
/// the first step around the first trial point (the first evaluated point
/// farther than 1e-3 from the start as the solver sees it, projected into
/// the bounds; the points before it are differences and the noise
/// estimate) — `None` where there is no trial point or the run ends in
/// that ball (it would contain the optimum).
fn nan_ball(p: &Hs, solve: &Solve) -> Option<(Vec<f64>, f64)> {
    let log = Logged(p, Default::default());
    let r0 = solve(&log, &p.x0);
    let pts = log.1.into_inner().unwrap();
    let dist = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(u, v)| (u - v) * (u - v))
            .sum::<f64>()
            .sqrt()
    };
    let x0: Vec<f64> = (0..p.n).map(|i| p.x0[i].clamp(p.lo[i], p.hi[i])).collect();
    let trial = pts.iter().find(|x| dist(x, &x0) > 1e-3)?;
    let radius = 0.25 * dist(trial, &x0);
    (dist(&r0.x, trial) > radius).then(|| (trial.clone(), radius))
}
