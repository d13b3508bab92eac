//! The GRG optimiser on problems of the Hock–Schittkowski collection, with
//! their published starting points and optima, finite-difference gradients.
//! Tolerance: f to 1e-6 relative (absolute where f* = 0) and violation
//! ≤ 1e-6 on every regular problem.

use slewgear::opt::{EvalError, Evaluation, Grg, GrgSettings, NlpProblem, OptResult, Status};

type F = fn(&[f64]) -> f64;
type V = fn(&[f64]) -> Vec<f64>;

pub struct Hs {
    pub name: &'static str,
    pub n: usize,
    pub f: F,
    /// Inequalities in the g(x) ≤ 0 form (HS states c(x) ≥ 0: g = −c).
    pub g: V,
    pub mg: usize,
    pub h: V,
    pub mh: usize,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub x0: Vec<f64>,
    pub fstar: f64,
}

impl NlpProblem for Hs {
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
        (self.lo.clone(), self.hi.clone())
    }
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        Ok(Evaluation {
            f: (self.f)(x),
            g: (self.g)(x),
            h: (self.h)(x),
        })
    }
}

const INF: f64 = f64::INFINITY;

fn none(_: &[f64]) -> Vec<f64> {
    vec![]
}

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

fn solve(p: &Hs) -> OptResult {
    Grg::new(GrgSettings::default().validate().unwrap()).minimize(p, &p.x0, &mut [])
}

/// Published optima are given to 9–10 digits; compare to 1e-6 relative.
fn f_ok(p: &Hs, f: f64) -> bool {
    if p.fstar == 0.0 {
        f.abs() < 1e-6
    } else {
        ((f - p.fstar) / p.fstar).abs() < 1e-6
    }
}

#[test]
fn regular_problems_reach_their_published_optima() {
    let mut failures = Vec::new();
    println!(
        "{:<7} {:>12} {:>14} {:>10} {:>6} {:>6}",
        "problem", "status", "f", "viol", "iters", "evals"
    );
    for p in problems() {
        let r = solve(&p);
        println!(
            "{:<7} {:>12?} {:>14.9} {:>10.2e} {:>6} {:>6}",
            p.name, r.status, r.f, r.max_violation, r.iterations, r.evaluations
        );
        if !(f_ok(&p, r.f) && r.max_violation <= 1e-6) {
            failures.push(format!(
                "{}: f = {} (f* = {}), violation {:e}, {:?}",
                p.name, r.f, p.fstar, r.max_violation, r.status
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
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
    let grg = Grg::new(GrgSettings::default());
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
    let grg = Grg::new(GrgSettings::default());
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
    let r = Grg::new(GrgSettings::default()).minimize(&FailsBeyond, &[0.0], &mut []);
    assert_ne!(r.status, Status::EvaluationFailed);
    assert!(r.f.is_finite());
    assert!(r.x[0] <= 1.5 && r.x[0] > 1.4, "x = {}", r.x[0]);
    assert!(r.history.iter().all(|h| h.f.is_finite()));
}
