//! Objective scaling, so that stopping tests do not depend on the units of f.
//!
//! A solver runs on f/s instead of f, with s fixed at the start: the
//! problem's own [`NlpProblem::objective_scale`] when it declares one (a
//! design run's objective is already normalised by case 1), else
//! s = max(|f(x₀)|, ‖∇f(x₀)‖∞), the gradient checked against truncation
//! error ([`gradient_scale`]). Multiplying f by any constant multiplies s
//! by the same constant, so the iterates, the KKT test and the status are
//! the same (to round-off) — the KKT tolerance is then relative to the
//! start's scale, never absolute in the user's units. Where s is the
//! start's guess, the solvers' KKT tolerance is relative to max(s, |f|),
//! |f| counted to at most [`GROWTH_MAX`]·s (f/s grows far above 1 when the
//! start's f is small: HS080's is e⁻⁸, 20× below f*).

use super::{DerivativeContext, EvalError, Evaluation, Jacobian, NlpProblem};

/// The start-based scale: max(|f₀|, g) (g the gradient's part, see
/// [`gradient_scale`]), or 1 where that is 0 or not finite.
pub fn start_scale(f0: f64, g: f64) -> f64 {
    let s = f0.abs().max(g);
    if s.is_finite() && s > 1e-300 {
        s
    } else {
        1.0
    }
}

/// The scale a solver runs with: the problem's declared one (positive and
/// finite), else the start's guess from f₀ and the gradient's part `g`;
/// and whether it was guessed.
pub fn choose_scale(declared: Option<f64>, f0: f64, g: f64) -> (f64, bool) {
    match declared.filter(|s| *s > 0.0 && s.is_finite()) {
        Some(s) => (s, false),
        None => (start_scale(f0, g), true),
    }
}

/// Backward differences of f at the start beside the forward ones:
/// the central quotients, and the largest ½|f″|·max(|xⱼ|, 1)² (the
/// change of f over a unit of each variable, from its curvature).
#[derive(Clone, Debug, PartialEq)]
pub struct StartDifferences {
    pub central: Vec<f64>,
    pub curvature: f64,
}

/// The gradient's part of the start's scale guess: ‖∇f‖∞ of the forward
/// differences, unless central ones (`check`, the same step) put it below
/// half of that. At a stationary or strongly curved start a forward
/// difference is mostly its truncation error h·f″/2, which central
/// differences cancel (exactly on a quadratic): a quadratic cost at a zero
/// start read as s = 1.6e-8, so f/s was 1e8 and no penalty could make the
/// run feasible; a variable scaled by 1e4 gave s = 2.6e3 from f″ alone,
/// and the true gradient then passed the KKT test at the start. Where f₀
/// and the central gradient are both nothing beside the curvature
/// (below 1e-12 of it: a cost's minimum at the start), the curvature's
/// change of f is the scale, so that f·c gives s·c there too.
pub fn gradient_scale(f0: f64, forward: &[f64], check: Option<&StartDifferences>) -> f64 {
    let norm = |d: &[f64]| d.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    match check {
        Some(c) if norm(&c.central) < 0.5 * norm(forward) => {
            let g = norm(&c.central);
            if f0.abs().max(g) <= 1e-12 * c.curvature {
                c.curvature
            } else {
                g
            }
        }
        _ => norm(forward),
    }
}

/// Largest factor [`kkt_growth`] gives: the start's guess may understate
/// f's size by orders (HS080: 50×), but a run whose f has grown beyond
/// this from its start's scale is leaving it, not resolving it — along an
/// unbounded direction the stationarity residual stays at its size while
/// an unlimited factor max(1, |f|) let min −x pass the KKT test at x = 1e7.
pub const GROWTH_MAX: f64 = 1e3;

/// How far below zero, in units of the scale, a feasible point's f ends
/// a run [`Status::Unbounded`](super::Status::Unbounded) (with x far
/// out, see [`is_unbounded`]): no minimum a
/// user states in units of its scale lies 1e12 of them down, and an
/// unbounded direction gets there in some 40 iterations (the trust box
/// doubles the step each time), where it otherwise ran to its iteration
/// limit or stalled on round-off, reported as if it were a stopping point.
pub const UNBOUNDED: f64 = 1e12;

/// A variable this far out, on a side its box leaves open, is how a
/// descent without a minimum shows in x.
pub const FAR_OUT: f64 = 1e6;

/// Whether a point x (in the box `lo`, `hi`) with scaled objective `f`
/// and violation `viol` ends a run as unbounded: feasible within `tol`,
/// f ≤ −[`UNBOUNDED`], and some variable past ±[`FAR_OUT`] on an open
/// side of its box. f alone is no evidence where the scale is a flat
/// start's: −exp(−|x|²) from (6, 6) guesses s = 6e-31, and its minimum
/// −1 is then 1e30 scales down, yet bounded (x stays within 6).
pub fn is_unbounded(f: f64, viol: f64, tol: f64, x: &[f64], lo: &[f64], hi: &[f64]) -> bool {
    let far = x.iter().zip(lo.iter().zip(hi)).any(|(&v, (&l, &h))| {
        (v >= FAR_OUT && h == f64::INFINITY) || (v <= -FAR_OUT && l == f64::NEG_INFINITY)
    });
    f <= -UNBOUNDED && viol <= tol && far
}

/// The factor on the KKT tolerance at the scaled objective f:
/// max(1, |f|), at most [`GROWTH_MAX`], where the scale was guessed (see
/// the module doc), else 1.
pub fn kkt_growth(guessed: bool, f: f64) -> f64 {
    if guessed {
        f.abs().clamp(1.0, GROWTH_MAX)
    } else {
        1.0
    }
}

/// `P` with its objective divided by `scale` (constraints untouched).
pub struct Scaled<'a, P: NlpProblem + ?Sized> {
    pub inner: &'a P,
    pub scale: f64,
}

impl<P: NlpProblem + ?Sized> Scaled<'_, P> {
    fn map(&self, mut e: Evaluation) -> Evaluation {
        e.f /= self.scale;
        e
    }
}

impl<P: NlpProblem + ?Sized> NlpProblem for Scaled<'_, P> {
    fn num_vars(&self) -> usize {
        self.inner.num_vars()
    }
    fn num_ineq(&self) -> usize {
        self.inner.num_ineq()
    }
    fn num_eq(&self) -> usize {
        self.inner.num_eq()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.inner.bounds()
    }
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        self.inner.evaluate(x).map(|e| self.map(e))
    }
    fn jacobian(&self, x: &[f64]) -> Option<Result<Jacobian, EvalError>> {
        self.inner.jacobian(x).map(|r| {
            r.map(|mut j| {
                for v in &mut j.df {
                    *v /= self.scale;
                }
                j
            })
        })
    }
    fn noise(&self) -> Option<f64> {
        self.inner.noise()
    }
    fn objective_scale(&self) -> Option<f64> {
        Some(1.0)
    }
    fn derivative_context(&self, x: &[f64]) -> Option<DerivativeContext> {
        self.inner.derivative_context(x)
    }
    fn evaluate_near(&self, ctx: &DerivativeContext, x: &[f64]) -> Result<Evaluation, EvalError> {
        self.inner.evaluate_near(ctx, x).map(|e| self.map(e))
    }
}
