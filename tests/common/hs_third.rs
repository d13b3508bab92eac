//! A third Hock–Schittkowski set, never seen by the solvers: 32 problems of
//! 2–9 variables, their published starts, optima and (where published)
//! optimal points (Hock & Schittkowski 1981).
//!
//! Formulations checked against three public transcriptions of the
//! collection: JuliaSmoothOptimizers/OptimizationProblems.jl
//! (src/PureJuMP/hsNN.jl), the Bell Labs AMPL models as shipped in
//! cvanaret/Uno (ampl_models/hsNNN.mod, which also carry x* and f*), and
//! TOMLAB's chs_prob.m (x_0, bounds, x_opt, f_opt). Where they disagree:
//! HS053 uses the unhalved objective of the AMPL model and the book (f* =
//! 176/43; the Julia model halves every square); HS108 has all 13 rows
//! (the Julia model omits 1 − x₇² − (x₈ − x₉)² ≥ 0; the AMPL model, TOMLAB
//! and a SIF transcription have it); HS056 has no bounds (Julia, TOMLAB;
//! the AMPL model adds x ≥ 0, inactive at x*).

use super::hs::{none, Hs, INF};

/// A problem with its published optimal point, if there is one.
pub struct Case {
    pub p: Hs,
    pub xstar: Option<Vec<f64>>,
}

/// Other solutions, a run reaching one of which is not a failure:
/// - HS020: the vertex (−0.5, √3/2) of the bound x₁ ≥ −0.5 and the circle
///   x₁² + x₂² ≥ 1, f = 83.5 − 25√3 = 40.19873 (a strict local minimum:
///   two active constraints in two variables, both multipliers positive);
///   the published x* = (0.5, √3/2) has f = 81.5 − 25√3 = 38.19873.
/// - HS047: the published f* = 0 at x = 1 is not the least value (TOMLAB
///   found f = −0.026714182694062 at (0.677, 0.726, 1.215, 1.751, 1.477),
///   feasible).
/// - HS061: the feasible set has two components, x₂ > 0 and x₂ < 0 (the
///   equalities give 2x₂² = 3x₁ − 7 and x₃² = 4x₁ − 11, so x₁ ≥ 2.75 and
///   x₂ ≠ 0); the published optimum is the minimum of the x₂ < 0 one, the
///   minimum of the x₂ > 0 one is f = −81.919096095 at (4.29122, 1.71372,
///   2.48292) (derived here by substitution, not from a source).
/// - HS106: the book's 7049.330923 at a 7-digit x* is above the optimum
///   7049.24802052867 (CEC 2006 problem g10, the same problem with the same
///   coefficients; TOMLAB's second HS106 entry gives 7049.248021).
/// - HS055 (added in session 26 from a probe): the feasible set is the
///   segment x(t) = (t, (4+t)/3, (5−4t)/3, 1−t, (2−t)/3, (1+4t)/3), t ∈
///   [0, 1], with f(t) = 16/3 + t/3 + e^(t−t²); the published f* = 19/3 is
///   at t = 0, and t = 1 (x₁ on its bound 1, f′ = −2/3 < 0 there) is a
///   strict local minimum, f = 20/3 — where the published start (x₁ = 1)
///   leads (derived here, not from a source).
pub const DOCUMENTED_OTHER: [(&str, f64); 5] = [
    ("HS020", 40.198729810778),
    ("HS055", 20.0 / 3.0),
    ("HS047", -0.026714182694062),
    ("HS061", -81.919096094627),
    ("HS106", 7049.24802052867),
];

/// HS055's six equality rows (dependent: r₂ + r₃ = r₄ + r₅ + r₆).
pub fn hs055_rows(x: &[f64]) -> Vec<f64> {
    vec![
        x[0] + 2.0 * x[1] + 5.0 * x[4] - 6.0,
        x[0] + x[1] + x[2] - 3.0,
        x[3] + x[4] + x[5] - 2.0,
        x[0] + x[3] - 1.0,
        x[1] + x[4] - 2.0,
        x[2] + x[5] - 2.0,
    ]
}

fn f104(x: &[f64]) -> f64 {
    0.4 * x[0].powf(0.67) * x[6].powf(-0.67) + 0.4 * x[1].powf(0.67) * x[7].powf(-0.67) + 10.0
        - x[0]
        - x[1]
}

fn g025(x: &[f64]) -> f64 {
    (1..=99)
        .map(|i| {
            let t = i as f64 / 100.0;
            let u = 25.0 + (-50.0 * t.ln()).powf(2.0 / 3.0);
            let r = -t + (-(u - x[1]).powf(x[2]) / x[0]).exp();
            r * r
        })
        .sum()
}

fn rosen(x: &[f64]) -> f64 {
    100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2)
}

fn prod(x: &[f64]) -> f64 {
    x.iter().product()
}

/// HS078/080/081's three equalities.
fn h78(x: &[f64]) -> Vec<f64> {
    vec![
        x.iter().map(|v| v * v).sum::<f64>() - 10.0,
        x[1] * x[2] - 5.0 * x[3] * x[4],
        x[0].powi(3) + x[1].powi(3) + 1.0,
    ]
}

const A83: [f64; 12] = [
    85.334407, 0.0056858, 0.0006262, 0.0022053, 80.51249, 0.0071317, 0.0029955, 0.0021813,
    9.300961, 0.0047026, 0.0012547, 0.0019085,
];

pub fn third() -> Vec<Case> {
    let s2 = 2f64.sqrt();
    let hs008_x1 = (12.5 + 301f64.sqrt() / 2.0).sqrt();
    vec![
        Case {
            p: Hs {
                name: "HS008",
                n: 2,
                f: |_| -1.0,
                g: none,
                mg: 0,
                h: |x| vec![x[0] * x[0] + x[1] * x[1] - 25.0, x[0] * x[1] - 9.0],
                mh: 2,
                lo: vec![-INF; 2],
                hi: vec![INF; 2],
                x0: vec![2.0, 1.0],
                fstar: -1.0,
            },
            xstar: Some(vec![hs008_x1, 9.0 / hs008_x1]),
        },
        Case {
            p: Hs {
                name: "HS009",
                n: 2,
                f: |x| {
                    use std::f64::consts::PI;
                    (PI * x[0] / 12.0).sin() * (PI * x[1] / 16.0).cos()
                },
                g: none,
                mg: 0,
                h: |x| vec![4.0 * x[0] - 3.0 * x[1]],
                mh: 1,
                lo: vec![-INF; 2],
                hi: vec![INF; 2],
                x0: vec![0.0, 0.0],
                fstar: -0.5,
            },
            // x* = (12k − 3, 16k − 4), k integer: all have f = −0.5.
            xstar: Some(vec![-3.0, -4.0]),
        },
        Case {
            p: Hs {
                name: "HS017",
                n: 2,
                f: rosen,
                g: |x| vec![-(x[1] * x[1] - x[0]), -(x[0] * x[0] - x[1])],
                mg: 2,
                h: none,
                mh: 0,
                lo: vec![-0.5, -INF],
                hi: vec![0.5, 1.0],
                x0: vec![-2.0, 1.0],
                fstar: 1.0,
            },
            xstar: Some(vec![0.0, 0.0]),
        },
        Case {
            p: Hs {
                name: "HS019",
                n: 2,
                f: |x| (x[0] - 10.0).powi(3) + (x[1] - 20.0).powi(3),
                g: |x| {
                    vec![
                        -((x[0] - 5.0).powi(2) + (x[1] - 5.0).powi(2) - 100.0),
                        (x[1] - 5.0).powi(2) + (x[0] - 6.0).powi(2) - 82.81,
                    ]
                },
                mg: 2,
                h: none,
                mh: 0,
                lo: vec![13.0, 0.0],
                hi: vec![100.0, 100.0],
                x0: vec![20.1, 5.84],
                fstar: -6961.81381,
            },
            xstar: Some(vec![14.095, 5.0 - (100.0 - 9.095f64 * 9.095).sqrt()]),
        },
        Case {
            p: Hs {
                name: "HS020",
                n: 2,
                f: rosen,
                g: |x| {
                    vec![
                        -(x[0] + x[1] * x[1]),
                        -(x[0] * x[0] + x[1]),
                        -(x[0] * x[0] + x[1] * x[1] - 1.0),
                    ]
                },
                mg: 3,
                h: none,
                mh: 0,
                lo: vec![-0.5, -INF],
                hi: vec![0.5, INF],
                x0: vec![-2.0, 1.0],
                // 81.5 − 25√3 = f(x*) (AMPL model, TOMLAB).
                fstar: 81.5 - 25.0 * 3f64.sqrt(),
            },
            xstar: Some(vec![0.5, 0.5 * 3f64.sqrt()]),
        },
        Case {
            p: Hs {
                name: "HS025",
                n: 3,
                f: g025,
                g: none,
                mg: 0,
                h: none,
                mh: 0,
                lo: vec![0.1, 0.0, 0.0],
                hi: vec![100.0, 25.6, 5.0],
                x0: vec![100.0, 12.5, 3.0],
                fstar: 0.0,
            },
            xstar: Some(vec![50.0, 25.0, 1.5]),
        },
        Case {
            p: Hs {
                name: "HS030",
                n: 3,
                f: |x| x[0] * x[0] + x[1] * x[1] + x[2] * x[2],
                g: |x| vec![-(x[0] * x[0] + x[1] * x[1] - 1.0)],
                mg: 1,
                h: none,
                mh: 0,
                lo: vec![1.0, -10.0, -10.0],
                hi: vec![10.0; 3],
                x0: vec![1.0; 3],
                fstar: 1.0,
            },
            xstar: Some(vec![1.0, 0.0, 0.0]),
        },
        Case {
            p: Hs {
                name: "HS031",
                n: 3,
                f: |x| 9.0 * x[0] * x[0] + x[1] * x[1] + 9.0 * x[2] * x[2],
                g: |x| vec![-(x[0] * x[1] - 1.0)],
                mg: 1,
                h: none,
                mh: 0,
                lo: vec![-10.0, 1.0, -10.0],
                hi: vec![10.0, 10.0, 1.0],
                x0: vec![1.0; 3],
                fstar: 6.0,
            },
            xstar: Some(vec![1.0 / 3f64.sqrt(), 3f64.sqrt(), 0.0]),
        },
        Case {
            p: Hs {
                name: "HS036",
                n: 3,
                f: |x| -x[0] * x[1] * x[2],
                g: |x| vec![x[0] + 2.0 * x[1] + 2.0 * x[2] - 72.0],
                mg: 1,
                h: none,
                mh: 0,
                lo: vec![0.0; 3],
                hi: vec![20.0, 11.0, 42.0],
                x0: vec![10.0; 3],
                fstar: -3300.0,
            },
            xstar: Some(vec![20.0, 11.0, 15.0]),
        },
        Case {
            p: Hs {
                name: "HS037",
                n: 3,
                f: |x| -x[0] * x[1] * x[2],
                g: |x| {
                    let s = x[0] + 2.0 * x[1] + 2.0 * x[2];
                    vec![s - 72.0, -s]
                },
                mg: 2,
                h: none,
                mh: 0,
                lo: vec![0.0; 3],
                hi: vec![42.0; 3],
                x0: vec![10.0; 3],
                fstar: -3456.0,
            },
            xstar: Some(vec![24.0, 12.0, 12.0]),
        },
        Case {
            p: Hs {
                name: "HS041",
                n: 4,
                f: |x| 2.0 - x[0] * x[1] * x[2],
                g: none,
                mg: 0,
                h: |x| vec![x[0] + 2.0 * x[1] + 2.0 * x[2] - x[3]],
                mh: 1,
                lo: vec![0.0; 4],
                hi: vec![1.0, 1.0, 1.0, 2.0],
                x0: vec![2.0; 4],
                fstar: 52.0 / 27.0,
            },
            xstar: Some(vec![2.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0, 2.0]),
        },
        Case {
            p: Hs {
                name: "HS045",
                n: 5,
                f: |x| 2.0 - prod(x) / 120.0,
                g: none,
                mg: 0,
                h: none,
                mh: 0,
                lo: vec![0.0; 5],
                hi: vec![1.0, 2.0, 3.0, 4.0, 5.0],
                x0: vec![2.0; 5],
                fstar: 1.0,
            },
            xstar: Some(vec![1.0, 2.0, 3.0, 4.0, 5.0]),
        },
        Case {
            p: Hs {
                name: "HS047",
                n: 5,
                f: |x| {
                    (x[0] - x[1]).powi(2)
                        + (x[1] - x[2]).powi(3)
                        + (x[2] - x[3]).powi(4)
                        + (x[3] - x[4]).powi(4)
                },
                g: none,
                mg: 0,
                h: |x| {
                    vec![
                        x[0] + x[1] * x[1] + x[2].powi(3) - 3.0,
                        x[1] - x[2] * x[2] + x[3] - 1.0,
                        x[0] * x[4] - 1.0,
                    ]
                },
                mh: 3,
                lo: vec![-INF; 5],
                hi: vec![INF; 5],
                x0: vec![2.0, s2, -1.0, 2.0 - s2, 0.5],
                fstar: 0.0,
            },
            xstar: Some(vec![1.0; 5]),
        },
        Case {
            p: Hs {
                name: "HS050",
                n: 5,
                f: |x| {
                    (x[0] - x[1]).powi(2)
                        + (x[1] - x[2]).powi(2)
                        + (x[2] - x[3]).powi(4)
                        + (x[3] - x[4]).powi(2)
                },
                g: none,
                mg: 0,
                h: |x| {
                    vec![
                        x[0] + 2.0 * x[1] + 3.0 * x[2] - 6.0,
                        x[1] + 2.0 * x[2] + 3.0 * x[3] - 6.0,
                        x[2] + 2.0 * x[3] + 3.0 * x[4] - 6.0,
                    ]
                },
                mh: 3,
                lo: vec![-INF; 5],
                hi: vec![INF; 5],
                x0: vec![35.0, -31.0, 11.0, 5.0, -5.0],
                fstar: 0.0,
            },
            xstar: Some(vec![1.0; 5]),
        },
        Case {
            p: Hs {
                name: "HS051",
                n: 5,
                f: |x| {
                    (x[0] - x[1]).powi(2)
                        + (x[1] + x[2] - 2.0).powi(2)
                        + (x[3] - 1.0).powi(2)
                        + (x[4] - 1.0).powi(2)
                },
                g: none,
                mg: 0,
                h: |x| {
                    vec![
                        x[0] + 3.0 * x[1] - 4.0,
                        x[2] + x[3] - 2.0 * x[4],
                        x[1] - x[4],
                    ]
                },
                mh: 3,
                lo: vec![-INF; 5],
                hi: vec![INF; 5],
                x0: vec![2.5, 0.5, 2.0, -1.0, 0.5],
                fstar: 0.0,
            },
            xstar: Some(vec![1.0; 5]),
        },
        Case {
            p: Hs {
                name: "HS053",
                n: 5,
                f: |x| {
                    (x[0] - x[1]).powi(2)
                        + (x[1] + x[2] - 2.0).powi(2)
                        + (x[3] - 1.0).powi(2)
                        + (x[4] - 1.0).powi(2)
                },
                g: none,
                mg: 0,
                h: |x| vec![x[0] + 3.0 * x[1], x[2] + x[3] - 2.0 * x[4], x[1] - x[4]],
                mh: 3,
                lo: vec![-10.0; 5],
                hi: vec![10.0; 5],
                x0: vec![2.0; 5],
                fstar: 176.0 / 43.0,
            },
            xstar: Some(
                [-33.0, 11.0, 27.0, -5.0, 11.0]
                    .iter()
                    .map(|v| v / 43.0)
                    .collect(),
            ),
        },
        // Its six rows are dependent (r₂ + r₃ = r₄ + r₅ + r₆): GRG's basis
        // missed that from a vertex until session 26.
        Case {
            p: Hs {
                name: "HS055",
                n: 6,
                f: |x| x[0] + 2.0 * x[1] + 4.0 * x[4] + (x[0] * x[3]).exp(),
                g: none,
                mg: 0,
                h: hs055_rows,
                mh: 6,
                lo: vec![0.0; 6],
                hi: vec![1.0, INF, INF, 1.0, INF, INF],
                x0: vec![1.0, 2.0, 0.0, 0.0, 0.0, 2.0],
                fstar: 19.0 / 3.0,
            },
            xstar: Some(vec![0.0, 4.0 / 3.0, 5.0 / 3.0, 1.0, 2.0 / 3.0, 1.0 / 3.0]),
        },
        Case {
            p: Hs {
                name: "HS056",
                n: 7,
                f: |x| -x[0] * x[1] * x[2],
                g: none,
                mg: 0,
                h: |x| {
                    let s = |v: f64| v.sin().powi(2);
                    vec![
                        x[0] - 4.2 * s(x[3]),
                        x[1] - 4.2 * s(x[4]),
                        x[2] - 4.2 * s(x[5]),
                        x[0] + 2.0 * x[1] + 2.0 * x[2] - 7.2 * s(x[6]),
                    ]
                },
                mh: 4,
                lo: vec![-INF; 7],
                hi: vec![INF; 7],
                x0: {
                    let a = (1.0f64 / 4.2).sqrt().asin();
                    let b = (5.0f64 / 7.2).sqrt().asin();
                    vec![1.0, 1.0, 1.0, a, a, a, b]
                },
                fstar: -3.456,
            },
            xstar: Some({
                let c = (4.0f64 / 7.0).sqrt().asin();
                let d = (2.0f64 / 7.0).sqrt().asin();
                vec![2.4, 1.2, 1.2, c, d, d, std::f64::consts::FRAC_PI_2]
            }),
        },
        Case {
            p: Hs {
                name: "HS060",
                n: 3,
                f: |x| (x[0] - 1.0).powi(2) + (x[0] - x[1]).powi(2) + (x[1] - x[2]).powi(4),
                g: none,
                mg: 0,
                h: |x| vec![x[0] * (1.0 + x[1] * x[1]) + x[2].powi(4) - 4.0 - 3.0 * 2f64.sqrt()],
                mh: 1,
                lo: vec![-10.0; 3],
                hi: vec![10.0; 3],
                x0: vec![2.0; 3],
                fstar: 0.03256820025,
            },
            xstar: Some(vec![1.104859024, 1.196674194, 1.535262257]),
        },
        Case {
            p: Hs {
                name: "HS061",
                n: 3,
                f: |x| {
                    4.0 * x[0] * x[0] + 2.0 * x[1] * x[1] + 2.0 * x[2] * x[2] - 33.0 * x[0]
                        + 16.0 * x[1]
                        - 24.0 * x[2]
                },
                g: none,
                mg: 0,
                h: |x| {
                    vec![
                        3.0 * x[0] - 2.0 * x[1] * x[1] - 7.0,
                        4.0 * x[0] - x[2] * x[2] - 11.0,
                    ]
                },
                mh: 2,
                lo: vec![-INF; 3],
                hi: vec![INF; 3],
                x0: vec![0.0; 3],
                fstar: -143.6461422,
            },
            xstar: Some(vec![5.326770157, -2.118998639, 3.210464239]),
        },
        Case {
            p: Hs {
                name: "HS062",
                n: 3,
                f: |x| {
                    let (a, b, c) = (x[0], x[1], x[2]);
                    -32.174
                        * (255.0 * ((a + b + c + 0.03) / (0.09 * a + b + c + 0.03)).ln()
                            + 280.0 * ((b + c + 0.03) / (0.07 * b + c + 0.03)).ln()
                            + 290.0 * ((c + 0.03) / (0.13 * c + 0.03)).ln())
                },
                g: none,
                mg: 0,
                h: |x| vec![x[0] + x[1] + x[2] - 1.0],
                mh: 1,
                lo: vec![0.0; 3],
                hi: vec![1.0; 3],
                x0: vec![0.7, 0.2, 0.1],
                fstar: -26272.51448,
            },
            xstar: Some(vec![0.6178126908, 0.328202223, 0.05398508606]),
        },
        Case {
            p: Hs {
                name: "HS063",
                n: 3,
                f: |x| {
                    1000.0
                        - x[0] * x[0]
                        - 2.0 * x[1] * x[1]
                        - x[2] * x[2]
                        - x[0] * x[1]
                        - x[0] * x[2]
                },
                g: none,
                mg: 0,
                h: |x| {
                    vec![
                        8.0 * x[0] + 14.0 * x[1] + 7.0 * x[2] - 56.0,
                        x[0] * x[0] + x[1] * x[1] + x[2] * x[2] - 25.0,
                    ]
                },
                mh: 2,
                lo: vec![0.0; 3],
                hi: vec![INF; 3],
                x0: vec![2.0; 3],
                fstar: 961.7151721,
            },
            xstar: Some(vec![3.512118414, 0.2169881741, 3.552174034]),
        },
        Case {
            p: Hs {
                name: "HS077",
                n: 5,
                f: |x| {
                    (x[0] - 1.0).powi(2)
                        + (x[0] - x[1]).powi(2)
                        + (x[2] - 1.0).powi(2)
                        + (x[3] - 1.0).powi(4)
                        + (x[4] - 1.0).powi(6)
                },
                g: none,
                mg: 0,
                h: |x| {
                    vec![
                        x[0] * x[0] * x[3] + (x[3] - x[4]).sin() - 2.0 * 2f64.sqrt(),
                        x[1] + x[2].powi(4) * x[3] * x[3] - 8.0 - 2f64.sqrt(),
                    ]
                },
                mh: 2,
                lo: vec![-INF; 5],
                hi: vec![INF; 5],
                x0: vec![2.0; 5],
                fstar: 0.24150513,
            },
            xstar: Some(vec![1.166172, 1.182111, 1.380257, 1.506036, 0.6109203]),
        },
        Case {
            p: Hs {
                name: "HS078",
                n: 5,
                f: prod,
                g: none,
                mg: 0,
                h: h78,
                mh: 3,
                lo: vec![-INF; 5],
                hi: vec![INF; 5],
                x0: vec![-2.0, 1.5, 2.0, -1.0, -1.0],
                fstar: -2.91970041,
            },
            xstar: Some(vec![-1.717142, 1.595708, 1.827248, -0.7636429, -0.7636435]),
        },
        Case {
            p: Hs {
                name: "HS079",
                n: 5,
                f: |x| {
                    (x[0] - 1.0).powi(2)
                        + (x[0] - x[1]).powi(2)
                        + (x[1] - x[2]).powi(2)
                        + (x[2] - x[3]).powi(4)
                        + (x[3] - x[4]).powi(4)
                },
                g: none,
                mg: 0,
                h: |x| {
                    let s2 = 2f64.sqrt();
                    vec![
                        x[0] + x[1] * x[1] + x[2].powi(3) - 2.0 - 3.0 * s2,
                        x[1] - x[2] * x[2] + x[3] + 2.0 - 2.0 * s2,
                        x[0] * x[4] - 2.0,
                    ]
                },
                mh: 3,
                lo: vec![-INF; 5],
                hi: vec![INF; 5],
                x0: vec![2.0; 5],
                fstar: 0.0787768209,
            },
            xstar: Some(vec![1.191127, 1.362603, 1.472818, 1.635017, 1.679081]),
        },
        Case {
            p: Hs {
                name: "HS080",
                n: 5,
                f: |x| prod(x).exp(),
                g: none,
                mg: 0,
                h: h78,
                mh: 3,
                lo: vec![-2.3, -2.3, -3.2, -3.2, -3.2],
                hi: vec![2.3, 2.3, 3.2, 3.2, 3.2],
                x0: vec![-2.0, 2.0, 2.0, -1.0, -1.0],
                fstar: 0.0539498478,
            },
            xstar: Some(vec![-1.717143, 1.595709, 1.827247, -0.7636413, -0.7636450]),
        },
        Case {
            p: Hs {
                name: "HS081",
                n: 5,
                f: |x| prod(x).exp() - 0.5 * (x[0].powi(3) + x[1].powi(3) + 1.0).powi(2),
                g: none,
                mg: 0,
                h: h78,
                mh: 3,
                lo: vec![-2.3, -2.3, -3.2, -3.2, -3.2],
                hi: vec![2.3, 2.3, 3.2, 3.2, 3.2],
                x0: vec![-2.0, 2.0, 2.0, -1.0, -1.0],
                fstar: 0.0539498478,
            },
            // The book's x₂ = 1.159571 is a typo for 1.595710 (TOMLAB).
            xstar: Some(vec![-1.717142, 1.595710, 1.827248, -0.7636474, -0.7636390]),
        },
        Case {
            p: Hs {
                name: "HS083",
                n: 5,
                f: |x| {
                    5.3578547 * x[2] * x[2] + 0.8356891 * x[0] * x[4] + 37.293239 * x[0] - 40792.141
                },
                g: |x| {
                    let a = A83;
                    let c1 = a[0] + a[1] * x[1] * x[4] + a[2] * x[0] * x[3] - a[3] * x[2] * x[4];
                    let c2 =
                        a[4] + a[5] * x[1] * x[4] + a[6] * x[0] * x[1] + a[7] * x[2] * x[2] - 90.0;
                    let c3 = a[8] + a[9] * x[2] * x[4] + a[10] * x[0] * x[2] + a[11] * x[2] * x[3]
                        - 20.0;
                    vec![-c1, c1 - 92.0, -c2, c2 - 20.0, -c3, c3 - 5.0]
                },
                mg: 6,
                h: none,
                mh: 0,
                lo: vec![78.0, 33.0, 27.0, 27.0, 27.0],
                hi: vec![102.0, 45.0, 45.0, 45.0, 45.0],
                x0: vec![78.0, 33.0, 27.0, 27.0, 27.0],
                fstar: -30665.53867,
            },
            xstar: Some(vec![78.0, 33.0, 29.99526, 45.0, 36.77581]),
        },
        Case {
            p: Hs {
                name: "HS093",
                n: 6,
                f: |x| {
                    let s1 = x[0] + x[1] + x[2];
                    let s2 = x[0] + 1.57 * x[1] + x[3];
                    0.0204 * x[0] * x[3] * s1
                        + 0.0187 * x[1] * x[2] * s2
                        + 0.0607 * x[0] * x[3] * x[4] * x[4] * s1
                        + 0.0437 * x[1] * x[2] * x[5] * x[5] * s2
                },
                g: |x| {
                    let s1 = x[0] + x[1] + x[2];
                    let s2 = x[0] + 1.57 * x[1] + x[3];
                    vec![
                        -(0.001 * prod(x) - 2.07),
                        -(1.0
                            - 0.00062 * x[0] * x[3] * x[4] * x[4] * s1
                            - 0.00058 * x[1] * x[2] * x[5] * x[5] * s2),
                    ]
                },
                mg: 2,
                h: none,
                mh: 0,
                lo: vec![0.0; 6],
                hi: vec![INF; 6],
                x0: vec![5.54, 4.4, 12.02, 11.82, 0.702, 0.852],
                fstar: 135.075961,
            },
            xstar: Some(vec![
                5.332666, 4.656744, 10.43299, 12.08230, 0.7526074, 0.87865084,
            ]),
        },
        Case {
            p: Hs {
                name: "HS104",
                n: 8,
                f: f104,
                g: |x| {
                    let f = f104(x);
                    vec![
                        -(1.0 - 0.0588 * x[4] * x[6] - 0.1 * x[0]),
                        -(1.0 - 0.0588 * x[5] * x[7] - 0.1 * x[0] - 0.1 * x[1]),
                        -(1.0
                            - 4.0 * x[2] / x[4]
                            - 2.0 * x[2].powf(-0.71) / x[4]
                            - 0.0588 * x[2].powf(-1.3) * x[6]),
                        -(1.0
                            - 4.0 * x[3] / x[5]
                            - 2.0 * x[3].powf(-0.71) / x[5]
                            - 0.0588 * x[3].powf(-1.3) * x[7]),
                        1.0 - f,
                        f - 4.2,
                    ]
                },
                mg: 6,
                h: none,
                mh: 0,
                lo: vec![0.1; 8],
                hi: vec![10.0; 8],
                x0: vec![6.0, 3.0, 0.4, 0.2, 6.0, 6.0, 1.0, 0.5],
                fstar: 3.9511634396,
            },
            xstar: Some(vec![
                6.465114, 2.232709, 0.6673975, 0.5957564, 5.932676, 5.527235, 1.013322, 0.4006682,
            ]),
        },
        Case {
            p: Hs {
                name: "HS106",
                n: 8,
                f: |x| x[0] + x[1] + x[2],
                g: |x| {
                    vec![
                        0.0025 * (x[3] + x[5]) - 1.0,
                        0.0025 * (x[4] + x[6] - x[3]) - 1.0,
                        0.01 * (x[7] - x[4]) - 1.0,
                        -(x[0] * x[5] - 833.33252 * x[3] - 100.0 * x[0] + 83333.333),
                        -(x[1] * x[6] - 1250.0 * x[4] - x[1] * x[3] + 1250.0 * x[3]),
                        -(x[2] * x[7] - 1250000.0 - x[2] * x[4] + 2500.0 * x[4]),
                    ]
                },
                mg: 6,
                h: none,
                mh: 0,
                lo: vec![100.0, 1000.0, 1000.0, 10.0, 10.0, 10.0, 10.0, 10.0],
                hi: vec![
                    10000.0, 10000.0, 10000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0,
                ],
                x0: vec![5000.0, 5000.0, 5000.0, 200.0, 350.0, 150.0, 225.0, 425.0],
                fstar: 7049.330923,
            },
            xstar: Some(vec![
                579.3167, 1359.943, 5110.071, 182.0174, 295.5985, 217.9799, 286.4162, 395.5979,
            ]),
        },
        Case {
            p: Hs {
                name: "HS108",
                n: 9,
                f: |x| {
                    -0.5 * (x[0] * x[3] - x[1] * x[2] + x[2] * x[8] - x[4] * x[8] + x[4] * x[7]
                        - x[5] * x[6])
                },
                g: |x| {
                    let c = [
                        1.0 - x[2] * x[2] - x[3] * x[3],
                        1.0 - x[4] * x[4] - x[5] * x[5],
                        1.0 - x[8] * x[8],
                        1.0 - x[0] * x[0] - (x[1] - x[8]).powi(2),
                        1.0 - (x[0] - x[4]).powi(2) - (x[1] - x[5]).powi(2),
                        1.0 - (x[0] - x[6]).powi(2) - (x[1] - x[7]).powi(2),
                        1.0 - (x[2] - x[4]).powi(2) - (x[3] - x[5]).powi(2),
                        1.0 - (x[2] - x[6]).powi(2) - (x[3] - x[7]).powi(2),
                        1.0 - x[6] * x[6] - (x[7] - x[8]).powi(2),
                        x[0] * x[3] - x[1] * x[2],
                        x[2] * x[8],
                        -x[4] * x[8],
                        x[4] * x[7] - x[5] * x[6],
                    ];
                    c.iter().map(|v| -v).collect()
                },
                mg: 13,
                h: none,
                mh: 0,
                lo: [-INF; 8].into_iter().chain([0.0]).collect(),
                hi: vec![INF; 9],
                x0: vec![1.0; 9],
                fstar: -0.8660254038,
            },
            xstar: Some(vec![
                0.8841292, 0.4672425, 0.03742076, 0.9992996, 0.8841292, 0.4672424, 0.03742076,
                0.9992996, 0.0,
            ]),
        },
    ]
}
