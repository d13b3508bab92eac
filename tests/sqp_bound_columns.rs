//! SQP keeps the Jacobian column of a variable its bound holds (a design's
//! gains sit on their bounds for most of a run) for a few steps instead of
//! differencing it every iteration, and differences it afresh before the
//! test that ends the run.

use slewgear::opt::{EvalError, Evaluation, NlpProblem, Sqp, SqpSettings, Status};
use std::sync::Mutex;

/// A mild Rosenbrock valley in (x, w), a variable y ≥ 0 on its bound
/// until x passes 0.5 (∂f/∂y = 2(y − x + 0.5)), and z ≥ 0 held on its
/// bound all through (∂f/∂z = 2). Optimum x = w = 1, y = 0.5, z = 0,
/// f = 0. Every evaluated point is recorded.
struct HeldAndFreed {
    points: Mutex<Vec<Vec<f64>>>,
}

impl NlpProblem for HeldAndFreed {
    fn num_vars(&self) -> usize {
        4
    }
    fn num_ineq(&self) -> usize {
        0
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-5.0, -5.0, 0.0, 0.0], vec![5.0, 5.0, 5.0, 5.0])
    }
    /// Differences step 1e-6·max(|xⱼ|, 1).
    fn noise(&self) -> Option<f64> {
        Some(1e-12)
    }
    fn evaluate(&self, v: &[f64]) -> Result<Evaluation, EvalError> {
        self.points.lock().unwrap().push(v.to_vec());
        let (x, w, y, z) = (v[0], v[1], v[2], v[3]);
        Ok(Evaluation {
            f: 10.0 * (w - x * x).powi(2) + (1.0 - x).powi(2) + (y - x + 0.5).powi(2) + 2.0 * z,
            g: vec![],
            h: vec![],
        })
    }
}

#[test]
fn a_column_its_bound_holds_is_kept_and_differenced_again_before_the_end() {
    // The design runs' KKT tolerance (1e-5); twelve starts across the
    // valley, y and z on their bounds.
    let sqp = Sqp::new(SqpSettings::builder().kkt_tolerance(1e-5).build().unwrap()).unwrap();
    let (mut probes, mut iterations) = (0, 0);
    for k in 0..12 {
        let x0 = [
            -2.0 + 4.0 * (k * 5 % 12) as f64 / 12.0,
            -1.0 + 0.25 * k as f64,
            0.0,
            0.0,
        ];
        let p = HeldAndFreed {
            points: Mutex::new(Vec::new()),
        };
        let r = sqp.minimize(&p, &x0, &mut []);
        assert_eq!(r.status, Status::Converged, "from {x0:?}: {r:?}");
        // The optimum to what a KKT residual of 1e-5 (scaled by |f(x₀)|)
        // leaves of a valley: y had to leave its bound, z to stay on it.
        for (got, want) in r.x.iter().zip([1.0, 1.0, 0.5, 0.0]) {
            assert!((got - want).abs() < 5e-3, "from {x0:?}: x = {:?}", r.x);
        }
        let points = p.points.lock().unwrap();
        // z's differences are the points with z off its bound (by the
        // step, 1e-6); trial points keep z on it.
        let z_probes: Vec<&Vec<f64>> = points.iter().filter(|q| q[3] > 5e-7).collect();
        // The converged test rested on a fresh column of z: z was
        // differenced at the final point itself.
        assert!(
            z_probes.iter().any(|q| q[..3] == r.x[..3]),
            "from {x0:?}: z was not differenced at the final point {:?}",
            r.x
        );
        probes += z_probes.len();
        iterations += r.iterations;
    }
    // One difference of z per iteration (and the start's) without the
    // rule; with it at most one in KEPT_MAX + 1 = 4 accepted steps, plus
    // the start's and the final test's.
    assert!(
        probes <= iterations / 4 + 2 * 12 + 12,
        "{probes} differences of z in {iterations} iterations"
    );
}
