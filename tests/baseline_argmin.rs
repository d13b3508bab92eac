//! A derivative-free baseline: argmin's Nelder–Mead on the bound-only
//! Hock–Schittkowski problems (their bounds are inactive at the optimum),
//! against GRG with finite-difference gradients. GRG must reach the
//! published optimum to 1e-6 with fewer evaluations than Nelder–Mead needs
//! for 1e-4.

use argmin::core::{CostFunction, Error, Executor, State};
use argmin::solver::neldermead::NelderMead;
use nalgebra::DVector;
use slewgear::opt::{EvalError, Evaluation, Grg, GrgSettings, NlpProblem};

struct Unconstrained {
    f: fn(&[f64]) -> f64,
    n: usize,
}

impl CostFunction for Unconstrained {
    type Param = DVector<f64>;
    type Output = f64;
    fn cost(&self, p: &DVector<f64>) -> Result<f64, Error> {
        Ok((self.f)(p.as_slice()))
    }
}

impl NlpProblem for Unconstrained {
    fn num_vars(&self) -> usize {
        self.n
    }
    fn num_ineq(&self) -> usize {
        0
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![f64::NEG_INFINITY; self.n], vec![f64::INFINITY; self.n])
    }
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        Ok(Evaluation {
            f: (self.f)(x),
            g: vec![],
            h: vec![],
        })
    }
}

fn nelder_mead_evaluations(p: &Unconstrained, x0: &[f64], target: f64) -> (u64, f64) {
    let mut simplex = vec![DVector::from_column_slice(x0)];
    for i in 0..p.n {
        let mut v = DVector::from_column_slice(x0);
        v[i] += 0.5;
        simplex.push(v);
    }
    let solver = NelderMead::new(simplex).with_sd_tolerance(1e-14).unwrap();
    let res = Executor::new(Unconstrained { f: p.f, n: p.n }, solver)
        .configure(|s| s.max_iters(20_000).target_cost(target).counting(true))
        .run()
        .unwrap();
    let st = res.state();
    let evals = st.get_func_counts().get("cost_count").copied().unwrap_or(0);
    (evals, st.get_best_cost())
}

#[test]
fn grg_beats_nelder_mead_on_evaluations() {
    let cases: [(&str, Unconstrained, Vec<f64>); 2] = [
        (
            "HS001",
            Unconstrained {
                f: |x| 100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2),
                n: 2,
            },
            vec![-2.0, 1.0],
        ),
        (
            "HS038",
            Unconstrained {
                f: |x| {
                    100.0 * (x[1] - x[0] * x[0]).powi(2)
                        + (1.0 - x[0]).powi(2)
                        + 90.0 * (x[3] - x[2] * x[2]).powi(2)
                        + (1.0 - x[2]).powi(2)
                        + 10.1 * ((x[1] - 1.0).powi(2) + (x[3] - 1.0).powi(2))
                        + 19.8 * (x[1] - 1.0) * (x[3] - 1.0)
                },
                n: 4,
            },
            vec![-3.0, -1.0, -3.0, -1.0],
        ),
    ];
    for (name, p, x0) in cases {
        let (nm_evals, nm_f) = nelder_mead_evaluations(&p, &x0, 1e-4);
        let r = Grg::new(GrgSettings::default())
            .unwrap()
            .minimize(&p, &x0, &mut []);
        println!(
            "{name}: GRG {} evaluations (f = {:.2e}); Nelder–Mead {nm_evals} to f = {nm_f:.2e}",
            r.evaluations, r.f
        );
        assert!(r.f < 1e-6, "{name}: GRG f = {}", r.f);
        assert!(
            nm_f < 1e-3,
            "{name}: Nelder–Mead did not get near the optimum: {nm_f}"
        );
        assert!(
            (r.evaluations as u64) < nm_evals,
            "{name}: GRG {} vs NM {nm_evals}",
            r.evaluations
        );
    }
}
