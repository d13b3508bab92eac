//! Counted evaluations shared by the solvers: every call of the problem goes
//! through here, so evaluation counts include differences and noise
//! estimates, non-finite values become failed evaluations, and trial points
//! near the current one use the problem's derivative context.

use super::fd::{jacobian, relative_step};
use super::scaled::StartDifferences;
use super::{DerivativeContext, EvalError, Evaluation, FdSettings, Jacobian, NlpProblem};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

pub(crate) struct Counted<'a, P: NlpProblem + ?Sized> {
    pub p: &'a P,
    pub count: AtomicUsize,
    /// Relative noise of an evaluation (sizes the difference steps).
    pub noise: f64,
    pub fd: FdSettings,
    /// Central differences in use (from the start, or after a stall).
    pub central: bool,
    /// Whether f must be finite: phase 1 of GRG minimises infeasibility
    /// only, so a NaN objective there is no failure.
    pub need_f: bool,
    /// The problem's derivative context at the current point: finite
    /// differences and line-search trials both evaluate through it, so
    /// within an iteration the function is the same smooth one.
    pub base: Option<DerivativeContext>,
}

impl<'a, P: NlpProblem + ?Sized> Counted<'a, P> {
    pub fn new(p: &'a P, count: usize, noise: f64, fd: &FdSettings, central: bool) -> Self {
        Counted {
            p,
            count: AtomicUsize::new(count),
            noise,
            fd: fd.clone(),
            central,
            need_f: true,
            base: None,
        }
    }

    /// Switches forward differences to central, the first remedy of a
    /// stall or a crawl; false when they are central already or the
    /// problem's Jacobian is analytic (no difference to improve).
    pub fn go_central(&mut self, x: &[f64]) -> bool {
        if self.central || self.p.jacobian(x).is_some() {
            return false;
        }
        self.central = true;
        true
    }

    /// The relative step of forward differences in use, `None` when the
    /// differences are central or the Jacobian analytic.
    pub fn forward_step(&self, x: &[f64]) -> Option<f64> {
        let forward = !(self.central || self.fd.central) && self.p.jacobian(x).is_none();
        forward.then(|| relative_step(&self.fd, self.noise))
    }

    fn check(&self, e: Evaluation) -> Result<Evaluation, EvalError> {
        let ok = (!self.need_f || e.f.is_finite())
            && e.g.iter().all(|v| v.is_finite())
            && e.h.iter().all(|v| v.is_finite());
        if ok {
            Ok(e)
        } else {
            Err(EvalError("non-finite value".into()))
        }
    }

    /// A fresh evaluation (the point's own discretisation).
    pub fn eval(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        self.count.fetch_add(1, Ordering::Relaxed);
        self.check(self.p.evaluate(x)?)
    }

    /// A trial point near the current one (through the base context).
    pub fn eval_trial(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        match &self.base {
            None => self.eval(x),
            Some(c) => {
                self.count.fetch_add(1, Ordering::Relaxed);
                self.check(self.p.evaluate_near(c, x)?)
            }
        }
    }

    /// [`Counted::eval_trial`], or a fresh evaluation where the context
    /// cannot evaluate the point; `true` when it was evaluated afresh (its
    /// acceptance must then move the base there: differences through the
    /// old context would mix two discretisations). A replay holds the
    /// base's discretisation, which another point's dynamics can make
    /// unstable — the tiny problem's first step, the circular ratio 1 →
    /// 1.7, replayed to tip deflections of 1e16 m where its own slew is
    /// well behaved — and a failed replay says nothing of the point.
    pub fn eval_trial_or_fresh(&self, x: &[f64]) -> Result<(Evaluation, bool), EvalError> {
        match self.eval_trial(x) {
            Ok(e) => Ok((e, false)),
            Err(_) if self.base.is_some() => Ok((self.eval(x)?, true)),
            Err(e) => Err(e),
        }
    }

    /// Moves the base to an accepted point whose trial evaluation is `e`:
    /// with a context the point is evaluated afresh (its own
    /// discretisation); without one, `e` already is that evaluation.
    pub fn rebase(&mut self, x: &[f64], e: Evaluation) -> Result<Evaluation, EvalError> {
        if self.base.is_none() {
            return Ok(e);
        }
        let fresh = self.eval(x)?;
        self.base = self.p.derivative_context(x);
        Ok(fresh)
    }

    /// Moves the base to an accepted point that was evaluated afresh.
    pub fn rebase_evaluated(&mut self, x: &[f64]) {
        if self.base.is_some() {
            self.base = self.p.derivative_context(x);
        }
    }

    /// Jacobians at x (analytic where the problem has them).
    pub fn derivatives(&self, x: &[f64], e: &Evaluation) -> Result<Jacobian, EvalError> {
        self.derivatives_keeping(x, e, None).map(|(j, _)| j)
    }

    /// [`Counted::derivatives`], with the columns `keep` marks taken from
    /// another Jacobian, and whether any was (finite differences only; an
    /// analytic Jacobian is made whole).
    pub fn derivatives_keeping(
        &self,
        x: &[f64],
        e: &Evaluation,
        keep: Option<(&Jacobian, &[bool])>,
    ) -> Result<(Jacobian, bool), EvalError> {
        if let Some(j) = self.p.jacobian(x) {
            return j.map(|j| (j, false));
        }
        let kept = keep.is_some_and(|(_, mask)| mask.contains(&true));
        let mut fd = self.fd.clone();
        // Forward differences switched to central keep their step √ε: the
        // switch is to drop their O(h·f″) error, and central's own step
        // ε^⅓ (46× longer at the slews' ε = 1e-10) trades it for
        // O(h²·f‴), the larger on strongly curved rows — two_beam_payload's
        // circular case then ran out of iterations at KKT 1.1e-3, and
        // Rosenbrock's ended at |∇f| = 9e-5 instead of 6e-6.
        if self.central && !fd.central && fd.relative_step.is_none() {
            fd.relative_step = Some(relative_step(&fd, self.noise));
        }
        fd.central |= self.central;
        jacobian(
            self.p,
            x,
            e,
            self.noise,
            &fd,
            &self.count,
            self.base.as_ref(),
            self.need_f,
            keep,
        )
        .map(|j| (j, kept))
    }

    /// Backward differences of f at x beside the forward quotients
    /// `forward`, for the start's scale guess ([`super::scaled::
    /// gradient_scale`]): n more evaluations, in parallel, every one made
    /// (so the count does not depend on the threads). None where the
    /// derivatives are analytic or central already, where f is not finite
    /// (phase 1 of GRG), where the scale is not set by the gradient
    /// (‖∇f‖∞ ≤ |f|: the guess is |f| whatever the gradient's error), or
    /// where a difference does not evaluate.
    pub fn start_differences(
        &self,
        x: &[f64],
        e: &Evaluation,
        forward: &[f64],
    ) -> Option<StartDifferences> {
        let norm = forward.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if !e.f.is_finite()
            || norm <= e.f.abs()
            || self.central
            || self.fd.central
            || self.p.jacobian(x).is_some()
        {
            return None;
        }
        let rel = relative_step(&self.fd, self.noise);
        let (lo, _) = self.p.bounds();
        // Per variable: the central quotient and ½|f″|·max(|xⱼ|, 1)²; a
        // variable on its lower bound keeps its forward quotient.
        let cols: Vec<Option<(f64, f64)>> = (0..x.len())
            .into_par_iter()
            .map(|j| {
                let h = rel * x[j].abs().max(1.0);
                if x[j] - h < lo[j] {
                    return Some((forward[j], 0.0));
                }
                let mut minus = x.to_vec();
                minus[j] -= h;
                self.count.fetch_add(1, Ordering::Relaxed);
                let b = match &self.base {
                    Some(c) => self.p.evaluate_near(c, &minus),
                    None => self.p.evaluate(&minus),
                };
                let hm = x[j] - minus[j];
                let back = (e.f - b.ok()?.f) / hm;
                let curve = 0.5 * ((forward[j] - back) / hm).abs() * x[j].abs().max(1.0).powi(2);
                (back.is_finite() && curve.is_finite())
                    .then_some((0.5 * (forward[j] + back), curve))
            })
            .collect();
        let mut d = StartDifferences {
            central: Vec::with_capacity(x.len()),
            curvature: 0.0,
        };
        for c in cols {
            let (g, k) = c?;
            d.central.push(g);
            d.curvature = d.curvature.max(k);
        }
        Some(d)
    }

    pub fn evaluations(&self) -> usize {
        self.count.load(Ordering::Relaxed)
    }
}
