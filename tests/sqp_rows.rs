//! Rows that no step in the trust box can violate are left out of SQP's
//! direction QP (a design has a row per window of every time maximum,
//! most far from their limits): padding a problem with such rows must not
//! change the run at all.

use slewgear::opt::{EvalError, Evaluation, NlpProblem, Sqp, SqpSettings, Status};

/// min (x₀ − 1)² + (x₁ − 2)² + x₀x₁/4 s.t. x₀ + x₁ ≤ 2, x₀² ≤ 3 on
/// [−10, 10]², plus `padding` rows (x₀ − 50 − k)/10 ≤ 0 that hold by at
/// least 4 everywhere in the box.
struct Padded {
    padding: usize,
}

impl NlpProblem for Padded {
    fn num_vars(&self) -> usize {
        2
    }
    fn num_ineq(&self) -> usize {
        2 + self.padding
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-10.0; 2], vec![10.0; 2])
    }
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        let mut g = vec![x[0] + x[1] - 2.0, x[0] * x[0] - 3.0];
        g.extend((0..self.padding).map(|k| (x[0] - 50.0 - k as f64) / 10.0));
        Ok(Evaluation {
            f: (x[0] - 1.0).powi(2) + (x[1] - 2.0).powi(2) + 0.25 * x[0] * x[1],
            g,
            h: vec![],
        })
    }
}

#[test]
fn rows_that_cannot_bind_do_not_change_the_run() {
    let sqp = Sqp::new(SqpSettings::builder().build().unwrap()).unwrap();
    let x0 = [-3.0, 4.0];
    let plain = sqp.minimize(&Padded { padding: 0 }, &x0, &mut []);
    assert_eq!(plain.status, Status::Converged, "{plain:?}");
    // Below the working set's row count (64) the QPs are solved whole:
    // bit for bit the same QPs.
    let padded = sqp.minimize(&Padded { padding: 40 }, &x0, &mut []);
    assert_eq!(plain.x, padded.x);
    assert_eq!(plain.iterations, padded.iterations);
    assert_eq!(plain.lambda_g[..], padded.lambda_g[..2]);
    assert!(padded.lambda_g[2..].iter().all(|&l| l == 0.0));
    // Above it, on a working set: the same QPs but for Clarabel's
    // round-off, so the same optimum to the KKT test's resolution.
    let padded = sqp.minimize(&Padded { padding: 200 }, &x0, &mut []);
    assert_eq!(padded.status, Status::Converged, "{padded:?}");
    for (a, b) in padded.x.iter().zip(&plain.x) {
        assert!((a - b).abs() <= 1e-7, "{:?} vs {:?}", padded.x, plain.x);
    }
    assert!(padded.lambda_g[2..].iter().all(|&l| l == 0.0));
    // The optimum is on x₀ + x₁ = 2 (the unconstrained minimiser violates it).
    assert!(
        (plain.x[0] + plain.x[1] - 2.0).abs() < 1e-8,
        "{:?}",
        plain.x
    );
}

/// min −(x₀ + x₁) over the polygon of 360 tangent rows
/// x₀ cos θₖ + x₁ sin θₖ ≤ 1 (θₖ = k°) in [−10, 10]², from the centre.
/// Every row can bind inside the box, and none is near its limit at the
/// start: the direction QP's working set begins empty and must take in
/// each row its answer violates, else the run steps out of the polygon.
struct Polygon;

impl NlpProblem for Polygon {
    fn num_vars(&self) -> usize {
        2
    }
    fn num_ineq(&self) -> usize {
        360
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-10.0; 2], vec![10.0; 2])
    }
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        let g = (0..360)
            .map(|k| {
                let t = (k as f64).to_radians();
                x[0] * t.cos() + x[1] * t.sin() - 1.0
            })
            .collect();
        Ok(Evaluation {
            f: -(x[0] + x[1]),
            g,
            h: vec![],
        })
    }
}

#[test]
fn rows_outside_the_working_set_are_taken_in_when_the_step_violates_them() {
    let sqp = Sqp::new(SqpSettings::builder().build().unwrap()).unwrap();
    let r = sqp.minimize(&Polygon, &[0.0, 0.0], &mut []);
    assert_eq!(r.status, Status::Converged, "{r:?}");
    // The vertex on the 45° row: x = (1, 1)/√2, its multiplier √2 (the
    // gradient (−1, −1) against the row's (cos 45°, sin 45°)); the
    // tolerances are the KKT test's 1e-7 with margin.
    let v = std::f64::consts::FRAC_1_SQRT_2;
    assert!(
        (r.x[0] - v).abs() < 1e-6 && (r.x[1] - v).abs() < 1e-6,
        "{:?}",
        r.x
    );
    assert!(r.max_violation <= 1e-8, "violation {}", r.max_violation);
    assert!(
        (r.lambda_g[45] - std::f64::consts::SQRT_2).abs() < 1e-6,
        "λ₄₅ = {}",
        r.lambda_g[45]
    );
    let others: f64 = (0..360)
        .filter(|&k| k != 45)
        .map(|k| r.lambda_g[k].abs())
        .sum();
    assert!(others < 1e-6, "other multipliers sum to {others}");
}
