//! The GRG optimiser's own overhead per iteration (basis, reduced gradient,
//! QP, BFGS, restoration bookkeeping) on a 25-variable problem whose
//! functions cost nanoseconds, so the time is the optimiser's.

use criterion::{criterion_group, criterion_main, Criterion};
use slewgear::opt::{EvalError, Evaluation, Grg, GrgSettings, NlpProblem};
use std::hint::black_box;

/// Chained Rosenbrock in 25 variables with a ball constraint and two linear
/// inequalities, bounds [−2, 2].
struct Chained;

const N: usize = 25;

impl NlpProblem for Chained {
    fn num_vars(&self) -> usize {
        N
    }
    fn num_ineq(&self) -> usize {
        3
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-2.0; N], vec![2.0; N])
    }
    fn noise(&self) -> Option<f64> {
        Some(1e-15)
    }
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        let f = (0..N - 1)
            .map(|i| 100.0 * (x[i + 1] - x[i] * x[i]).powi(2) + (1.0 - x[i]).powi(2))
            .sum();
        let ball = x.iter().map(|v| v * v).sum::<f64>() - 0.5 * N as f64;
        let lin1 = x.iter().sum::<f64>() - 0.6 * N as f64;
        let lin2 = x[0] - x[N - 1] - 0.5;
        Ok(Evaluation {
            f,
            g: vec![ball, lin1, lin2],
            h: vec![],
        })
    }
}

fn bench(c: &mut Criterion) {
    let x0 = vec![-0.5; N];
    let solver = Grg::new(GrgSettings::builder().max_iterations(10).build().unwrap()).unwrap();
    let r = solver.minimize(&Chained, &x0, &mut []);
    println!(
        "10 iterations: {} evaluations, status {:?}",
        r.evaluations, r.status
    );
    c.bench_function("grg_10_iterations_25_vars", |b| {
        b.iter(|| black_box(solver.minimize(&Chained, &x0, &mut [])))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
