//! A fifth Hock–Schittkowski set (a probe after the solvers, never tuned
//! on): 15 problems of Hock & Schittkowski (1981) that no other set holds
//! and 5 of Schittkowski (1987), "More Test Examples for Nonlinear
//! Programming Codes" (TP2xx/TP3xx). Formulations after K. Schittkowski's
//! PROB.FOR (subroutines TPnnn: starts, bounds, x* and f* to 12 digits
//! where it has them), checked against the Bell Labs AMPL models
//! (cvanaret/Uno, ampl_models/hsNNN.mod), and each evaluated at its
//! published x* (and, where printed, at its start: HS068, HS069, HS070).
//! Where they disagree:
//! - HS059 has the −0.12694 x₁² term and −3.4054e-4 x₁x₂² (PROB.FOR; the
//!   AMPL file's −3.405e-4 gives f(x*) = −7.80278, not f*).
//! - HS070 is PROB.FOR's: 7.658 throughout and the factors 12x/(12x+1)
//!   (the AMPL file, with 7.685 and 1 + 1/(12x), does not reproduce the
//!   book's f(x0) = 0.9818596, as its own comment says).
//! - HS105 has y₂₃₄ = y₂₃₅ = 260 (PROB.FOR; f(x*) = 1138.416240, the
//!   book's f*), not the AMPL file's 250 (f(x*) = 1136.67), and no clamp
//!   of the exponents (PROB.FOR's max(·, −10) moves f(x*) by 1.7e-2); x₂ ≤
//!   0.499 (PROB.FOR; the AMPL file has 0.449; inactive at x*).
//! - HS068/HS069 bounds are the book's and the AMPL file's (x₁ ≤ 100,
//!   x₄ ≥ 0; PROB.FOR has x₁ ≤ 1, x₄ ≥ 1e-4; inactive at x*).
//! - HS109 starts at the book's x0 = 0 (PROB.FOR starts x₅..₇ at 250, 250,
//!   200); its equalities are PROB.FOR's (the AMPL rows divided by a).
//!
//! TP216 was left out: its published optimum (2, 4), f = 1, is not one
//! (along the equality, f(2 − δ) ≈ 1 − 2δ + 1601δ², so f* ≈ 0.999375).
#![allow(clippy::excessive_precision)]

use super::hs::{none, Hs, INF};
use super::hs_fourth::{f10x, g09x, g10x};
use super::hs_more::hs023_rows;
use super::hs_third::Case;

// ---------- HS057 ----------
const A57: [f64; 44] = [
    8., 8., 10., 10., 10., 10., 12., 12., 12., 12., 14., 14., 14., 16., 16., 16., 18., 18., 20.,
    20., 20., 22., 22., 22., 24., 24., 24., 26., 26., 26., 28., 28., 30., 30., 30., 32., 32., 34.,
    36., 36., 38., 38., 40., 42.,
];
const B57: [f64; 44] = [
    0.49, 0.49, 0.48, 0.47, 0.48, 0.47, 0.46, 0.46, 0.45, 0.43, 0.45, 0.43, 0.43, 0.44, 0.43, 0.43,
    0.46, 0.45, 0.42, 0.42, 0.43, 0.41, 0.41, 0.40, 0.42, 0.40, 0.40, 0.41, 0.40, 0.41, 0.41, 0.40,
    0.40, 0.40, 0.38, 0.41, 0.40, 0.40, 0.41, 0.38, 0.40, 0.40, 0.39, 0.39,
];
fn f057(x: &[f64]) -> f64 {
    (0..44)
        .map(|i| {
            let r = B57[i] - x[0] - (0.49 - x[0]) * (-x[1] * (A57[i] - 8.0)).exp();
            r * r
        })
        .sum()
}

// ---------- HS059 ----------
fn f059(x: &[f64]) -> f64 {
    let (x1, x2) = (x[0], x[1]);
    let (x12, x13, x14) = (x1 * x1, x1 * x1 * x1, x1 * x1 * x1 * x1);
    let (x22, x23, x24) = (x2 * x2, x2 * x2 * x2, x2 * x2 * x2 * x2);
    -75.196 + 3.8112 * x1 - 0.12694 * x12 + 2.0567e-3 * x13 - 1.0345e-5 * x14 + 6.8306 * x2
        - 3.0234e-2 * x1 * x2
        + 1.28134e-3 * x12 * x2
        - 3.5256e-5 * x13 * x2
        + 2.266e-7 * x14 * x2
        - 0.25645 * x22
        + 3.4604e-3 * x23
        - 1.3514e-5 * x24
        + 28.106 / (x2 + 1.0)
        + 5.2375e-6 * x12 * x22
        + 6.3e-8 * x13 * x22
        - 7e-10 * x13 * x23
        - 3.4054e-4 * x1 * x22
        + 1.6638e-6 * x1 * x23
        + 2.8673 * (5e-4 * x1 * x2).exp()
}

// ---------- HS068 / HS069 ----------
/// The standard normal distribution function.
fn phi(z: f64) -> f64 {
    0.5 * libm::erfc(-z / std::f64::consts::SQRT_2)
}
fn f06x(x: &[f64], a: f64, b: f64, n: f64) -> f64 {
    let v = x[0].exp() - 1.0;
    (a * n - (b * v - x[2]) * x[3] / (v + x[3])) / x[0]
}
fn h06x(x: &[f64], n: f64) -> Vec<f64> {
    let s = n.sqrt();
    vec![
        x[2] - 2.0 * phi(-x[1]),
        x[3] - phi(-x[1] + s) - phi(-x[1] - s),
    ]
}

// ---------- HS070 ----------
const Y70: [f64; 19] = [
    0.00189, 0.1038, 0.268, 0.506, 0.577, 0.604, 0.725, 0.898, 0.947, 0.845, 0.702, 0.528, 0.385,
    0.257, 0.159, 0.0869, 0.0453, 0.01509, 0.00189,
];
/// 6.2832 is the collection's rounded 2π (kept: f* is computed with it).
#[allow(clippy::approx_constant)]
fn f070(x: &[f64]) -> f64 {
    let b = x[2] + (1.0 - x[2]) * x[3];
    let (h6, h7) = (
        12.0 * x[0] / (12.0 * x[0] + 1.0),
        12.0 * x[1] / (12.0 * x[1] + 1.0),
    );
    (0..19)
        .map(|i| {
            let c = if i == 0 { 0.1 } else { i as f64 };
            let u1 = x[2]
                * b.powf(x[1])
                * (x[1] / 6.2832).sqrt()
                * (c / 7.658).powf(x[1] - 1.0)
                * (x[1] * (1.0 - c * b / 7.658)).exp()
                * h7;
            let u2 = (1.0 - x[2])
                * (b / x[3]).powf(x[0])
                * (x[0] / 6.2832).sqrt()
                * (c / 7.658).powf(x[0] - 1.0)
                * (x[0] * (1.0 - c * b / (7.658 * x[3]))).exp()
                * h6;
            let r = u1 + u2 - Y70[i];
            r * r
        })
        .sum()
}

// ---------- HS105 ----------
/// The 235 observations: (value, count).
const Y105: [(f64, usize); 30] = [
    (95., 1),
    (105., 1),
    (110., 4),
    (115., 4),
    (120., 15),
    (125., 15),
    (130., 15),
    (135., 13),
    (140., 21),
    (145., 12),
    (150., 17),
    (155., 4),
    (160., 20),
    (165., 8),
    (170., 17),
    (175., 8),
    (180., 6),
    (185., 6),
    (190., 7),
    (195., 4),
    (200., 3),
    (205., 3),
    (210., 8),
    (215., 1),
    (220., 6),
    (230., 5),
    (235., 1),
    (240., 7),
    (245., 1),
    (260., 2),
];
fn f105(x: &[f64]) -> f64 {
    let r = 1.0 / (2.0 * std::f64::consts::PI).sqrt();
    let mut s = 0.0;
    for &(y, k) in Y105.iter() {
        let a = x[0] / x[5] * (-(y - x[2]).powi(2) / (2.0 * x[5] * x[5])).exp();
        let b = x[1] / x[6] * (-(y - x[3]).powi(2) / (2.0 * x[6] * x[6])).exp();
        let c = (1.0 - x[0] - x[1]) / x[7] * (-(y - x[4]).powi(2) / (2.0 * x[7] * x[7])).exp();
        s += k as f64 * ((a + b + c) * r).ln();
    }
    -s
}

// ---------- HS109 ----------
fn h109(x: &[f64]) -> Vec<f64> {
    let a = 50.176;
    let (b, c) = (0.25f64.sin(), 0.25f64.cos());
    let ra = 1.0 / a;
    vec![
        (x[4] * x[5] * (-x[2] - 0.25).sin()
            + x[4] * x[6] * (-x[3] - 0.25).sin()
            + 2.0 * x[4] * x[4] * b)
            * ra
            + 400.0
            - x[0],
        (x[4] * x[5] * (x[2] - 0.25).sin()
            + x[5] * x[6] * (x[2] - x[3] - 0.25).sin()
            + 2.0 * x[5] * x[5] * b)
            * ra
            + 400.0
            - x[1],
        (x[4] * x[6] * (x[3] - 0.25).sin()
            + x[5] * x[6] * (x[3] - x[2] - 0.25).sin()
            + 2.0 * x[6] * x[6] * b)
            * ra
            + 881.779,
        x[7] + (x[4] * x[5] * (-x[2] - 0.25).cos() + x[4] * x[6] * (-x[3] - 0.25).cos()
            - 2.0 * x[4] * x[4] * c)
            * ra
            + 0.7533e-3 * x[4] * x[4]
            - 200.0,
        x[8] + (x[4] * x[5] * (x[2] - 0.25).cos() + x[6] * x[5] * (x[2] - x[3] - 0.25).cos()
            - 2.0 * x[5] * x[5] * c)
            * ra
            + 0.7533e-3 * x[5] * x[5]
            - 200.0,
        (x[4] * x[6] * (x[3] - 0.25).cos() + x[5] * x[6] * (x[3] - x[2] - 0.25).cos()
            - 2.0 * x[6] * x[6] * c)
            * ra
            + 0.7533e-3 * x[6] * x[6]
            - 22.938,
    ]
}

// ---------- HS116 ----------
fn g116(x: &[f64]) -> Vec<f64> {
    let c = [
        x[2] - x[1],
        x[1] - x[0],
        1.0 - 2e-3 * (x[6] - x[7]),
        x[10] + x[11] + x[12] - 50.0,
        250.0 - x[10] - x[11] - x[12],
        x[12] - 1.262626 * x[9] + 1.231059 * x[2] * x[9],
        x[4] - 0.03475 * x[1] - 0.975 * x[1] * x[4] + 9.75e-3 * x[1] * x[1],
        x[5] - 0.03475 * x[2] - 0.975 * x[2] * x[5] + 9.75e-3 * x[2] * x[2],
        x[4] * x[6] - x[0] * x[7] - x[3] * x[6] + x[3] * x[7],
        -2e-3 * (x[1] * x[8] + x[4] * x[7] - x[0] * x[7] - x[5] * x[8]) - x[5] - x[4] + 1.0,
        x[1] * x[8] - x[2] * x[9] - x[5] * x[8] - 500.0 * (x[1] - x[5]) + x[1] * x[9],
        x[1] - 0.9 - 2e-3 * (x[1] * x[9] - x[2] * x[9]),
        x[3] - 0.03475 * x[0] - 0.975 * x[0] * x[3] + 9.75e-3 * x[0] * x[0],
        x[10] - 1.262626 * x[7] + 1.231059 * x[0] * x[7],
        x[11] - 1.262626 * x[8] + 1.231059 * x[1] * x[8],
    ];
    c.iter().map(|v| -v).collect()
}

const SQRT3: f64 = 1.7320508075688772;

pub fn fifth() -> Vec<Case> {
    vec![
        Case {
            p: Hs {
                name: "HS049",
                n: 5,
                f: |x| {
                    (x[0] - x[1]).powi(2)
                        + (x[2] - 1.0).powi(2)
                        + (x[3] - 1.0).powi(4)
                        + (x[4] - 1.0).powi(6)
                },
                g: none,
                mg: 0,
                h: |x| {
                    vec![
                        x[0] + x[1] + x[2] + 4.0 * x[3] - 7.0,
                        x[2] + 5.0 * x[4] - 6.0,
                    ]
                },
                mh: 2,
                lo: vec![-INF; 5],
                hi: vec![INF; 5],
                x0: vec![10.0, 7.0, 2.0, -3.0, 0.8],
                fstar: 0.0,
            },
            xstar: Some(vec![1.0; 5]),
        },
        Case {
            p: Hs {
                name: "HS052",
                n: 5,
                f: |x| {
                    (4.0 * x[0] - x[1]).powi(2)
                        + (x[1] + x[2] - 2.0).powi(2)
                        + (x[3] - 1.0).powi(2)
                        + (x[4] - 1.0).powi(2)
                },
                g: none,
                mg: 0,
                h: |x| vec![x[0] + 3.0 * x[1], x[2] + x[3] - 2.0 * x[4], x[1] - x[4]],
                mh: 3,
                lo: vec![-INF; 5],
                hi: vec![INF; 5],
                x0: vec![2.0; 5],
                fstar: 1859.0 / 349.0,
            },
            xstar: Some(vec![
                -33.0 / 349.0,
                11.0 / 349.0,
                180.0 / 349.0,
                -158.0 / 349.0,
                11.0 / 349.0,
            ]),
        },
        Case {
            p: Hs {
                name: "HS054",
                n: 6,
                f: |x| {
                    let v = [
                        x[0] - 1e4,
                        x[1] - 1.0,
                        x[2] - 2e6,
                        x[3] - 10.0,
                        x[4] - 1e-3,
                        x[5] - 1e8,
                    ];
                    let q = (1.5625e-8 * v[0] * v[0] + 5e-5 * v[0] * v[1] + v[1] * v[1]) / 0.96
                        + v[2] * v[2] / 4.9e13
                        + 4e-4 * v[3] * v[3]
                        + 4e2 * v[4] * v[4]
                        + 4e-18 * v[5] * v[5];
                    -(-0.5 * q).exp()
                },
                g: none,
                mg: 0,
                h: |x| vec![x[0] + 4e3 * x[1] - 1.76e4],
                mh: 1,
                lo: vec![0.0, -10.0, 0.0, 0.0, -1.0, 0.0],
                hi: vec![2e4, 10.0, 1e7, 20.0, 1.0, 2e8],
                x0: vec![6e3, 1.5, 4e6, 2.0, 3e-3, 5e7],
                fstar: -0.9080747577659853, // −exp(−27/280)
            },
            xstar: Some(vec![91600.0 / 7.0, 79.0 / 70.0, 2e6, 10.0, 1e-3, 1e8]),
        },
        Case {
            p: Hs {
                name: "HS057",
                n: 2,
                f: f057,
                g: |x| vec![-(0.49 * x[1] - x[0] * x[1] - 0.09)],
                mg: 1,
                h: none,
                mh: 0,
                lo: vec![0.4, -4.0],
                hi: vec![INF, INF],
                x0: vec![0.42, 5.0],
                fstar: 0.284596697213e-1,
            },
            xstar: Some(vec![0.419952674511, 1.28484562930]),
        },
        Case {
            p: Hs {
                name: "HS059",
                n: 2,
                f: f059,
                g: |x| {
                    vec![
                        -(x[0] * x[1] - 700.0),
                        -(x[1] - x[0] * x[0] / 125.0),
                        -((x[1] - 50.0).powi(2) - 5.0 * (x[0] - 55.0)),
                    ]
                },
                mg: 3,
                h: none,
                mh: 0,
                lo: vec![0.0, 0.0],
                hi: vec![75.0, 65.0],
                x0: vec![90.0, 10.0],
                fstar: -7.80422632408,
            },
            xstar: Some(vec![13.5501042366, 51.6601812877]),
        },
        Case {
            p: Hs {
                name: "HS064",
                n: 3,
                f: |x| {
                    5.0 * x[0]
                        + 50000.0 / x[0]
                        + 20.0 * x[1]
                        + 72000.0 / x[1]
                        + 10.0 * x[2]
                        + 144000.0 / x[2]
                },
                g: |x| vec![4.0 / x[0] + 32.0 / x[1] + 120.0 / x[2] - 1.0],
                mg: 1,
                h: none,
                mh: 0,
                lo: vec![1e-5; 3],
                hi: vec![INF; 3],
                x0: vec![1.0; 3],
                fstar: 6299.842428,
            },
            xstar: Some(vec![108.7347175, 85.12613942, 204.3247078]),
        },
        Case {
            p: Hs {
                name: "HS068",
                n: 4,
                f: |x| f06x(x, 1e-4, 1.0, 24.0),
                g: none,
                mg: 0,
                h: |x| h06x(x, 24.0),
                mh: 2,
                lo: vec![1e-4, 0.0, 0.0, 0.0],
                hi: vec![100.0, 100.0, 2.0, 2.0],
                x0: vec![1.0; 4],
                fstar: -0.920425020704,
            },
            xstar: Some(vec![
                0.678587452312e-1,
                0.364617174165e1,
                0.266175189694e-3,
                0.894862212037,
            ]),
        },
        Case {
            p: Hs {
                name: "HS069",
                n: 4,
                f: |x| f06x(x, 0.1, 1000.0, 4.0),
                g: none,
                mg: 0,
                h: |x| h06x(x, 4.0),
                mh: 2,
                lo: vec![1e-4, 0.0, 0.0, 0.0],
                hi: vec![100.0, 100.0, 2.0, 2.0],
                x0: vec![1.0; 4],
                fstar: -0.956712887064e3,
            },
            xstar: Some(vec![
                0.293714180830e-1,
                0.119025343488e1,
                0.233946796758,
                0.791667815694,
            ]),
        },
        Case {
            p: Hs {
                name: "HS070",
                n: 4,
                f: f070,
                g: |x| vec![-(x[2] + (1.0 - x[2]) * x[3])],
                mg: 1,
                h: none,
                mh: 0,
                lo: vec![1e-5; 4],
                hi: vec![100.0, 100.0, 1.0, 100.0],
                x0: vec![2.0, 4.0, 0.04, 2.0],
                fstar: 0.749846356143e-2,
            },
            xstar: Some(vec![
                12.2769537557,
                4.63178796886,
                0.312862470961,
                2.02929031570,
            ]),
        },
        Case {
            p: Hs {
                name: "HS097",
                n: 6,
                f: |x| {
                    4.3 * x[0] + 31.8 * x[1] + 63.3 * x[2] + 15.8 * x[3] + 68.5 * x[4] + 4.7 * x[5]
                },
                g: |x| g09x(x, [32.97, 25.12, -29.08, -78.02]),
                mg: 4,
                h: none,
                mh: 0,
                lo: vec![0.0; 6],
                hi: vec![0.31, 0.046, 0.068, 0.042, 0.028, 0.0134],
                x0: vec![0.0; 6],
                fstar: 3.1358091,
            },
            xstar: Some(vec![0.2685649, 0.0, 0.0, 0.0, 0.028, 0.0134]),
        },
        Case {
            p: Hs {
                name: "HS102",
                n: 7,
                f: |x| f10x(x, 0.125),
                g: |x| g10x(x, 0.125),
                mg: 6,
                h: none,
                mh: 0,
                lo: vec![0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.01],
                hi: vec![10.0; 7],
                x0: vec![6.0; 7],
                fstar: 0.911880571336e3,
            },
            xstar: Some(vec![
                3.89625319099,
                0.809358760118,
                2.66438599373,
                4.30091287458,
                0.853554935267,
                1.09528744459,
                0.0273104596581,
            ]),
        },
        Case {
            p: Hs {
                name: "HS103",
                n: 7,
                f: |x| f10x(x, 0.5),
                g: |x| g10x(x, 0.5),
                mg: 6,
                h: none,
                mh: 0,
                lo: vec![0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.01],
                hi: vec![10.0; 7],
                x0: vec![6.0; 7],
                fstar: 0.543667958424e3,
            },
            xstar: Some(vec![
                4.39410451026,
                0.854468738817,
                2.84323031380,
                3.39997866779,
                0.722926133025,
                0.870406381840,
                0.0246388263302,
            ]),
        },
        Case {
            p: Hs {
                name: "HS105",
                n: 8,
                f: f105,
                g: |x| vec![x[0] + x[1] - 1.0],
                mg: 1,
                h: none,
                mh: 0,
                lo: vec![1e-3, 1e-3, 100.0, 130.0, 170.0, 5.0, 5.0, 5.0],
                hi: vec![0.499, 0.499, 180.0, 210.0, 240.0, 25.0, 25.0, 25.0],
                x0: vec![0.1, 0.2, 100.0, 125.0, 175.0, 11.2, 13.2, 15.8],
                fstar: 0.113841623960e4,
            },
            xstar: Some(vec![
                0.412892753597,
                0.403352658261,
                0.131261311486e3,
                0.164313514476e3,
                0.217422221771e3,
                0.122801780396e2,
                0.157716989473e2,
                0.207468249193e2,
            ]),
        },
        Case {
            p: Hs {
                name: "HS109",
                n: 9,
                f: |x| 3.0 * x[0] + 1e-6 * x[0].powi(3) + 0.522074e-6 * x[1].powi(3) + 2.0 * x[1],
                g: |x| {
                    vec![
                        -(x[3] - x[2] + 0.55),
                        -(x[2] - x[3] + 0.55),
                        -(2.25e6 - x[0] * x[0] - x[7] * x[7]),
                        -(2.25e6 - x[1] * x[1] - x[8] * x[8]),
                    ]
                },
                mg: 4,
                h: h109,
                mh: 6,
                lo: vec![0.0, 0.0, -0.55, -0.55, 196.0, 196.0, 196.0, -400.0, -400.0],
                hi: vec![INF, INF, 0.55, 0.55, 252.0, 252.0, 252.0, 800.0, 800.0],
                x0: vec![0.0; 9],
                fstar: 0.536206927538e4,
            },
            xstar: Some(vec![
                674.888100445,
                1134.17039470,
                0.133569060261,
                -0.371152592466,
                252.0,
                252.0,
                201.464535316,
                426.660777226,
                368.494083867,
            ]),
        },
        Case {
            p: Hs {
                name: "HS116",
                n: 13,
                f: |x| x[10] + x[11] + x[12],
                g: g116,
                mg: 15,
                h: none,
                mh: 0,
                lo: vec![
                    0.1, 0.1, 0.1, 1e-4, 0.1, 0.1, 0.1, 0.1, 500.0, 0.1, 1.0, 1e-4, 1e-4,
                ],
                hi: vec![
                    1.0, 1.0, 1.0, 0.1, 0.9, 0.9, 1000.0, 1000.0, 1000.0, 500.0, 150.0, 150.0,
                    150.0,
                ],
                x0: vec![
                    0.5, 0.8, 0.9, 0.1, 0.14, 0.5, 489.0, 80.0, 650.0, 450.0, 150.0, 150.0, 150.0,
                ],
                fstar: 0.975884089805e2,
            },
            xstar: Some(vec![
                0.803770278595,
                0.899986033670,
                0.970972419495,
                0.999995162129e-1,
                0.190815447786,
                0.460571745738,
                0.574080310673e3,
                0.740804261398e2,
                0.500016155317e3,
                0.999999999985e-1,
                0.202341325935e2,
                0.773475459898e2,
                0.673039736648e-2,
            ]),
        },
        Case {
            p: Hs {
                name: "TP225",
                n: 2,
                f: |x| x[0] * x[0] + x[1] * x[1],
                // HS023's function and rows, without its bounds.
                g: hs023_rows,
                mg: 5,
                h: none,
                mh: 0,
                lo: vec![-INF; 2],
                hi: vec![INF; 2],
                x0: vec![3.0, 1.0],
                fstar: 2.0,
            },
            xstar: Some(vec![1.0, 1.0]),
        },
        Case {
            p: Hs {
                name: "TP232",
                n: 2,
                f: |x| -(9.0 - (x[0] - 3.0).powi(2)) * x[1].powi(3) / (27.0 * SQRT3),
                g: |x| {
                    vec![
                        -(x[0] / SQRT3 - x[1]),
                        -(x[0] + SQRT3 * x[1]),
                        -(6.0 - x[0] - SQRT3 * x[1]),
                    ]
                },
                mg: 3,
                h: none,
                mh: 0,
                lo: vec![0.0; 2],
                hi: vec![INF; 2],
                x0: vec![2.0, 0.5],
                fstar: -1.0,
            },
            xstar: Some(vec![3.0, SQRT3]),
        },
        Case {
            p: Hs {
                name: "TP263",
                n: 4,
                f: |x| -x[0],
                g: |x| vec![-(x[1] - x[0].powi(3)), -(x[0] * x[0] - x[1])],
                mg: 2,
                h: |x| {
                    vec![
                        x[1] - x[0].powi(3) - x[2] * x[2],
                        x[0] * x[0] - x[1] - x[3] * x[3],
                    ]
                },
                mh: 2,
                lo: vec![-INF; 4],
                hi: vec![INF; 4],
                x0: vec![10.0; 4],
                fstar: -1.0,
            },
            xstar: Some(vec![1.0, 1.0, 0.0, 0.0]),
        },
        Case {
            p: Hs {
                name: "TP325",
                n: 2,
                f: |x| x[0] * x[0] + x[1],
                g: |x| vec![-(-(x[0] + x[1]) + 1.0), -(-(x[0] + x[1] * x[1]) + 1.0)],
                mg: 2,
                h: |x| vec![x[0] * x[0] + x[1] * x[1] - 9.0],
                mh: 1,
                lo: vec![-INF; 2],
                hi: vec![INF; 2],
                x0: vec![-3.0, 0.0],
                fstar: 3.7913414,
            },
            xstar: Some(vec![-2.3722813, -1.8363772]),
        },
        Case {
            p: Hs {
                name: "TP337",
                n: 3,
                f: |x| 9.0 * x[0] * x[0] + x[1] * x[1] + 9.0 * x[2] * x[2],
                g: |x| vec![-(x[0] * x[1] - 1.0)],
                mg: 1,
                h: none,
                mh: 0,
                lo: vec![-INF, 1.0, -INF],
                hi: vec![INF, INF, 1.0],
                x0: vec![1.0; 3],
                fstar: 6.0,
            },
            xstar: Some(vec![0.57735194, 1.7320458, -0.20256839e-5]),
        },
    ]
}

/// Published values of f at the start where the book prints them (the
/// formulation's check where x* alone would not tell the variants apart).
pub const F_AT_START: [(&str, f64); 3] = [
    ("HS068", -0.2618407),
    ("HS069", -631.3525),
    ("HS070", 0.9818596),
];
