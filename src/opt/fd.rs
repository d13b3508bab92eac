//! Finite-difference Jacobians of a vector-valued evaluation, in parallel
//! (rayon) with the results collected in index order, so the numbers are
//! bit-identical for any thread count; and a noise estimate (Hamming's
//! difference table, as in Moré & Wild's ECnoise) that sizes the step.

use super::{DerivativeContext, EvalError, Evaluation, FdSettings, Jacobian, NlpProblem};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Relative noise of f, g, h at x, from the 6th differences of 7 evaluations
/// along a fixed pseudo-random direction; floored at 1e-15.
pub fn estimate_noise<P: NlpProblem + ?Sized>(
    p: &P,
    x: &[f64],
    base: &Evaluation,
    counter: &AtomicUsize,
) -> f64 {
    let n = x.len();
    let (lo, hi) = p.bounds();
    let delta = 1e-4;
    // One-sided points x + kδ·dir, k = 0..6, with dir pointing into the box
    // on every coordinate (a clamped point would put a kink in the table).
    let dir: Vec<f64> = (0..n)
        .map(|i| {
            let s = 6.0 * delta * x[i].abs().max(1.0);
            let sign = if (i * 7919 + 13) % 3 == 0 { -1.0 } else { 1.0 };
            let ok = |sg: f64| x[i] + sg * s <= hi[i] && x[i] + sg * s >= lo[i];
            let sg = if ok(sign) {
                sign
            } else if ok(-sign) {
                -sign
            } else {
                0.0
            };
            sg / (n as f64).sqrt()
        })
        .collect();
    let pts: Vec<Vec<f64>> = (0..7)
        .map(|k| {
            (0..n)
                .map(|i| x[i] + k as f64 * delta * x[i].abs().max(1.0) * dir[i])
                .collect()
        })
        .collect();
    let evals: Vec<Result<Evaluation, EvalError>> = pts.par_iter().map(|x| p.evaluate(x)).collect();
    counter.fetch_add(7, Ordering::Relaxed);
    let Ok(evals) = evals.into_iter().collect::<Result<Vec<_>, _>>() else {
        return 1e-8;
    };
    let comps = 1 + base.g.len() + base.h.len();
    let value = |e: &Evaluation, c: usize| {
        if c == 0 {
            e.f
        } else if c <= e.g.len() {
            e.g[c - 1]
        } else {
            e.h[c - 1 - e.g.len()]
        }
    };
    // γ₆ = (6!)²/12! scales the 6th difference to the noise's standard deviation.
    let gamma = (720.0f64 * 720.0) / 479_001_600.0;
    let mut worst: f64 = 1e-15;
    for c in 0..comps {
        let mut t: Vec<f64> = evals.iter().map(|e| value(e, c)).collect();
        for _ in 0..6 {
            t = t.windows(2).map(|w| w[1] - w[0]).collect();
        }
        let scale = value(base, c).abs().max(1e-300);
        let sigma = (gamma * t[0] * t[0]).sqrt();
        if scale > 1e-12 {
            worst = worst.max(sigma / scale);
        }
    }
    worst.min(NOISE_MAX)
}

/// The noise estimate at most: beyond it a difference is no derivative.
pub const NOISE_MAX: f64 = 1e-4;

/// The relative difference step: the settings' own, else from the noise
/// level (√ε forward, ε^⅓ central); a column's step is it times
/// max(|xⱼ|, 1).
pub fn relative_step(fd: &FdSettings, noise: f64) -> f64 {
    fd.relative_step.unwrap_or(if fd.central {
        noise.max(1e-16).cbrt()
    } else {
        noise.max(1e-16).sqrt()
    })
}

/// Jacobians at x by finite differences around `base` (the evaluation at x).
/// A difference whose one side fails (an error or a non-finite value) falls
/// back to the other side, one-sided; `need_f`: false lets f be non-finite
/// (its column entries are then 0, for a phase that does not use f);
/// `keep`: columns taken from another Jacobian where its mask is true
/// (no evaluation for them).
#[allow(clippy::too_many_arguments)] // the difference's full context
pub fn jacobian<P: NlpProblem + ?Sized>(
    p: &P,
    x: &[f64],
    base: &Evaluation,
    noise: f64,
    fd: &FdSettings,
    counter: &AtomicUsize,
    ctx: Option<&DerivativeContext>,
    need_f: bool,
    keep: Option<(&Jacobian, &[bool])>,
) -> Result<Jacobian, EvalError> {
    let n = x.len();
    let (lo, hi) = p.bounds();
    let rel = relative_step(fd, noise);
    let usable = |e: &Evaluation| {
        (!need_f || e.f.is_finite())
            && e.g.iter().all(|v| v.is_finite())
            && e.h.iter().all(|v| v.is_finite())
    };
    let eval = |y: &[f64]| -> Option<Evaluation> {
        counter.fetch_add(1, Ordering::Relaxed);
        let r = match ctx {
            Some(c) => p.evaluate_near(c, y),
            None => p.evaluate(y),
        };
        r.ok().filter(usable)
    };
    // Each column: the difference quotients of (f, g, h).
    type Column = (f64, Vec<f64>, Vec<f64>);
    let diff = |a: &Evaluation, b: &Evaluation, step: f64| -> Column {
        let df = (a.f - b.f) / step;
        (
            if df.is_finite() { df } else { 0.0 },
            a.g.iter().zip(&b.g).map(|(u, v)| (u - v) / step).collect(),
            a.h.iter().zip(&b.h).map(|(u, v)| (u - v) / step).collect(),
        )
    };
    let cols: Vec<Option<Column>> = (0..n)
        .into_par_iter()
        .map(|j| {
            if let Some((old, mask)) = keep {
                if mask[j] {
                    return Some((
                        old.df[j],
                        old.dg.iter().map(|r| r[j]).collect(),
                        old.dh.iter().map(|r| r[j]).collect(),
                    ));
                }
            }
            let h = rel * x[j].abs().max(1.0);
            let (fwd_ok, bwd_ok) = (x[j] + h <= hi[j], x[j] - h >= lo[j]);
            let mut plus = x.to_vec();
            plus[j] += h;
            let mut minus = x.to_vec();
            minus[j] -= h;
            let (hp, hm) = (plus[j] - x[j], x[j] - minus[j]);
            let forward = || eval(&plus).map(|a| diff(&a, base, hp));
            let backward = || eval(&minus).map(|b| diff(base, &b, hm));
            if fd.central && fwd_ok && bwd_ok {
                match (eval(&plus), eval(&minus)) {
                    (Some(a), Some(b)) => Some(diff(&a, &b, plus[j] - minus[j])),
                    (Some(a), None) => Some(diff(&a, base, hp)),
                    (None, Some(b)) => Some(diff(base, &b, hm)),
                    (None, None) => None,
                }
            } else if fwd_ok {
                forward().or_else(|| if bwd_ok { backward() } else { None })
            } else if bwd_ok {
                backward()
            } else if hi[j] > lo[j] {
                // The box is narrower than the step: difference to the
                // farther bound.
                let mut y = x.to_vec();
                y[j] = if hi[j] - x[j] >= x[j] - lo[j] {
                    hi[j]
                } else {
                    lo[j]
                };
                let step = y[j] - x[j];
                eval(&y).map(|a| diff(&a, base, step))
            } else {
                // A fixed variable: no derivative is needed.
                Some((0.0, vec![0.0; base.g.len()], vec![0.0; base.h.len()]))
            }
        })
        .collect();
    let mut jac = Jacobian {
        df: vec![0.0; n],
        dg: vec![vec![0.0; n]; base.g.len()],
        dh: vec![vec![0.0; n]; base.h.len()],
    };
    for (j, c) in cols.into_iter().enumerate() {
        let Some((df, dg, dh)) = c else {
            return Err(EvalError(format!(
                "no side of the difference in variable {j} evaluates"
            )));
        };
        if !dg.iter().chain(&dh).all(|v| v.is_finite()) {
            return Err(EvalError(format!("non-finite derivative in column {j}")));
        }
        jac.df[j] = df;
        for (i, v) in dg.into_iter().enumerate() {
            jac.dg[i][j] = v;
        }
        for (i, v) in dh.into_iter().enumerate() {
            jac.dh[i][j] = v;
        }
    }
    Ok(jac)
}
