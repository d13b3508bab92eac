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
    let padded = sqp.minimize(&Padded { padding: 200 }, &x0, &mut []);
    assert_eq!(plain.status, Status::Converged, "{plain:?}");
    // Bit for bit: the same QPs were solved.
    assert_eq!(plain.x, padded.x);
    assert_eq!(plain.iterations, padded.iterations);
    assert_eq!(plain.lambda_g[..], padded.lambda_g[..2]);
    assert!(padded.lambda_g[2..].iter().all(|&l| l == 0.0));
    // The optimum is on x₀ + x₁ = 2 (the unconstrained minimiser violates it).
    assert!(
        (plain.x[0] + plain.x[1] - 2.0).abs() < 1e-8,
        "{:?}",
        plain.x
    );
}
