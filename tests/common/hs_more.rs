//! A second Hock–Schittkowski set, held out from the solvers' development
//! (added after both solvers were written and never tuned on): 26 problems
//! of 2–15 variables with bounds, curved inequalities and equalities, their
//! published starts and optima (Hock & Schittkowski 1981; Schittkowski
//! 1987 for HS100, HS113 and HS118).

use super::hs::{none, Hs, INF};

/// Local solutions the published starts lead to, besides the published
/// optimum: HS002 from (−2, 1) descends on the branch x₁ < 0 of the bound
/// x₂ = 1.5; HS016's start is outside the box and its projection lies in
/// the basin of the corner x₁ = −0.5, x₂ = √0.5.
pub const LOCAL_SOLUTIONS: [(&str, f64); 2] = [("HS002", 4.941229318), ("HS016", 23.144660941)];

/// HS118's objective: five separable quadratics in triples of x.
fn f118(x: &[f64]) -> f64 {
    (0..5)
        .map(|k| {
            let (a, b, c) = (x[3 * k], x[3 * k + 1], x[3 * k + 2]);
            2.3 * a + 1e-4 * a * a + 1.7 * b + 1e-4 * b * b + 2.2 * c + 1.5e-4 * c * c
        })
        .sum()
}

/// HS118's 29 linear rows: ramp limits between consecutive triples (two
/// sides each) and a demand per triple.
fn g118(x: &[f64]) -> Vec<f64> {
    let mut g = Vec::with_capacity(29);
    for j in 1..5 {
        for (i, top) in [13.0, 14.0, 13.0].into_iter().enumerate() {
            let d = x[3 * j + i] - x[3 * j + i - 3] + 7.0;
            g.push(-d);
            g.push(d - top);
        }
    }
    for (k, demand) in [60.0, 50.0, 70.0, 85.0, 100.0].into_iter().enumerate() {
        g.push(demand - (x[3 * k] + x[3 * k + 1] + x[3 * k + 2]));
    }
    g
}

pub fn held_out() -> Vec<Hs> {
    vec![
        Hs {
            name: "HS002",
            n: 2,
            f: |x| 100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2),
            g: none,
            mg: 0,
            h: none,
            mh: 0,
            lo: vec![-INF, 1.5],
            hi: vec![INF, INF],
            x0: vec![-2.0, 1.0],
            fstar: 0.0504261879,
        },
        Hs {
            name: "HS003",
            n: 2,
            f: |x| x[1] + 1e-5 * (x[1] - x[0]).powi(2),
            g: none,
            mg: 0,
            h: none,
            mh: 0,
            lo: vec![-INF, 0.0],
            hi: vec![INF, INF],
            x0: vec![10.0, 1.0],
            fstar: 0.0,
        },
        Hs {
            name: "HS004",
            n: 2,
            f: |x| (x[0] + 1.0).powi(3) / 3.0 + x[1],
            g: none,
            mg: 0,
            h: none,
            mh: 0,
            lo: vec![1.0, 0.0],
            hi: vec![INF, INF],
            x0: vec![1.125, 0.125],
            fstar: 8.0 / 3.0,
        },
        Hs {
            name: "HS005",
            n: 2,
            f: |x| (x[0] + x[1]).sin() + (x[0] - x[1]).powi(2) - 1.5 * x[0] + 2.5 * x[1] + 1.0,
            g: none,
            mg: 0,
            h: none,
            mh: 0,
            lo: vec![-1.5, -3.0],
            hi: vec![4.0, 3.0],
            x0: vec![0.0, 0.0],
            fstar: -3f64.sqrt() / 2.0 - std::f64::consts::PI / 3.0,
        },
        Hs {
            name: "HS014",
            n: 2,
            f: |x| (x[0] - 2.0).powi(2) + (x[1] - 1.0).powi(2),
            g: |x| vec![-(-x[0] * x[0] / 4.0 - x[1] * x[1] + 1.0)],
            mg: 1,
            h: |x| vec![x[0] - 2.0 * x[1] + 1.0],
            mh: 1,
            lo: vec![-INF; 2],
            hi: vec![INF; 2],
            x0: vec![2.0, 2.0],
            fstar: 9.0 - 2.875 * 7f64.sqrt(),
        },
        Hs {
            name: "HS015",
            n: 2,
            f: |x| 100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2),
            g: |x| vec![-(x[0] * x[1] - 1.0), -(x[0] + x[1] * x[1])],
            mg: 2,
            h: none,
            mh: 0,
            lo: vec![-INF; 2],
            hi: vec![0.5, INF],
            x0: vec![-2.0, 1.0],
            fstar: 306.5,
        },
        Hs {
            name: "HS016",
            n: 2,
            f: |x| 100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2),
            g: |x| vec![-(x[0] + x[1] * x[1]), -(x[0] * x[0] + x[1])],
            mg: 2,
            h: none,
            mh: 0,
            lo: vec![-0.5, -INF],
            hi: vec![0.5, 1.0],
            x0: vec![-2.0, 1.0],
            fstar: 0.25,
        },
        Hs {
            name: "HS018",
            n: 2,
            f: |x| 0.01 * x[0] * x[0] + x[1] * x[1],
            g: |x| vec![-(x[0] * x[1] - 25.0), -(x[0] * x[0] + x[1] * x[1] - 25.0)],
            mg: 2,
            h: none,
            mh: 0,
            lo: vec![2.0, 0.0],
            hi: vec![50.0, 50.0],
            x0: vec![2.0, 2.0],
            fstar: 5.0,
        },
        Hs {
            name: "HS022",
            n: 2,
            f: |x| (x[0] - 2.0).powi(2) + (x[1] - 1.0).powi(2),
            g: |x| vec![-(-x[0] - x[1] + 2.0), -(-x[0] * x[0] + x[1])],
            mg: 2,
            h: none,
            mh: 0,
            lo: vec![-INF; 2],
            hi: vec![INF; 2],
            x0: vec![2.0, 2.0],
            fstar: 1.0,
        },
        Hs {
            name: "HS023",
            n: 2,
            f: |x| x[0] * x[0] + x[1] * x[1],
            g: hs023_rows,
            mg: 5,
            h: none,
            mh: 0,
            lo: vec![-50.0; 2],
            hi: vec![50.0; 2],
            x0: vec![3.0, 1.0],
            fstar: 2.0,
        },
        Hs {
            name: "HS024",
            n: 2,
            f: |x| ((x[0] - 3.0).powi(2) - 9.0) * x[1].powi(3) / (27.0 * 3f64.sqrt()),
            g: |x| {
                let s = 3f64.sqrt();
                vec![
                    -(x[0] / s - x[1]),
                    -(x[0] + s * x[1]),
                    -(-x[0] - s * x[1] + 6.0),
                ]
            },
            mg: 3,
            h: none,
            mh: 0,
            lo: vec![0.0; 2],
            hi: vec![INF; 2],
            x0: vec![1.0, 0.5],
            fstar: -1.0,
        },
        Hs {
            name: "HS026",
            n: 3,
            f: |x| (x[0] - x[1]).powi(2) + (x[1] - x[2]).powi(4),
            g: none,
            mg: 0,
            h: |x| vec![(1.0 + x[1] * x[1]) * x[0] + x[2].powi(4) - 3.0],
            mh: 1,
            lo: vec![-INF; 3],
            hi: vec![INF; 3],
            x0: vec![-2.6, 2.0, 2.0],
            fstar: 0.0,
        },
        Hs {
            name: "HS027",
            n: 3,
            f: |x| 0.01 * (x[0] - 1.0).powi(2) + (x[1] - x[0] * x[0]).powi(2),
            g: none,
            mg: 0,
            h: |x| vec![x[0] + x[2] * x[2] + 1.0],
            mh: 1,
            lo: vec![-INF; 3],
            hi: vec![INF; 3],
            x0: vec![2.0, 2.0, 2.0],
            fstar: 0.04,
        },
        Hs {
            name: "HS029",
            n: 3,
            f: |x| -x[0] * x[1] * x[2],
            g: |x| vec![-(-x[0] * x[0] - 2.0 * x[1] * x[1] - 4.0 * x[2] * x[2] + 48.0)],
            mg: 1,
            h: none,
            mh: 0,
            lo: vec![-INF; 3],
            hi: vec![INF; 3],
            x0: vec![1.0, 1.0, 1.0],
            fstar: -16.0 * 2f64.sqrt(),
        },
        Hs {
            name: "HS032",
            n: 3,
            f: |x| (x[0] + 3.0 * x[1] + x[2]).powi(2) + 4.0 * (x[0] - x[1]).powi(2),
            g: |x| vec![-(6.0 * x[1] + 4.0 * x[2] - x[0].powi(3) - 3.0)],
            mg: 1,
            h: |x| vec![1.0 - x[0] - x[1] - x[2]],
            mh: 1,
            lo: vec![0.0; 3],
            hi: vec![INF; 3],
            x0: vec![0.1, 0.7, 0.2],
            fstar: 1.0,
        },
        Hs {
            name: "HS033",
            n: 3,
            f: |x| (x[0] - 1.0) * (x[0] - 2.0) * (x[0] - 3.0) + x[2],
            g: |x| {
                vec![
                    -(x[2] * x[2] - x[0] * x[0] - x[1] * x[1]),
                    -(x[0] * x[0] + x[1] * x[1] + x[2] * x[2] - 4.0),
                ]
            },
            mg: 2,
            h: none,
            mh: 0,
            lo: vec![0.0; 3],
            hi: vec![INF, INF, 5.0],
            x0: vec![0.0, 0.0, 3.0],
            fstar: 2f64.sqrt() - 6.0,
        },
        Hs {
            name: "HS034",
            n: 3,
            f: |x| -x[0],
            g: |x| vec![-(x[1] - x[0].exp()), -(x[2] - x[1].exp())],
            mg: 2,
            h: none,
            mh: 0,
            lo: vec![0.0; 3],
            hi: vec![100.0, 100.0, 10.0],
            x0: vec![0.0, 1.05, 2.9],
            fstar: -(10f64.ln().ln()),
        },
        Hs {
            name: "HS039",
            n: 4,
            f: |x| -x[0],
            g: none,
            mg: 0,
            h: |x| {
                vec![
                    x[1] - x[0].powi(3) - x[2] * x[2],
                    x[0] * x[0] - x[1] - x[3] * x[3],
                ]
            },
            mh: 2,
            lo: vec![-INF; 4],
            hi: vec![INF; 4],
            x0: vec![2.0; 4],
            fstar: -1.0,
        },
        Hs {
            name: "HS040",
            n: 4,
            f: |x| -x[0] * x[1] * x[2] * x[3],
            g: none,
            mg: 0,
            h: |x| {
                vec![
                    x[0].powi(3) + x[1] * x[1] - 1.0,
                    x[0] * x[0] * x[3] - x[2],
                    x[3] * x[3] - x[1],
                ]
            },
            mh: 3,
            lo: vec![-INF; 4],
            hi: vec![INF; 4],
            x0: vec![0.8; 4],
            fstar: -0.25,
        },
        Hs {
            name: "HS042",
            n: 4,
            f: |x| {
                (x[0] - 1.0).powi(2)
                    + (x[1] - 2.0).powi(2)
                    + (x[2] - 3.0).powi(2)
                    + (x[3] - 4.0).powi(2)
            },
            g: none,
            mg: 0,
            h: |x| vec![x[0] - 2.0, x[2] * x[2] + x[3] * x[3] - 2.0],
            mh: 2,
            lo: vec![-INF; 4],
            hi: vec![INF; 4],
            x0: vec![1.0; 4],
            fstar: 28.0 - 10.0 * 2f64.sqrt(),
        },
        Hs {
            name: "HS046",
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
                    x[0] * x[0] * x[3] + (x[3] - x[4]).sin() - 1.0,
                    x[1] + x[2].powi(4) * x[3] * x[3] - 2.0,
                ]
            },
            mh: 2,
            lo: vec![-INF; 5],
            hi: vec![INF; 5],
            x0: vec![0.5 * 2f64.sqrt(), 1.75, 0.5, 2.0, 2.0],
            fstar: 0.0,
        },
        Hs {
            name: "HS065",
            n: 3,
            f: |x| {
                (x[0] - x[1]).powi(2) + (x[0] + x[1] - 10.0).powi(2) / 9.0 + (x[2] - 5.0).powi(2)
            },
            g: |x| vec![-(48.0 - x[0] * x[0] - x[1] * x[1] - x[2] * x[2])],
            mg: 1,
            h: none,
            mh: 0,
            lo: vec![-4.5, -4.5, -5.0],
            hi: vec![4.5, 4.5, 5.0],
            x0: vec![-5.0, 5.0, 0.0],
            fstar: 0.9535288567,
        },
        Hs {
            name: "HS066",
            n: 3,
            f: |x| 0.2 * x[2] - 0.8 * x[0],
            g: |x| vec![-(x[1] - x[0].exp()), -(x[2] - x[1].exp())],
            mg: 2,
            h: none,
            mh: 0,
            lo: vec![0.0; 3],
            hi: vec![100.0, 100.0, 10.0],
            x0: vec![0.0, 1.05, 2.9],
            fstar: 0.5181632741,
        },
        Hs {
            name: "HS100",
            n: 7,
            f: |x| {
                (x[0] - 10.0).powi(2)
                    + 5.0 * (x[1] - 12.0).powi(2)
                    + x[2].powi(4)
                    + 3.0 * (x[3] - 11.0).powi(2)
                    + 10.0 * x[4].powi(6)
                    + 7.0 * x[5] * x[5]
                    + x[6].powi(4)
                    - 4.0 * x[5] * x[6]
                    - 10.0 * x[5]
                    - 8.0 * x[6]
            },
            g: |x| {
                vec![
                    -(127.0
                        - 2.0 * x[0] * x[0]
                        - 3.0 * x[1].powi(4)
                        - x[2]
                        - 4.0 * x[3] * x[3]
                        - 5.0 * x[4]),
                    -(282.0 - 7.0 * x[0] - 3.0 * x[1] - 10.0 * x[2] * x[2] - x[3] + x[4]),
                    -(196.0 - 23.0 * x[0] - x[1] * x[1] - 6.0 * x[5] * x[5] + 8.0 * x[6]),
                    -(-4.0 * x[0] * x[0] - x[1] * x[1] + 3.0 * x[0] * x[1]
                        - 2.0 * x[2] * x[2]
                        - 5.0 * x[5]
                        + 11.0 * x[6]),
                ]
            },
            mg: 4,
            h: none,
            mh: 0,
            lo: vec![-INF; 7],
            hi: vec![INF; 7],
            x0: vec![1.0, 2.0, 0.0, 4.0, 0.0, 1.0, 1.0],
            fstar: 680.6300573,
        },
        Hs {
            name: "HS113",
            n: 10,
            f: |x| {
                x[0] * x[0] + x[1] * x[1] + x[0] * x[1] - 14.0 * x[0] - 16.0 * x[1]
                    + (x[2] - 10.0).powi(2)
                    + 4.0 * (x[3] - 5.0).powi(2)
                    + (x[4] - 3.0).powi(2)
                    + 2.0 * (x[5] - 1.0).powi(2)
                    + 5.0 * x[6] * x[6]
                    + 7.0 * (x[7] - 11.0).powi(2)
                    + 2.0 * (x[8] - 10.0).powi(2)
                    + (x[9] - 7.0).powi(2)
                    + 45.0
            },
            g: |x| {
                vec![
                    -(105.0 - 4.0 * x[0] - 5.0 * x[1] + 3.0 * x[6] - 9.0 * x[7]),
                    -(-10.0 * x[0] + 8.0 * x[1] + 17.0 * x[6] - 2.0 * x[7]),
                    -(8.0 * x[0] - 2.0 * x[1] - 5.0 * x[8] + 2.0 * x[9] + 12.0),
                    -(-3.0 * (x[0] - 2.0).powi(2) - 4.0 * (x[1] - 3.0).powi(2) - 2.0 * x[2] * x[2]
                        + 7.0 * x[3]
                        + 120.0),
                    -(-5.0 * x[0] * x[0] - 8.0 * x[1] - (x[2] - 6.0).powi(2) + 2.0 * x[3] + 40.0),
                    -(-0.5 * (x[0] - 8.0).powi(2) - 2.0 * (x[1] - 4.0).powi(2) - 3.0 * x[4] * x[4]
                        + x[5]
                        + 30.0),
                    -(-x[0] * x[0] - 2.0 * (x[1] - 2.0).powi(2) + 2.0 * x[0] * x[1] - 14.0 * x[4]
                        + 6.0 * x[5]),
                    -(3.0 * x[0] - 6.0 * x[1] - 12.0 * (x[8] - 8.0).powi(2) + 7.0 * x[9]),
                ]
            },
            mg: 8,
            h: none,
            mh: 0,
            lo: vec![-INF; 10],
            hi: vec![INF; 10],
            x0: vec![2.0, 3.0, 5.0, 5.0, 1.0, 2.0, 7.0, 3.0, 6.0, 10.0],
            fstar: 24.3062091,
        },
        Hs {
            name: "HS118",
            n: 15,
            f: f118,
            g: g118,
            mg: 29,
            h: none,
            mh: 0,
            lo: [8.0, 43.0, 3.0].into_iter().chain([0.0; 12]).collect(),
            hi: [21.0, 57.0, 16.0]
                .into_iter()
                .chain([90.0, 120.0, 60.0].repeat(4))
                .collect(),
            x0: [20.0, 55.0, 15.0]
                .into_iter()
                .chain([20.0, 60.0, 20.0].repeat(4))
                .collect(),
            fstar: 664.82045,
        },
    ]
}

/// HS023's five inequality rows (TP225 has the same without bounds).
pub fn hs023_rows(x: &[f64]) -> Vec<f64> {
    vec![
        -(x[0] + x[1] - 1.0),
        -(x[0] * x[0] + x[1] * x[1] - 1.0),
        -(9.0 * x[0] * x[0] + x[1] * x[1] - 9.0),
        -(x[0] * x[0] - x[1]),
        -(x[1] * x[1] - x[0]),
    ]
}
