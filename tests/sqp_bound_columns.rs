//! SQP keeps the Jacobian column of a variable its bound holds (a design's
//! gains sit on their bounds for most of a run) for a few steps instead of
//! differencing it every iteration, and differences it afresh before the
//! test that ends the run.

use slewgear::opt::{EvalError, Evaluation, NlpProblem, Sqp, SqpSettings, Status};
use std::sync::Mutex;

/// A mild Rosenbrock valley in (x, w) (steepness a: a(w − x²)²), a
/// variable y ≥ 0 on its bound
/// until x passes 0.5 (∂f/∂y = 2(y − x + 0.5)), and z ≥ 0 held on its
/// bound all through (∂f/∂z = 2 + x², which changes along the run, so a
/// stale column is a wrong one). Optimum x = w = 1, y = 0.5, z = 0, f = 0.
/// Every evaluated point is recorded.
struct HeldAndFreed {
    steep: f64,
    points: Mutex<Vec<Vec<f64>>>,
}

impl HeldAndFreed {
    fn new(steep: f64) -> Self {
        HeldAndFreed {
            steep,
            points: Mutex::new(Vec::new()),
        }
    }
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
            f: self.steep * (w - x * x).powi(2)
                + (1.0 - x).powi(2)
                + (y - x + 0.5).powi(2)
                + z * (2.0 + x * x),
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
        let p = HeldAndFreed::new(10.0);
        let r = sqp.minimize(&p, &x0, &mut []);
        assert_eq!(r.status, Status::Converged, "from {x0:?}: {r:?}");
        // The optimum to what a KKT residual of 1e-5 leaves of the valley:
        // a gradient of 1e-5·s (s = max(|f(x₀)|, ‖∇f(x₀)‖∞), up to 411
        // here) against the Hessian's smallest eigenvalue at the optimum,
        // 0.32, is up to 1.3e-2 in x. y had to leave its bound, z to stay.
        for (got, want) in r.x.iter().zip([1.0, 1.0, 0.5, 0.0]) {
            assert!((got - want).abs() < 2e-2, "from {x0:?}: x = {:?}", r.x);
        }
        // z's multiplier is the fresh ∂f/∂z at the end, 2 + x², to the
        // KKT tolerance (1e-5·s); a column kept from an earlier x would
        // carry an earlier x's.
        let dz = 2.0 + r.x[0] * r.x[0];
        assert!(
            (r.bound_multipliers[3] - dz).abs() <= 1e-5 * r.objective_scale,
            "from {x0:?}: μ_z = {} against ∂f/∂z = {dz}",
            r.bound_multipliers[3]
        );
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
    // One difference of z per iteration without the rule (278 in 278);
    // with it one in KEPT_MAX + 1 = 4 accepted steps, plus the whole
    // Jacobians of the remedies and the end tests' (126 in 283).
    assert!(
        2 * probes <= iterations,
        "{probes} differences of z in {iterations} iterations"
    );
}

/// Every checkpoint of runs on two valleys from 40 starts each (default
/// KKT tolerance 1e-7, so end tests difference kept columns and go on)
/// passes the state's own checks through JSON, and a run resumed from
/// one ends bit for bit as the uninterrupted one.
#[test]
fn every_checkpoint_with_kept_columns_resumes_bit_for_bit() {
    let sqp = Sqp::new(SqpSettings::default()).unwrap();
    let mut kept_seen = false;
    // On the flattest valley two of the starts (23 and 34) end a stall's
    // certification by differencing kept columns and going on: the path
    // that left the history a record short.
    for (steep, k) in [10.0, 1.0]
        .into_iter()
        .flat_map(|a| (0..40).map(move |k| (a, k)))
    {
        let p = HeldAndFreed::new(steep);
        let x0 = [
            -2.0 + 4.0 * ((k * 37 % 40) as f64) / 40.0,
            -1.0 + 3.0 * ((k * 11 % 40) as f64) / 40.0,
            0.0,
            0.0,
        ];
        let mut saved = Vec::new();
        let state = sqp.start(&p, &x0).unwrap();
        let full = sqp.run(&p, state, &mut [], &mut |s| {
            saved.push(serde_json::to_string(s).unwrap());
            true
        });
        kept_seen |= saved.iter().any(|j| j.contains("\"kept\""));
        for (k, json) in saved.iter().enumerate() {
            let state: slewgear::opt::SqpState = serde_json::from_str(json).unwrap();
            if let Err(e) = state.validate(&p) {
                panic!("from {x0:?}: checkpoint {k} refused: {e}");
            }
            // Resumed from every fifth (each is a run of its own).
            if k % 5 != 0 {
                continue;
            }
            let resumed = sqp.run(&p, state, &mut [], &mut |_| true);
            assert_eq!(resumed.status, full.status, "from {x0:?}, checkpoint {k}");
            assert_eq!(
                resumed.iterations, full.iterations,
                "from {x0:?}, checkpoint {k}"
            );
            assert_eq!(
                resumed.evaluations, full.evaluations,
                "from {x0:?}, checkpoint {k}"
            );
            assert_eq!(
                resumed.f.to_bits(),
                full.f.to_bits(),
                "from {x0:?}, checkpoint {k}"
            );
        }
    }
    assert!(kept_seen, "no checkpoint with kept columns");
}
