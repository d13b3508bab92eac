//! Sequential quadratic programming with an ℓ1 merit function, in the
//! manner of Powell's VF02AD and Kraft's SLSQP (the method of scipy's
//! `minimize(method="SLSQP")`), with an elastic QP.
//!
//! Each iteration, at x with f, g, h and their Jacobians:
//!
//! * **Direction.** The QP
//!   min ½dᵀBd + ∇fᵀd + ρ Σ(v + w)
//!   s.t. g + J_g d ≤ v, |h + J_h d| ≤ w, v, w ≥ 0, lo ≤ x + d ≤ hi
//!   (Clarabel). With the objective scaled to |∇f(x₀)| ≤ 1 the first step
//!   is of order one; a step cap only shortens the first line-search trial. The elastic v, w keep it feasible when the linearisation is
//!   not; ρ exceeds every multiplier, so they are zero whenever the
//!   linearised constraints can be met. Its duals are the multipliers.
//! * **KKT test** at x with those multipliers: stationarity
//!   ‖∇f + J_gᵀλ + J_hᵀν − μ‖∞ and complementarity |λᵢgᵢ|, |μⱼ·(distance to
//!   the bound)|, with the violation within the feasibility tolerance.
//! * **Step.** Backtracking on the ℓ1 merit φ = f + Σπᵢgᵢ⁺ + Σπⱼ|hⱼ| with
//!   Powell's penalty update πᵢ = max(|λᵢ|, ½(πᵢ + |λᵢ|)) and Armijo's test
//!   on its directional derivative; a failed evaluation halves the step.
//!   A trial that fails it because the constraints curve away from their
//!   linearisation is corrected with the constraints' values at the trial
//!   (Fletcher's second-order correction), again from each correction
//!   while the violation falls (at most six).
//! * **Hessian.** Damped BFGS (Powell) on the Lagrangian's gradient, the
//!   first matrix scaled by yᵀy/sᵀy (Shanno–Phua).
//! * **Derivatives** at the accepted point, by finite differences, except
//!   the columns of variables that stayed on a bound whose multiplier
//!   holds them (by more than the KKT tolerance): those are kept from the
//!   point before, at most three steps in a row, and differenced afresh
//!   before the tests that end a run (`converged`, and a stall's
//!   certification).
//!
//! With a problem that has a derivative context (a frozen discretisation),
//! the context is kept while the iterates stay within
//! `context_refresh` of where it was made, and made afresh beyond; a step
//! accepted there is evaluated on its own and rejected if that raises the
//! merit by more than max(1, |φ₀|) (the replay it was judged on was no
//! evaluation of it). A convergence test passed on a context is made
//! again on the point's own discretisation, and where the two disagree the
//! run goes on from the point's own; after three disagreements in a row
//! at points no better than the best earlier disagreeing one (in the ℓ1
//! merit, ρ the run's), a fourth ends it there, `unsettled`, on the
//! point's own evaluation: it cycles between discretisations, each
//! missing a peak the next one shows (`tests/sqp_unsettled.rs`). Each of
//! the three still goes on from the point's own, so a point that is a
//! KKT point of its own discretisation converges.
//!
//! When no step is accepted: forward differences become central (their
//! error is the likely cause near a solution), then B is reset; after that
//! the run ends `stalled` at a feasible point or `stalled_infeasible`.
//! Ten accepted steps in a row that gain nothing measurable while the KKT
//! test is far off (a crawl) take the same remedies in the same order:
//! forward differences whose O(h·f″) error exceeds the tolerance steer the
//! QP as surely as a B that lost the problem's shape. Differences switched
//! to central keep the forward step √ε (the point is to drop the O(h·f″)
//! term, not to lengthen the step).
//! A KKT test passed on forward differences is taken only where their
//! error, ½hⱼ|Bⱼⱼ|, is within the tolerance; elsewhere the differences
//! become central and the test is made again on them.
//! A run whose QP keeps its elastic variables positive while the step
//! vanishes has found a local minimum of infeasibility: `infeasible`.

use super::eval::Counted;
use super::fd::estimate_noise;
use super::qp::{solve_qp, solve_qp_equilibrated};
use super::scaled::{choose_scale, gradient_scale, is_unbounded, kkt_growth, Scaled};
use super::{
    max_violation, project, Evaluation, IterRecord, Jacobian, NlpProblem, Observer, OptResult,
    SettingsError, SqpSettings, Status,
};
use crate::num::show;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// The solver.
#[derive(Clone, Debug)]
pub struct Sqp {
    settings: SqpSettings,
}

/// The solver's whole state between iterations (what a checkpoint holds).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SqpState {
    pub x: Vec<f64>,
    /// Where the problem's derivative context was last made.
    pub base_x: Vec<f64>,
    /// Consecutive accepted steps that gained nothing measurable.
    #[serde(default)]
    pub slow_iterations: usize,
    /// The evaluation at x (objective already divided by `scale`).
    pub e: Evaluation,
    pub jac: Jacobian,
    /// Per column of `jac`: how many accepted steps in a row it was kept
    /// from the point before instead of differenced (a variable held on a
    /// bound, see the module doc); empty when every column is fresh.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub kept: Vec<u8>,
    /// The points whose own discretisation disagreed with the one their
    /// convergence test was made on: per point, its own f and ℓ1
    /// infeasibility (see `own_discretisation_agrees`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub disagreed: Vec<(f64, f64)>,
    /// Disagreements in a row at a point whose own merit did not improve
    /// on the best of those.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub futile_checks: u8,
    pub b: DMatrix<f64>,
    pub b_fresh: bool,
    /// Step cap: the line search starts at a step of at most this,
    /// relative to max(1, |xⱼ|), per variable.
    pub trust: f64,
    /// Penalty ρ of the ℓ1 merit and weight of the QP's elastic variables.
    pub rho: f64,
    pub lambda_g: Vec<f64>,
    pub lambda_h: Vec<f64>,
    pub bound_multipliers: Vec<f64>,
    pub iteration: usize,
    pub kkt: f64,
    pub central: bool,
    pub noise: f64,
    /// The objective scale s (the solver minimises f/s).
    pub scale: f64,
    /// Whether s is the start's guess (no scale declared by the problem):
    /// the KKT test is then relative to max(s, |f|), so a run whose f
    /// grows far above its start's (HS080: f₀ = e⁻⁸, f* = 0.054) is not
    /// held to a stationarity below its differences' noise. A declared
    /// scale is the problem's units and is kept as it is.
    // Left out when false (every design run's), so a checkpoint written
    // before the field existed reads back to the same bytes (its checksum).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub guessed_scale: bool,
    pub evaluations: usize,
    pub seconds: f64,
    pub history: Vec<IterRecord>,
}

impl SqpState {
    /// A Jacobian made whole at x (no column kept).
    fn set_jac(&mut self, j: Jacobian) {
        self.jac = j;
        self.kept.clear();
    }

    /// The KKT tolerance in the solver's units at the current point (see
    /// `guessed_scale`).
    fn kkt_tolerance(&self, set: &SqpSettings) -> f64 {
        set.kkt_tolerance * kkt_growth(self.guessed_scale, self.e.f)
    }

    /// What a state saved by a run with `settings` can hold beyond
    /// [`SqpState::validate`]: a trust box that never grows past its
    /// initial size.
    pub fn fits(&self, settings: &SqpSettings) -> Result<(), String> {
        if !(self.trust >= TRUST_MIN) {
            return Err(format!(
                "trust = {}: the box never shrinks below {TRUST_MIN:e}",
                show(self.trust)
            ));
        }
        if self.trust > settings.initial_trust {
            return Err(format!(
                "trust = {}: the box never grows past its initial {}",
                show(self.trust),
                show(settings.initial_trust)
            ));
        }
        Ok(())
    }

    /// Whether the state's point evaluates to the values it holds, as the
    /// run would see them on going on (in the derivative context made
    /// afresh at `base_x`, or on the point's own slew where x is the base):
    /// f, every g and h within 1e-9 relative (`REPRODUCE_TOLERANCE`). A state
    /// whose checksum was made again after its values were edited (or
    /// written by a build whose arithmetic differs) would go on to another
    /// result than the run it claims to continue; this costs one or two
    /// evaluations, not counted (the resumed run counts as the one that
    /// was not interrupted). Call after [`SqpState::validate`].
    pub fn reproduces<P: NlpProblem + ?Sized>(&self, p: &P) -> Result<(), String> {
        let sp = Scaled {
            inner: p,
            scale: self.scale,
        };
        // (A problem without contexts evaluates afresh, as its run does.)
        let context = (self.base_x != self.x)
            .then(|| sp.derivative_context(&self.base_x))
            .flatten();
        let e = match context {
            Some(ctx) => sp.evaluate_near(&ctx, &self.x),
            None => sp.evaluate(&self.x),
        }
        .map_err(|e| {
            format!(
                "x cannot be evaluated ({}): the state is not one a run reached",
                e.0
            )
        })?;
        let off = |name: String, held: f64, fresh: f64| {
            // A fresh value that is not finite never matches (inf ≤ inf).
            if fresh.is_finite()
                && (held - fresh).abs()
                    <= REPRODUCE_TOLERANCE * held.abs().max(fresh.abs()).max(1e-300)
            {
                Ok(())
            } else {
                Err(format!(
                    "{name} = {}, but x evaluates to {}: the values were edited or made by another build",
                    show(held),
                    show(fresh)
                ))
            }
        };
        off("e.f".into(), self.e.f, e.f)?;
        for (i, (a, b)) in self.e.g.iter().zip(&e.g).enumerate() {
            off(format!("e.g[{i}]"), *a, *b)?;
        }
        for (i, (a, b)) in self.e.h.iter().zip(&e.h).enumerate() {
            off(format!("e.h[{i}]"), *a, *b)?;
        }
        Ok(())
    }

    /// Checks a state read from outside (a checkpoint) against the problem's
    /// sizes and the solver's invariants; the error names the field.
    pub fn validate<P: NlpProblem + ?Sized>(&self, p: &P) -> Result<(), String> {
        let (n, mg, mh) = (p.num_vars(), p.num_ineq(), p.num_eq());
        let len = |name: &str, got: usize, want: usize| {
            if got == want {
                Ok(())
            } else {
                Err(format!("{name}: length {got}, expected {want}"))
            }
        };
        len("x", self.x.len(), n)?;
        len("base_x", self.base_x.len(), n)?;
        len("e.g", self.e.g.len(), mg)?;
        len("e.h", self.e.h.len(), mh)?;
        len("jac.df", self.jac.df.len(), n)?;
        len("jac.dg", self.jac.dg.len(), mg)?;
        len("jac.dh", self.jac.dh.len(), mh)?;
        for (i, r) in self.jac.dg.iter().chain(&self.jac.dh).enumerate() {
            len(&format!("jac row {i}"), r.len(), n)?;
        }
        len("lambda_g", self.lambda_g.len(), mg)?;
        len("lambda_h", self.lambda_h.len(), mh)?;
        len("bound_multipliers", self.bound_multipliers.len(), n)?;
        if !self.kept.is_empty() {
            len("kept", self.kept.len(), n)?;
        }
        if let Some(i) = self.kept.iter().position(|&k| k > KEPT_MAX) {
            return Err(format!(
                "kept[{i}] = {}: a column is kept at most {KEPT_MAX} steps in a row",
                self.kept[i]
            ));
        }
        if let Some(i) = self
            .disagreed
            .iter()
            .position(|(f, t)| !(f.is_finite() && *t >= 0.0 && t.is_finite()))
        {
            return Err(format!(
                "disagreed[{i}] = ({}, {}): an objective and an infeasibility ≥ 0, both finite",
                show(self.disagreed[i].0),
                show(self.disagreed[i].1)
            ));
        }
        if self.futile_checks > FUTILE_CHECKS + 1 {
            return Err(format!(
                "futile_checks = {}: a run ends at {}",
                self.futile_checks,
                FUTILE_CHECKS + 1
            ));
        }
        // The first disagreement is never futile, and each is recorded.
        if self.futile_checks > 0 && usize::from(self.futile_checks) >= self.disagreed.len() {
            return Err(format!(
                "futile_checks = {}: more than the {} disagreement(s) recorded after the first",
                self.futile_checks,
                self.disagreed.len().saturating_sub(1)
            ));
        }
        if self.b.nrows() != n || self.b.ncols() != n {
            return Err(format!(
                "b: {}×{}, expected {n}×{n}",
                self.b.nrows(),
                self.b.ncols()
            ));
        }
        super::within_bounds(&self.x, p)?;
        let finite = |name: &str, v: &[f64]| match v.iter().position(|a| !a.is_finite()) {
            Some(i) => Err(format!("{name}[{i}] is not finite")),
            None => Ok(()),
        };
        finite("e.g", &self.e.g)?;
        finite("e.h", &self.e.h)?;
        finite("b", self.b.as_slice())?;
        if !self.e.f.is_finite() {
            return Err("e.f is not finite".into());
        }
        super::within_bounds(&self.base_x, p).map_err(|e| format!("base_x: {e}"))?;
        finite("jac.df", &self.jac.df)?;
        for (i, r) in self.jac.dg.iter().chain(&self.jac.dh).enumerate() {
            finite(&format!("jac row {i}"), r)?;
        }
        finite("lambda_g", &self.lambda_g)?;
        finite("lambda_h", &self.lambda_h)?;
        finite("bound_multipliers", &self.bound_multipliers)?;
        if let Some(i) = self.lambda_g.iter().position(|l| *l < 0.0) {
            return Err(format!(
                "lambda_g[{i}] = {} < 0: an inequality's multiplier is never negative",
                self.lambda_g[i]
            ));
        }
        // The damped BFGS keeps B symmetric positive definite up to the
        // round-off of hundreds of updates, which the QP's regularisation
        // covers (two_beam's case 3 wrote a B with a last pivot of −3e-12
        // at iteration 330, and its resume was refused); a B that is not
        // positive definite even so would make the QP unbounded or its
        // direction ascend.
        let asym = (&self.b - self.b.transpose()).amax();
        if asym > 1e-8 * self.b.amax().max(1e-300) {
            return Err(format!("b is not symmetric (|B − Bᵀ| up to {asym:e})"));
        }
        let n = self.b.nrows();
        // The regularisation makes even B = 0 factor, which no update or
        // reset writes; a diagonal entry within round-off of 0 may be a
        // run's (a near-null direction along one variable).
        let reg = DMatrix::identity(n, n) * regularisation(&self.b);
        if !((0..n).any(|i| self.b[(i, i)] > 0.0)) {
            return Err("b has no positive diagonal entry: it is not positive definite".into());
        }
        if ((&self.b + self.b.transpose()).scale(0.5) + reg)
            .cholesky()
            .is_none()
        {
            return Err("b is not positive definite".into());
        }
        if !(self.rho >= RHO_START && self.rho <= RHO_MAX) {
            return Err(format!(
                "rho = {} is outside [{}, {}]",
                show(self.rho),
                show(RHO_START),
                show(RHO_MAX)
            ));
        }
        if !(self.trust > 0.0 && self.trust.is_finite()) {
            return Err(format!("trust = {} must be positive", show(self.trust)));
        }
        if !(self.scale > 0.0 && self.scale.is_finite()) {
            return Err(format!("scale = {} must be positive", show(self.scale)));
        }
        if !(self.noise > 0.0 && self.noise < 1.0) {
            return Err(format!("noise = {} must be in (0, 1)", show(self.noise)));
        }
        if self.history.len() != self.iteration {
            return Err(format!(
                "history has {} records for iteration {}",
                self.history.len(),
                self.iteration
            ));
        }
        super::counts_within(&[
            ("iteration", self.iteration),
            ("evaluations", self.evaluations),
            ("slow_iterations", self.slow_iterations),
        ])?;
        // What a run can have written: a crawl count below its limit (it
        // is reset there), a count of evaluations at least the last
        // iteration's, a wall time and a KKT residual ≥ 0.
        if self.slow_iterations >= SLOW_LIMIT {
            return Err(format!(
                "slow_iterations = {}: a crawl is cut at {SLOW_LIMIT}",
                self.slow_iterations
            ));
        }
        if let Some(last) = self.history.last() {
            if self.evaluations < last.evaluations {
                return Err(format!(
                    "evaluations = {}: fewer than iteration {} had made ({})",
                    self.evaluations, last.iteration, last.evaluations
                ));
            }
        }
        if !(self.seconds >= 0.0 && self.seconds <= super::MAX_SECONDS) {
            return Err(format!(
                "seconds = {}: a wall time is a number from 0 to {}",
                show(self.seconds),
                show(super::MAX_SECONDS)
            ));
        }
        if !(self.kkt >= 0.0) {
            return Err(format!("kkt = {}: a KKT residual is ≥ 0", show(self.kkt)));
        }
        // The noise is the problem's own, or the estimate (capped at 1e-4).
        let own_noise = p.noise();
        if own_noise.is_some_and(|v| v != self.noise)
            || (own_noise.is_none() && self.noise > super::fd::NOISE_MAX)
        {
            return Err(format!(
                "noise = {}: not the problem's ({})",
                show(self.noise),
                own_noise.map_or_else(
                    || format!("an estimate of at most {}", show(super::fd::NOISE_MAX)),
                    show
                )
            ));
        }
        Ok(())
    }
}

/// Σgᵢ⁺ + Σ|hⱼ| (scaled units).
fn infeasibility(e: &Evaluation) -> f64 {
    e.g.iter().map(|v| v.max(0.0)).sum::<f64>() + e.h.iter().map(|v| v.abs()).sum::<f64>()
}

/// Whether the point (f, infeasibility) `p` improves the ℓ1 merit at ρ on
/// every point of `earlier` (by more than round-off).
fn improves(earlier: &[(f64, f64)], p: (f64, f64), rho: f64) -> bool {
    let m = |(f, t): (f64, f64)| f + rho * t;
    earlier
        .iter()
        .all(|&q| m(p) < m(q) - 1e-9 * m(q).abs().max(1.0))
}

fn is_zero(v: &u8) -> bool {
    *v == 0
}

/// The largest difference between two evaluations of one point (f and
/// every g and h; scaled units).
fn disagreement(a: &Evaluation, b: &Evaluation) -> f64 {
    let worst = |u: &[f64], v: &[f64]| {
        u.iter()
            .zip(v)
            .fold(0.0, |w, (p, q)| f64::max(w, (p - q).abs()))
    };
    (a.f - b.f)
        .abs()
        .max(worst(&a.g, &b.g))
        .max(worst(&a.h, &b.h))
}

/// The penalty ρ at the start and at most (scaled units: f/s is of order
/// one, and ρ grows whenever a multiplier reaches it).
const RHO_START: f64 = 1.0;
const RHO_MAX: f64 = 1e9;

/// The QP's answer at one point.
struct Direction {
    d: Vec<f64>,
    lambda_g: Vec<f64>,
    lambda_h: Vec<f64>,
    /// μ with ∇f + J_gᵀλ + J_hᵀν − μ ≈ 0 (positive at a lower bound).
    mu: Vec<f64>,
    /// Linearised violation Σv + Σw left by the QP.
    elastic: f64,
    /// A trust-box row is binding (the step is cut by the box).
    at_trust: bool,
}

impl Sqp {
    /// A solver with validated settings.
    pub fn new(settings: SqpSettings) -> Result<Self, SettingsError> {
        Ok(Sqp {
            settings: settings.validated()?,
        })
    }

    pub fn settings(&self) -> &SqpSettings {
        &self.settings
    }

    /// Minimises from x0 (projected into the bounds).
    pub fn minimize<P: NlpProblem + ?Sized>(
        &self,
        p: &P,
        x0: &[f64],
        observers: &mut [&mut dyn Observer],
    ) -> OptResult {
        match self.start(p, x0) {
            Ok(state) => self.run(p, state, observers, &mut |_| true),
            Err(r) => *r,
        }
    }

    /// The state before the first iteration: the start evaluated, noise
    /// estimated, the objective scale fixed, derivatives taken.
    pub fn start<P: NlpProblem + ?Sized>(
        &self,
        p: &P,
        x0: &[f64],
    ) -> Result<SqpState, Box<OptResult>> {
        let clock = Instant::now();
        let set = &self.settings;
        let (lo, hi) = p.bounds();
        let x0 = project(x0, &lo, &hi);
        let mut ctx = Counted::new(p, 0, p.noise().unwrap_or(1e-15), &set.fd, set.fd.central);
        let failed = |x: Vec<f64>, evals: usize| {
            Box::new(OptResult::failed(x, evals, clock.elapsed().as_secs_f64()))
        };
        let Ok(e) = ctx.eval(&x0) else {
            return Err(failed(x0, ctx.evaluations()));
        };
        if p.noise().is_none() && p.jacobian(&x0).is_none() {
            ctx.noise = estimate_noise(p, &x0, &e, &ctx.count);
        }
        ctx.base = p.derivative_context(&x0);
        let Ok(jac) = ctx.derivatives(&x0, &e) else {
            return Err(failed(x0, ctx.evaluations()));
        };
        let check = match p.objective_scale() {
            None => ctx.start_differences(&x0, &e, &jac.df),
            Some(_) => None,
        };
        let g = gradient_scale(e.f, &jac.df, check.as_ref());
        let (scale, guessed_scale) = choose_scale(p.objective_scale(), e.f, g);
        let mut e = e;
        let mut jac = jac;
        e.f /= scale;
        for v in &mut jac.df {
            *v /= scale;
        }
        let n = x0.len();
        Ok(SqpState {
            base_x: x0.clone(),
            slow_iterations: 0,
            x: x0,
            e,
            jac,
            kept: Vec::new(),
            disagreed: Vec::new(),
            futile_checks: 0,
            b: DMatrix::identity(n, n),
            b_fresh: true,
            trust: set.initial_trust,
            rho: RHO_START.max(set.min_penalty),
            lambda_g: vec![0.0; p.num_ineq()],
            lambda_h: vec![0.0; p.num_eq()],
            bound_multipliers: vec![0.0; n],
            iteration: 0,
            kkt: f64::INFINITY,
            central: ctx.central,
            noise: ctx.noise,
            scale,
            guessed_scale,
            evaluations: ctx.evaluations(),
            seconds: clock.elapsed().as_secs_f64(),
            history: Vec::new(),
        })
    }

    /// Iterates from `state` until a stop; `checkpoint` sees the state
    /// before every iteration after the first and may interrupt the run by
    /// returning false ([`Status::Interrupted`]). Running on from a saved
    /// state gives bit for bit the run that was not interrupted.
    pub fn run<P: NlpProblem + ?Sized>(
        &self,
        p: &P,
        state: SqpState,
        observers: &mut [&mut dyn Observer],
        checkpoint: &mut dyn FnMut(&SqpState) -> bool,
    ) -> OptResult {
        let clock = Instant::now();
        let set = &self.settings;
        let sp = Scaled {
            inner: p,
            scale: state.scale,
        };
        let (lo, hi) = p.bounds();
        let mut s = state;
        let seconds_before = s.seconds;
        let mut ctx = Counted::new(&sp, s.evaluations, s.noise, &set.fd, s.central);
        ctx.base = sp.derivative_context(&s.base_x);
        let first = s.iteration;
        let status;
        loop {
            if s.iteration > first {
                s.evaluations = ctx.evaluations();
                s.central = ctx.central;
                s.seconds = seconds_before + clock.elapsed().as_secs_f64();
                if !checkpoint(&s) {
                    status = Status::Interrupted;
                    break;
                }
            }
            if s.iteration >= set.max_iterations {
                status = Status::MaxIterations;
                break;
            }
            s.iteration += 1;
            match self.iterate(&mut s, &mut ctx, &lo, &hi) {
                Step::Accepted { step } => {
                    self.record(&mut s, observers, &ctx, step, 1.0);
                    let viol = max_violation(&s.e);
                    if is_unbounded(s.e.f, viol, set.feasibility_tolerance, &s.x, &lo, &hi) {
                        status = Status::Unbounded;
                        break;
                    }
                }
                Step::Stop(st) => {
                    let st = match st {
                        Status::Stalled => self.certify(&mut s, &mut ctx, &lo, &hi),
                        other => Some(other),
                    };
                    // Not ended after all (the test goes on from fresh
                    // derivatives or the point's own discretisation): the
                    // iteration is made again, so the history keeps one
                    // record per iteration (a checkpoint is checked on it).
                    let Some(st) = st else {
                        s.iteration -= 1;
                        continue;
                    };
                    status = st;
                    self.record(&mut s, observers, &ctx, 0.0, 0.0);
                    break;
                }
            }
        }
        s.evaluations = ctx.evaluations();
        let violation = max_violation(&s.e);
        OptResult {
            status,
            f: s.e.f * s.scale,
            lambda_g: s.lambda_g.iter().map(|v| v * s.scale).collect(),
            lambda_h: s.lambda_h.iter().map(|v| v * s.scale).collect(),
            bound_multipliers: s.bound_multipliers.iter().map(|v| v * s.scale).collect(),
            kkt_residual: s.kkt,
            max_violation: violation,
            g: s.e.g.clone(),
            h: s.e.h.clone(),
            x: s.x.clone(),
            iterations: s.iteration,
            phase1_iterations: 0,
            evaluations: s.evaluations,
            seconds: seconds_before + clock.elapsed().as_secs_f64(),
            objective_scale: s.scale,
            history: s.history,
            continuations: vec![],
        }
    }

    /// One iteration: QP steps inside a shrinking trust box until one is
    /// accepted (or a stop).
    fn iterate<P: NlpProblem + ?Sized>(
        &self,
        s: &mut SqpState,
        ctx: &mut Counted<'_, P>,
        lo: &[f64],
        hi: &[f64],
    ) -> Step {
        let set = &self.settings;
        let tol = set.feasibility_tolerance;
        let mut remedies_left = true;
        let mut rejections = 0;
        let mut refreshed = false;
        // Past the futile disagreements a run goes on from: the point's
        // own discretisation gets one KKT test, and the run ends
        // `unsettled` if it fails (a KKT point of its own converges).
        let mut last_chance = s.futile_checks > FUTILE_CHECKS;
        loop {
            let viol = max_violation(&s.e);
            let Some(dir) = self.direction(s, lo, hi) else {
                if !s.b_fresh {
                    reset_b(s);
                    continue;
                }
                if viol > tol && self.raise_penalty_for_feasibility(s, lo, hi) {
                    continue;
                }
                return Step::Stop(stall(viol, tol));
            };
            // The KKT test needs multipliers of the problem, not of the trust
            // box: where the box binds, they come from the same QP without it
            // (no evaluation; the step itself stays inside the box).
            let unboxed = if dir.at_trust {
                let (trust, rho) = (s.trust, s.rho);
                s.trust = f64::INFINITY;
                let d = self.direction(s, lo, hi);
                (s.trust, s.rho) = (trust, rho);
                d.filter(|d| !d.at_trust)
            } else {
                None
            };
            if let Some(m) = unboxed.as_ref().or((!dir.at_trust).then_some(&dir)) {
                s.kkt = kkt_residual(s, &m.lambda_g, &m.lambda_h, &m.mu, lo, hi);
                s.lambda_g.clone_from(&m.lambda_g);
                s.lambda_h.clone_from(&m.lambda_h);
                s.bound_multipliers.clone_from(&m.mu);
                // (An analytic Jacobian is asked for only where the test
                // passes: it may cost an evaluation.)
                let ktol = s.kkt_tolerance(set);
                if s.kkt <= ktol
                    && viol <= tol
                    && !cancels_unsettled(s, lo, hi, ktol, ctx.p.jacobian(&s.x).is_some())
                {
                    match self.difference_kept_columns(s, ctx) {
                        Some(true) => continue,
                        Some(false) => {}
                        None => return Step::Stop(stall(viol, tol)),
                    }
                    if self.differences_too_coarse(s, ctx) {
                        continue;
                    }
                    // Converged on a frozen discretisation made elsewhere:
                    // the point's own must agree with it (to
                    // `context_agreement` in f and every g), else the
                    // iteration goes on with the point's own — a
                    // discretisation can hide a feature (a new peak) that
                    // the point's own shows.
                    if !refreshed {
                        refreshed = true;
                        match self.own_discretisation_agrees(s, ctx) {
                            OwnCheck::Agrees => {}
                            OwnCheck::Disagrees => continue,
                            OwnCheck::Futile => {
                                last_chance = true;
                                continue;
                            }
                            OwnCheck::Failed => return Step::Stop(stall(viol, tol)),
                        }
                    }
                    return Step::Stop(Status::Converged);
                }
            }
            if last_chance {
                // The point's own discretisation failed its KKT test (or
                // the box left none): the residual reported is its own.
                if unboxed.is_none() && dir.at_trust {
                    s.kkt = held_kkt(s, lo, hi);
                }
                return Step::Stop(Status::Unsettled);
            }
            let dnorm = dir
                .d
                .iter()
                .zip(&s.x)
                .map(|(d, x)| d.abs() / x.abs().max(1.0))
                .fold(0.0, f64::max);
            let merit0 = merit(&s.e, s.rho);
            let pred = predicted_reduction(s, &dir.d);
            if dnorm <= 1e-15 || !(pred > 0.0) {
                if viol > tol && dir.elastic > 0.0 && !dir.at_trust {
                    if self.raise_penalty_for_feasibility(s, lo, hi) {
                        continue;
                    }
                    // The linearised violation cannot be reduced (not even
                    // by a QP that weighs it above everything): a local
                    // minimum of infeasibility.
                    return Step::Stop(Status::Infeasible);
                }
                // A remedy applied (central differences, or a fresh B) is
                // tried from a reopened box: the box may have shrunk to
                // where the QP's step is round-off (HS-like valleys ended
                // here with pred < 0 at |d| ~ 1e-11, the fresh B never
                // tried).
                if remedies_left {
                    let before = (ctx.central, s.b_fresh);
                    remedies_left = self.remedy(s, ctx);
                    if (ctx.central, s.b_fresh) != before {
                        s.trust = set.initial_trust.min(1.0);
                        continue;
                    }
                }
                if viol > tol && self.raise_penalty_for_feasibility(s, lo, hi) {
                    remedies_left = true;
                    continue;
                }
                return Step::Stop(stall(viol, tol));
            }
            let mut xt: Vec<f64> = (0..s.x.len())
                .map(|j| (s.x[j] + dir.d[j]).clamp(lo[j], hi[j]))
                .collect();
            let mut fresh = false;
            let ratio = match ctx.eval_trial_or_fresh(&xt) {
                Ok((et, f)) => {
                    fresh = f;
                    Some(((merit0 - merit(&et, s.rho)) / pred, et))
                }
                Err(_) => None,
            };
            // A trial the curved constraints reject, or hold back on the
            // trust box: see `Sqp::correct`.
            let ratio = match ratio {
                Some((r, et)) if r < set.armijo || held_back(r, dir.at_trust, viol, &et) => {
                    match self.correct(s, ctx, lo, hi, &dir.d, &xt, &et, merit0, pred) {
                        Some((xc, ec, rc, fc)) if rc > r => {
                            xt = xc;
                            fresh = fc;
                            Some((rc, ec))
                        }
                        _ => Some((r, et)),
                    }
                }
                other => other,
            };
            // A step accepted on a replay beyond the context's reach is
            // evaluated afresh (the rebase needs that anyway). A replay far
            // from its base keeps steps chosen for other dynamics and reads
            // other peaks, so the two often differ by percent and the run
            // goes on from the fresh values — but one whose own slew raises
            // the merit by more than max(1, |φ₀|) was judged on no slew of
            // its own and is rejected: one_beam_long's circular case once
            // took a step of 19 on one (f 4.3 → 0 on the replay, the
            // violation 3e-3 → 49 on its own slew) and never recovered.
            // (A trial its context could not evaluate was evaluated afresh,
            // and is judged by that, as a far one is.)
            let far = self.beyond_context(s, &xt) || fresh;
            let ratio = match ratio {
                Some((r, _)) if r >= set.armijo && ctx.base.is_some() && far && !fresh => match ctx
                    .eval(&xt)
                {
                    Ok(ef) if merit(&ef, s.rho) <= merit0 + merit0.abs().max(1.0) => Some((r, ef)),
                    _ => None,
                },
                other => other,
            };
            match ratio {
                Some((r, et)) if r >= set.armijo => {
                    if r > GOOD_RATIO && dir.at_trust {
                        s.trust = (2.0 * s.trust).min(set.initial_trust);
                    } else if r < POOR_RATIO {
                        s.trust = (0.5 * dnorm).max(TRUST_MIN);
                    }
                    // Crawling: accepted steps that gain nothing measurable
                    // while the KKT test is far off mean B has lost the
                    // problem's shape (a narrow valley); start it afresh.
                    let gain = r * pred;
                    if gain < 1e-9 * merit0.abs().max(1.0) && s.kkt > 10.0 * s.kkt_tolerance(set) {
                        s.slow_iterations += 1;
                    } else {
                        s.slow_iterations = 0;
                    }
                    if s.slow_iterations >= SLOW_LIMIT {
                        s.slow_iterations = 0;
                        // A crawl is either forward differences whose error
                        // (O(h·f″), above the KKT tolerance on a strongly
                        // curved problem) steers the QP — the steps stay
                        // on the trust box and the model never fits —, or
                        // B that lost the problem's shape: central
                        // differences first, then a fresh B.
                        if !ctx.go_central(&s.x) {
                            reset_b(s);
                        }
                    }
                    return match self.accept(s, ctx, (lo, hi), xt, et, &dir, far) {
                        Ok(step) => Step::Accepted { step },
                        Err(st) => Step::Stop(st),
                    };
                }
                _ => {
                    // Rejected (or not evaluable): shrink the box and try
                    // again from the same point.
                    let exhausted = s.trust <= TRUST_MIN || dnorm <= 2.0 * TRUST_MIN;
                    s.trust = (0.25 * dnorm).max(TRUST_MIN);
                    rejections += 1;
                    if exhausted || rejections >= set.max_line_search {
                        if remedies_left {
                            remedies_left = self.remedy(s, ctx);
                            s.trust = set.initial_trust.min(1.0);
                            rejections = 0;
                            continue;
                        }
                        if viol > tol && self.raise_penalty_for_feasibility(s, lo, hi) {
                            remedies_left = true;
                            rejections = 0;
                            continue;
                        }
                        return Step::Stop(stall(viol, tol));
                    }
                }
            }
        }
    }

    /// Second-order corrections (Fletcher) of a rejected trial x + d (or
    /// of an accepted one that [`held_back`] on the trust box; the
    /// correction replaces it only where its ratio is higher): a
    /// step rejected because the constraints curve away from their
    /// linearisation (the Maratos effect near a solution, or a strongly
    /// curved active constraint anywhere) is corrected by the QP with the
    /// constraints' values at the trial point, c(xₜ) − J(xₜ − x). While a
    /// correction is still rejected but lowers the violation, it is
    /// corrected again from its own point (at most [`CORRECTIONS`], one
    /// evaluation each against n + 1 for a shorter iteration). On the
    /// residual windows just after T_req (one_beam's circular case 3,
    /// two_beam_payload's) the violation of a first trial grows as |d|²,
    /// and one correction held the steps to ~2e-2 for hundreds of
    /// iterations. Returns the accepted point, its evaluation, merit ratio
    /// and whether it was evaluated afresh ([`Counted::eval_trial_or_fresh`]).
    #[allow(clippy::too_many_arguments)] // the step's natural inputs
    fn correct<P: NlpProblem + ?Sized>(
        &self,
        s: &mut SqpState,
        ctx: &mut Counted<'_, P>,
        lo: &[f64],
        hi: &[f64],
        d: &[f64],
        xt: &[f64],
        et: &Evaluation,
        merit0: f64,
        pred: f64,
    ) -> Option<(Vec<f64>, Evaluation, f64, bool)> {
        let set = &self.settings;
        let (mut xk, mut ek) = (xt.to_vec(), et.clone());
        for k in 0..CORRECTIONS {
            // The first correction uses the QP's step d (the trial may be
            // clamped to the bounds); later ones their own step from x.
            let step: Vec<f64> = if k == 0 {
                d.to_vec()
            } else {
                xk.iter().zip(&s.x).map(|(a, b)| a - b).collect()
            };
            // c(xₖ) − J(xₖ − x), row by row.
            let shifted = |values: &[f64], rows: &[Vec<f64>]| -> Vec<f64> {
                values
                    .iter()
                    .zip(rows)
                    .map(|(v, row)| v - row.iter().zip(&step).map(|(a, b)| a * b).sum::<f64>())
                    .collect()
            };
            let (gc, hc) = (shifted(&ek.g, &s.jac.dg), shifted(&ek.h, &s.jac.dh));
            // The correction's QP may raise ρ; the merit is the step's.
            let rho = s.rho;
            let c = self.direction_with(s, lo, hi, &gc, &hc);
            s.rho = rho;
            let c = c?;
            let xc: Vec<f64> = (0..s.x.len())
                .map(|j| (s.x[j] + c.d[j]).clamp(lo[j], hi[j]))
                .collect();
            let (ec, fresh) = ctx.eval_trial_or_fresh(&xc).ok()?;
            let rc = (merit0 - merit(&ec, s.rho)) / pred;
            if rc >= set.armijo {
                return Some((xc, ec, rc, fresh));
            }
            if !(max_violation(&ec) < max_violation(&ek)) {
                return None;
            }
            (xk, ek) = (xc, ec);
        }
        None
    }

    /// Before an iteration ends at an infeasible point (stalled, or a
    /// claimed local minimum of the violation): a QP that weighs the
    /// violation far above the objective (ρ at its maximum) tells whether
    /// the linearised violation can still fall. If it can (by 1 % or more),
    /// ρ was too small — the objective outweighed the violation, so the
    /// step stood still — and it grows tenfold, the box opens again and the
    /// iteration goes on; ρ never falls, so this ends. Only paths that
    /// would otherwise stop infeasible pass here.
    fn raise_penalty_for_feasibility(&self, s: &mut SqpState, lo: &[f64], hi: &[f64]) -> bool {
        if s.rho >= RHO_MAX {
            return false;
        }
        let now: f64 = s.e.g.iter().map(|g| g.max(0.0)).sum::<f64>()
            + s.e.h.iter().map(|h| h.abs()).sum::<f64>();
        let (rho, trust) = (s.rho, s.trust);
        s.rho = RHO_MAX;
        s.trust = self.settings.initial_trust;
        let probe = self.direction(s, lo, hi);
        s.rho = rho;
        match probe {
            Some(p) if p.elastic < 0.99 * now => {
                s.rho = (10.0 * rho).min(RHO_MAX);
                true
            }
            _ => {
                s.trust = trust;
                false
            }
        }
    }

    /// Whether x is beyond the reach of the context made at `base_x`
    /// (`context_refresh`, relative to max(1, |base_x|) per variable).
    fn beyond_context(&self, s: &SqpState, x: &[f64]) -> bool {
        let reach = self.settings.context_refresh;
        x.iter()
            .zip(&s.base_x)
            .any(|(a, b)| (a - b).abs() > reach * b.abs().max(1.0))
    }

    /// Whether the point's own discretisation agrees with the frozen one
    /// its values and KKT test were made on (to `context_agreement` in f
    /// and every g and h): trivially so without a context or where the
    /// context is the point's own. When they disagree, the point's own
    /// evaluation and derivatives replace them ([`OwnCheck::Disagrees`], or
    /// [`OwnCheck::Futile`] once more than [`FUTILE_CHECKS`]
    /// disagreements in a row came at points whose own merit did not
    /// improve on the best earlier disagreeing point's: discretisations
    /// that each miss a peak the next one shows do not settle, and the
    /// design run's KS form reads no peaks at samples).
    fn own_discretisation_agrees<P: NlpProblem + ?Sized>(
        &self,
        s: &mut SqpState,
        ctx: &mut Counted<'_, P>,
    ) -> OwnCheck {
        if ctx.base.is_none() || s.base_x == s.x {
            return OwnCheck::Agrees;
        }
        let x = s.x.clone();
        let Ok((e, j)) = ctx
            .rebase(&x, s.e.clone())
            .and_then(|e| ctx.derivatives(&x, &e).map(|j| (e, j)))
        else {
            return OwnCheck::Failed;
        };
        if disagreement(&e, &s.e) > self.settings.context_agreement {
            let point = (e.f, infeasibility(&e));
            s.base_x = x;
            s.e = e;
            s.set_jac(j);
            s.futile_checks = if improves(&s.disagreed, point, s.rho) {
                0
            } else {
                s.futile_checks + 1
            };
            s.disagreed.push(point);
            if s.futile_checks > FUTILE_CHECKS {
                return OwnCheck::Futile;
            }
            return OwnCheck::Disagrees;
        }
        OwnCheck::Agrees
    }

    /// A run about to end `stalled` (feasible, no acceptable step) is
    /// tested once more with the multipliers that fit the KKT conditions
    /// best at its point ([`best_multipliers`]): the last QP's are one
    /// choice of many, and a stall leaves them from a QP whose active set
    /// flips between nearly active rows (two_beam_payload's circular case
    /// ended with KKT residuals between 9e-5 and 4e-3 at points 1e-8
    /// apart, with f settled to 1e-12). Where the best ones pass the test
    /// the point is a KKT point: `converged`, once its own discretisation
    /// agrees. `None`: it did not agree, go on from its own.
    fn certify<P: NlpProblem + ?Sized>(
        &self,
        s: &mut SqpState,
        ctx: &mut Counted<'_, P>,
        lo: &[f64],
        hi: &[f64],
    ) -> Option<Status> {
        // Kept columns are differenced first: a stall on them may be
        // theirs, so the iteration goes on from the fresh ones.
        match self.difference_kept_columns(s, ctx) {
            Some(true) => return None,
            Some(false) => {}
            None => return Some(Status::Stalled),
        }
        // The residual of the multipliers held, at this point and on its
        // Jacobian: the one held may be of another point or discretisation
        // (a rebase since, or a QP that failed).
        s.kkt = held_kkt(s, lo, hi);
        if let Some((lg, lh, mu)) = best_multipliers(&s.x, &s.e, &s.jac, lo, hi, ROUND_OFF_CUT) {
            let kkt = kkt_residual(s, &lg, &lh, &mu, lo, hi);
            if !(kkt >= s.kkt) {
                s.kkt = kkt;
                (s.lambda_g, s.lambda_h, s.bound_multipliers) = (lg, lh, mu);
            }
        }
        let tol = s.kkt_tolerance(&self.settings);
        if !(s.kkt <= tol) || cancels_unsettled(s, lo, hi, tol, ctx.p.jacobian(&s.x).is_some()) {
            return Some(Status::Stalled);
        }
        if self.differences_too_coarse(s, ctx) {
            return None;
        }
        match self.own_discretisation_agrees(s, ctx) {
            OwnCheck::Agrees => Some(Status::Converged),
            OwnCheck::Disagrees => None,
            // Tested once more on the point's own (see `iterate`).
            OwnCheck::Futile => None,
            OwnCheck::Failed => Some(Status::Stalled),
        }
    }

    /// Before a test that ends the run: the Jacobian's kept columns are
    /// differenced at x. `Some(true)`: they were (test again), `Some(false)`:
    /// none was kept, `None`: x no longer differentiates.
    fn difference_kept_columns<P: NlpProblem + ?Sized>(
        &self,
        s: &mut SqpState,
        ctx: &mut Counted<'_, P>,
    ) -> Option<bool> {
        if s.kept.is_empty() {
            return Some(false);
        }
        let fresh: Vec<bool> = s.kept.iter().map(|&k| k == 0).collect();
        let (j, _) = ctx
            .derivatives_keeping(&s.x, &s.e, Some((&s.jac, &fresh)))
            .ok()?;
        s.set_jac(j);
        Some(true)
    }

    /// Whether a KKT test just passed rests on forward differences too
    /// coarse for it; if so they become central (the Jacobian at the point
    /// is made again) and the test must be passed again. A forward
    /// difference of step hⱼ errs in ∂L/∂xⱼ by about ½hⱼ|∂²L/∂xⱼ²|, and B
    /// is the estimate of ∇²L at hand: where that error exceeds the KKT
    /// tolerance the test measured the differences, not the point
    /// (Rosenbrock's function with the slews' noise, steps of 1e-5, was
    /// `converged` with |∇f| = 4e-3, the error ½·1e-5·800).
    fn differences_too_coarse<P: NlpProblem + ?Sized>(
        &self,
        s: &mut SqpState,
        ctx: &mut Counted<'_, P>,
    ) -> bool {
        let Some(h) = ctx.forward_step(&s.x) else {
            return false;
        };
        let error = (0..s.x.len())
            .map(|j| 0.5 * h * s.x[j].abs().max(1.0) * s.b[(j, j)].abs())
            .fold(0.0, f64::max);
        if !(error > s.kkt_tolerance(&self.settings)) || !ctx.go_central(&s.x) {
            return false;
        }
        if let Ok(j) = ctx.derivatives(&s.x, &s.e) {
            s.set_jac(j);
        }
        true
    }

    /// After no progress: forward differences become central (their error
    /// is the likely cause near a solution), then B is reset. Returns
    /// whether a remedy is left for the next failure.
    fn remedy<P: NlpProblem + ?Sized>(&self, s: &mut SqpState, ctx: &mut Counted<'_, P>) -> bool {
        if ctx.go_central(&s.x) {
            if let Ok(j) = ctx.derivatives(&s.x, &s.e) {
                s.set_jac(j);
            }
            return true;
        }
        if !s.b_fresh {
            reset_b(s);
        }
        false
    }

    /// Moves to an accepted trial point: its evaluation (fresh where it is
    /// `far` from the context's base, which is then made anew there),
    /// derivatives, the BFGS update.
    #[allow(clippy::too_many_arguments)] // the step's natural inputs
    fn accept<P: NlpProblem + ?Sized>(
        &self,
        s: &mut SqpState,
        ctx: &mut Counted<'_, P>,
        (lo, hi): (&[f64], &[f64]),
        xt: Vec<f64>,
        et: Evaluation,
        dir: &Direction,
        far: bool,
    ) -> Result<f64, Status> {
        let set = &self.settings;
        let stalled = || stall(max_violation(&s.e), set.feasibility_tolerance);
        let step = xt
            .iter()
            .zip(&s.x)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        // Keep the context (a frozen discretisation) while the iterates stay
        // near the point it was made at: the problem is then one smooth
        // function, and the final iterations converge on it.
        // A step that far was evaluated afresh already (see `iterate`).
        if far {
            ctx.rebase_evaluated(&xt);
            s.base_x.clone_from(&xt);
        }
        // A variable the step left on a bound whose multiplier holds it
        // there (beyond the KKT tolerance) keeps its column from x, up to
        // KEPT_MAX steps in a row: a design's gains sit on their bounds
        // for most of a run, up to half its variables. The column is
        // differenced afresh before the tests that end a run (converged,
        // and a stall's certification). Nothing carries over a new
        // context (another discretisation) or a switch to central
        // differences in this iteration (a crawl's remedy).
        let held = s.kkt_tolerance(set);
        let fresh_scheme = (far && ctx.base.is_some()) || ctx.central != s.central;
        let on_bound =
            |a: f64, b: f64| b.is_finite() && (a - b).abs() <= ON_BOUND * b.abs().max(1.0);
        let kept_before = |j: usize| s.kept.get(j).copied().unwrap_or(0);
        let keep: Vec<bool> = (0..xt.len())
            .map(|j| {
                let held_at = |x: &[f64]| {
                    (on_bound(x[j], lo[j]) && dir.mu[j] > held)
                        || (on_bound(x[j], hi[j]) && dir.mu[j] < -held)
                };
                !fresh_scheme && held_at(&xt) && held_at(&s.x) && kept_before(j) < KEPT_MAX
            })
            .collect();
        let from = keep.contains(&true).then_some((&s.jac, keep.as_slice()));
        let Ok((jac_new, any_kept)) = ctx.derivatives_keeping(&xt, &et, from) else {
            return Err(stalled());
        };
        let kept_new: Vec<u8> = if any_kept {
            (0..xt.len())
                .map(|j| if keep[j] { kept_before(j) + 1 } else { 0 })
                .collect()
        } else {
            Vec::new()
        };
        // BFGS on ∇ₓL with the step's multipliers at both ends.
        let grad_l = |j: &Jacobian| {
            DVector::from_fn(s.x.len(), |i, _| {
                j.df[i]
                    + j.dg
                        .iter()
                        .zip(&dir.lambda_g)
                        .map(|(r, l)| r[i] * l)
                        .sum::<f64>()
                    + j.dh
                        .iter()
                        .zip(&dir.lambda_h)
                        .map(|(r, l)| r[i] * l)
                        .sum::<f64>()
            })
        };
        let sx = DVector::from_fn(s.x.len(), |i, _| xt[i] - s.x[i]);
        // A kept column measures no change (yⱼ = 0, as sⱼ ≈ 0); one made
        // again after being kept measures its change over those steps.
        // The model's own (B s)ⱼ in their place measured worse (slews of
        // the seven one-beam problems / nine variants: 9 314 / 11 707 as
        // it is, 12 532 / 17 862 for both kinds, 9 305 / 12 435 for the
        // made-again ones only).
        let yx = grad_l(&jac_new) - grad_l(&s.jac);
        if s.b_fresh {
            let (sy, yy) = (sx.dot(&yx), yx.dot(&yx));
            if sy > 0.0 && yy > 0.0 {
                s.b = DMatrix::identity(s.x.len(), s.x.len()) * (yy / sy);
            }
        }
        bfgs_update(&mut s.b, &sx, &yx);
        s.b_fresh = false;
        s.x = xt;
        s.e = et;
        s.jac = jac_new;
        s.kept = kept_new;
        Ok(step)
    }

    fn record<P: NlpProblem + ?Sized>(
        &self,
        s: &mut SqpState,
        observers: &mut [&mut dyn Observer],
        ctx: &Counted<'_, P>,
        step: f64,
        alpha: f64,
    ) {
        let rec = IterRecord {
            iteration: s.iteration,
            phase: 2,
            f: s.e.f * s.scale,
            infeasibility: s.e.g.iter().map(|v| v.max(0.0)).sum::<f64>()
                + s.e.h.iter().map(|v| v.abs()).sum::<f64>(),
            max_violation: max_violation(&s.e),
            kkt: s.kkt,
            step,
            line_search_alpha: alpha,
            evaluations: ctx.evaluations(),
        };
        for o in observers.iter_mut() {
            o.observe(&rec);
        }
        s.history.push(rec);
    }

    /// Solves the direction QP at the state's point, inside the trust box;
    /// raises ρ (kept in the state) when a larger one shows that the
    /// linearised constraints can be met.
    fn direction(&self, s: &mut SqpState, lo: &[f64], hi: &[f64]) -> Option<Direction> {
        let (g, h) = (s.e.g.clone(), s.e.h.clone());
        self.direction_with(s, lo, hi, &g, &h)
    }

    /// The direction QP with the constraints' constant terms `gc`, `hc`
    /// (their values at x; other values give the second-order correction).
    fn direction_with(
        &self,
        s: &mut SqpState,
        lo: &[f64],
        hi: &[f64],
        gc: &[f64],
        hc: &[f64],
    ) -> Option<Direction> {
        let n = s.x.len();
        let mh = s.e.h.len();
        // The inequality rows some step in the box could violate; a row with
        // g + Σⱼ|∂g/∂xⱼ|·wⱼ < 0 (wⱼ the box's half-width) holds for every
        // step, so it is left out with its elastic variable (both would be
        // zero, as its multiplier is). A design has a row per window of
        // every time maximum, most far from their limits: the QP keeps the
        // size of the rows that can bind.
        let reach: Vec<f64> = (0..n)
            .map(|j| {
                let tr = s.trust * s.x[j].abs().max(1.0);
                let up = (hi[j] - s.x[j]).max(0.0).min(tr);
                let down = (s.x[j] - lo[j]).max(0.0).min(tr);
                up.max(down)
            })
            .collect();
        let kept: Vec<usize> = (0..s.e.g.len())
            .filter(|&i| {
                let most: f64 = s.jac.dg[i]
                    .iter()
                    .zip(&reach)
                    .map(|(a, w)| if *a == 0.0 { 0.0 } else { a.abs() * w })
                    .sum();
                !(gc[i] + most < -REDUNDANT_ROW)
            })
            .collect();
        // The QP on a working set of the rows (each with its elastic
        // variable): a row left out that the answer violates is added
        // and the QP solved again, so the answer is the QP's on every
        // kept row (an optimum that meets the rows left out is optimal
        // with them, their elastic variables and duals 0). A design
        // keeps ~150 rows of which a handful bind, and Clarabel's time
        // grows with the rows and their elastic variables. `solve_on`
        // solves it on the rows `rows_in` (a subset of `kept`).
        let solve_on = |rows_in: &[usize], rho: f64| -> Option<Direction> {
            let mg = rows_in.len();
            let nv = n + mg + mh;
            // A regularised B (Powell's damping keeps it positive definite; the
            // floor guards round-off).
            let reg = regularisation(&s.b);
            let mut h = vec![vec![0.0; nv]; nv];
            for (i, row) in h.iter_mut().enumerate().take(n) {
                for (k, v) in row.iter_mut().enumerate().take(n) {
                    *v = s.b[(i, k)];
                }
                row[i] += reg;
            }
            let mut rows: Vec<Vec<f64>> = Vec::new();
            let mut rhs: Vec<f64> = Vec::new();
            for (k, &i) in rows_in.iter().enumerate() {
                let mut r = vec![0.0; nv];
                r[..n].copy_from_slice(&s.jac.dg[i]);
                r[n + k] = -1.0;
                rows.push(r);
                rhs.push(-gc[i]);
            }
            for j in 0..mh {
                let mut r = vec![0.0; nv];
                r[..n].copy_from_slice(&s.jac.dh[j]);
                r[n + mg + j] = -1.0;
                rows.push(r.clone());
                rhs.push(-hc[j]);
                for v in &mut r[..n] {
                    *v = -*v;
                }
                rows.push(r);
                rhs.push(hc[j]);
            }
            for k in n..nv {
                let mut r = vec![0.0; nv];
                r[k] = -1.0;
                rows.push(r);
                rhs.push(0.0);
            }
            // Bounds and the trust box, one row per side: (variable, sign,
            // whether the bound is the binding side of the row).
            let first_box = rows.len();
            let mut box_rows = Vec::new();
            for j in 0..n {
                let tr = s.trust * s.x[j].abs().max(1.0);
                for (sign, room) in [(1.0, hi[j] - s.x[j]), (-1.0, s.x[j] - lo[j])] {
                    let room = room.max(0.0);
                    if !room.min(tr).is_finite() {
                        // Neither a bound nor a box on this side (Clarabel takes
                        // finite rows only).
                        continue;
                    }
                    let mut r = vec![0.0; nv];
                    r[j] = sign;
                    rows.push(r);
                    rhs.push(room.min(tr));
                    box_rows.push((j, sign, room <= tr));
                }
            }
            let mut lin = vec![0.0; nv];
            lin[..n].copy_from_slice(&s.jac.df);
            for v in &mut lin[n..] {
                *v = rho;
            }
            let mut qp = solve_qp(&h, &lin, &rows, &rhs);
            if !qp.solved {
                return None;
            }
            // A QP reported solved can be answered worse than standing
            // still (d = 0, the elastic variables at the violations, always
            // feasible): Clarabel's tolerances are relative, and rows of
            // 1e5 beside slacks of 3e5 (HS084) left its objective at +7.5e-7
            // against 0, duals on inactive bounds, and a negative predicted
            // reduction that ended the run. Such a QP is solved again in
            // scaled variables and the better answer kept.
            let still = rho
                * (rows_in.iter().map(|&i| gc[i].max(0.0)).sum::<f64>()
                    + hc.iter().map(|v| v.abs()).sum::<f64>());
            let objective = |u: &[f64]| {
                let quad: f64 = (0..nv)
                    .map(|i| u[i] * (0..nv).map(|k| h[i][k] * u[k]).sum::<f64>())
                    .sum();
                let linear: f64 = lin.iter().zip(u).map(|(a, b)| a * b).sum();
                (0.5 * quad + linear, quad.abs() + linear.abs())
            };
            let (q, size) = objective(&qp.d);
            // (Near a solution both are ~1e-12: the absolute floor keeps
            // Clarabel's gap tolerance from triggering it, and a re-solved
            // answer replaces the first only where it is clearly better.)
            let slack = QP_ANSWER_SLACK * (size + still.abs()) + QP_ANSWER_FLOOR;
            if q > still + slack {
                if let Some(again) = solve_qp_equilibrated(&h, &lin, &rows, &rhs) {
                    if objective(&again.d).0 < q - slack {
                        qp = again;
                    }
                }
            }
            let elastic: f64 = qp.d[n..].iter().map(|v| v.max(0.0)).sum();
            let mut lambda_g = vec![0.0; s.e.g.len()];
            for (k, &i) in rows_in.iter().enumerate() {
                lambda_g[i] = qp.duals[k];
            }
            let lambda_h: Vec<f64> = (0..mh)
                .map(|j| qp.duals[mg + 2 * j] - qp.duals[mg + 2 * j + 1])
                .collect();
            let scale = lambda_g
                .iter()
                .chain(&lambda_h)
                .fold(1.0f64, |a, v| a.max(v.abs()));
            let mut mu = vec![0.0; n];
            let mut at_trust = false;
            for (k, &(j, sign, is_bound)) in box_rows.iter().enumerate() {
                let z = qp.duals[first_box + k];
                if is_bound {
                    // d_j ≤ hi − x has dual z: ∇f + … + z = 0, so μ = −z.
                    mu[j] -= sign * z;
                } else if z > 1e-9 * scale {
                    at_trust = true;
                }
            }
            Some(Direction {
                d: qp.d[..n].to_vec(),
                lambda_g,
                lambda_h,
                mu,
                elastic,
                at_trust,
            })
        };
        let solve = |rho: f64| -> Option<Direction> {
            // (A problem of few rows is solved whole, as before the
            // working set: it costs little, and the badly scaled HS106
            // stalled ×1e6 on the working set's round-off.)
            if s.e.g.len() < WORKING_SET_ROWS {
                return solve_on(&kept, rho);
            }
            let mut working: Vec<usize> = kept
                .iter()
                .copied()
                .filter(|&i| gc[i] > -WORKING_BAND || s.lambda_g.get(i).is_some_and(|l| *l > 0.0))
                .collect();
            loop {
                // Clarabel fails on some working sets whose whole QP it
                // solves (the tiny problem's case 3 ended
                // `stalled_infeasible` on such failures): the whole QP is
                // the answer then.
                let Some(dir) = solve_on(&working, rho) else {
                    return if working.len() < kept.len() {
                        solve_on(&kept, rho)
                    } else {
                        None
                    };
                };
                let missing: Vec<usize> = kept
                    .iter()
                    .copied()
                    .filter(|i| working.binary_search(i).is_err())
                    .filter(|&i| {
                        gc[i]
                            + s.jac.dg[i]
                                .iter()
                                .zip(&dir.d)
                                .map(|(a, d)| a * d)
                                .sum::<f64>()
                            > 0.0
                    })
                    .collect();
                if missing.is_empty() {
                    return Some(dir);
                }
                working.extend(missing);
                working.sort_unstable();
            }
        };
        let lmax = |d: &Direction| {
            d.lambda_g
                .iter()
                .chain(&d.lambda_h)
                .fold(0.0f64, |a, v| a.max(v.abs()))
        };
        let mut dir = solve(s.rho)?;
        // Elastic variables in use with multipliers at ρ: either the
        // linearisation cannot be met in the box, or ρ is below a true
        // multiplier. A QP with a far larger ρ tells which: if its
        // multipliers stay below that ρ they are genuine, and ρ becomes
        // twice the largest (never more: a needlessly large ρ amplifies the
        // constraints' noise in the merit); if they reach it, the
        // linearisation cannot be met and ρ stays.
        if dir.elastic > 1e-12 && lmax(&dir) >= 0.99 * s.rho && s.rho < RHO_MAX {
            let big = (1e4 * s.rho).min(RHO_MAX);
            if let Some(probe) = solve(big) {
                let need = lmax(&probe);
                if need < 0.99 * big && 2.0 * need > s.rho {
                    s.rho = (2.0 * need).min(RHO_MAX);
                    dir = solve(s.rho)?;
                }
            }
        }
        Some(dir)
    }
}

/// What the check of a point's own discretisation found (see
/// `Sqp::own_discretisation_agrees`).
enum OwnCheck {
    Agrees,
    /// It replaced the frozen one: test again.
    Disagrees,
    /// It disagreed once too often without progress: the point's own
    /// gets one KKT test, and the run ends `unsettled` if it fails.
    Futile,
    /// It could not be evaluated.
    Failed,
}

/// How an iteration ended.
enum Step {
    Accepted { step: f64 },
    Stop(Status),
}

/// Crawling iterations before B is started afresh.
const SLOW_LIMIT: usize = 10;

/// Rows within this of their limit (scaled) start the direction QP's
/// working set, with the rows the last QP's multipliers held.
const WORKING_BAND: f64 = 1e-3;
/// Problems with fewer inequality rows solve the direction QP whole; a
/// design has a row per window of every time maximum (~160 for one_beam).
const WORKING_SET_ROWS: usize = 64;

/// How far (scaled) below zero a linearised row must stay over the whole
/// box to be left out of the direction QP: well above round-off in g and
/// its gradient.
const REDUNDANT_ROW: f64 = 1e-8;

/// Second-order corrections tried on one rejected trial step (see
/// `Sqp::correct`). Measured on the seven one-beam problems: 1 (Fletcher's
/// single correction) 43 471 slews over cases 3–5, 6 35 395 (−19 %; in the
/// KS form 13 300 → 10 470), every run converged and verified with the
/// same optima; 3, 10 and 20 gave 21 062 (a run wandering), 10 474 and
/// 10 519 in the KS form — the loop mostly ends where the violation stops
/// falling.
const CORRECTIONS: usize = 6;

/// Merit ratios of an accepted step on the trust box: above the good
/// one the box doubles, below the poor one it halves, between them it
/// stays.
const GOOD_RATIO: f64 = 0.75;
const POOR_RATIO: f64 = 0.25;

/// Disagreeing discretisation checks in a row whose point's own merit is
/// no better than the best in `SqpState::disagreed` that a run goes on
/// from; one more ends it `unsettled`: its convergence tests pass on each
/// discretisation and fail on the next, a cycle (w_narrow12, a 1.2 m
/// beam 3 cm wide: case 3 in the candidate-peak form went round two
/// points, each the other's missed peak, from iteration 100 to its limit
/// of 500).
const FUTILE_CHECKS: u8 = 3;

/// Accepted steps in a row a bound-held variable's column may be kept.
const KEPT_MAX: u8 = 3;
/// Relative distance to a bound within which a variable is on it (the
/// direction QP's interior-point solution stops ~1e-12 short).
const ON_BOUND: f64 = 1e-9;

/// How far a checkpointed state's values may lie from its point's
/// evaluation on resuming (relative): the same build evaluates the same
/// point in the same context to the same bits (measured on 39 resumed
/// design runs), so this is a margin for round-off only, and next to
/// nothing for a value near 0 (an active row's g).
const REPRODUCE_TOLERANCE: f64 = 1e-9;

/// The trust box's relative half-width below which no step is tried.
const TRUST_MIN: f64 = super::MIN_TRUST;

/// How far (relative to the size of its terms) a direction QP's answer may
/// exceed the objective of standing still before it is solved again:
/// well above Clarabel's gap tolerance of 1e-12 (its fallback 1e-8 is
/// absolute on a problem it scales itself), far below a genuine step's
/// gain.
const QP_ANSWER_SLACK: f64 = 1e-9;
/// Its absolute floor, in the scaled objective's units (|∇f| ~ 1): a
/// hundred times Clarabel's absolute gap tolerance.
const QP_ANSWER_FLOOR: f64 = 1e-10;

fn stall(viol: f64, tol: f64) -> Status {
    if viol <= tol {
        Status::Stalled
    } else {
        Status::StalledInfeasible
    }
}

/// Whether an acceptable trial (ratio `r` ≥ Armijo) on the trust box is
/// held back by curved constraints: its ratio is too low for the box to
/// grow (r ≤ [`GOOD_RATIO`]) and it did not halve the violation the QP's
/// step removes on the linearisation. A step along a curved active row
/// then ends as violated as it began (the violation is the row's
/// curvature times the step squared), the predicted decrease counts the
/// removal every time and r settles between the poor and the good ratio,
/// where the box neither grows nor shrinks: the 45°/90° two-beam variant's case 3 stepped 2.2e-5 for
/// hundreds of iterations at r = 0.61 with a violation of 4.99e-8 that
/// every step put back.
fn held_back(r: f64, at_trust: bool, viol: f64, trial: &Evaluation) -> bool {
    at_trust && r <= GOOD_RATIO && viol > 0.0 && max_violation(trial) > 0.5 * viol
}

fn reset_b(s: &mut SqpState) {
    let n = s.x.len();
    s.b = DMatrix::identity(n, n);
    s.b_fresh = true;
}

/// ℓ1 merit f + ρ(Σgᵢ⁺ + Σ|hⱼ|).
fn merit(e: &Evaluation, rho: f64) -> f64 {
    e.f + rho
        * (e.g.iter().map(|g| g.max(0.0)).sum::<f64>() + e.h.iter().map(|h| h.abs()).sum::<f64>())
}

/// The merit's decrease that the QP model predicts for step d:
/// −∇fᵀd − ½dᵀBd + ρ(linearised decrease of the violation).
fn predicted_reduction(s: &SqpState, d: &[f64]) -> f64 {
    let dot = |r: &[f64]| r.iter().zip(d).map(|(a, b)| a * b).sum::<f64>();
    let dv = DVector::from_column_slice(d);
    let mut v = -dot(&s.jac.df) - 0.5 * dv.dot(&(&s.b * &dv));
    let mut lin = 0.0;
    for (g, r) in s.e.g.iter().zip(&s.jac.dg) {
        lin += g.max(0.0) - (g + dot(r)).max(0.0);
    }
    for (h, r) in s.e.h.iter().zip(&s.jac.dh) {
        lin += h.abs() - (h + dot(r)).abs();
    }
    v += s.rho * lin;
    v
}

/// Stationarity and complementarity at the state's point with
/// multipliers λ (g), ν (h) and μ (bounds; positive at a lower bound), in
/// scaled objective units.
fn kkt_residual(s: &SqpState, lg: &[f64], lh: &[f64], mu: &[f64], lo: &[f64], hi: &[f64]) -> f64 {
    kkt_at(&s.x, &s.e, &s.jac, (lg, lh, mu), lo, hi)
}

/// [`kkt_residual`] at a point x with its evaluation and Jacobians.
/// The KKT residual of the multipliers the state holds, at its point and
/// on its Jacobian (∞ where they are not of its sizes): what a run that
/// ends on a point's own evaluation reports, not a residual measured on
/// another discretisation.
fn held_kkt(s: &SqpState, lo: &[f64], hi: &[f64]) -> f64 {
    let sized = s.lambda_g.len() == s.e.g.len()
        && s.lambda_h.len() == s.e.h.len()
        && s.bound_multipliers.len() == s.x.len();
    if sized {
        let (lg, lh, mu) = (&s.lambda_g, &s.lambda_h, &s.bound_multipliers);
        kkt_at(&s.x, &s.e, &s.jac, (lg, lh, mu), lo, hi)
    } else {
        f64::INFINITY
    }
}

/// How many times ∇f's size the rows' terms Jᵀλ may reach before a
/// small stationarity residual is their cancellation, not a KKT point.
/// Regular KKT points stay within a few orders (the rows balance ∇f);
/// a difference Jacobian is good to some 8 digits, so rows that cancel to
/// 6 leave a residual made of its errors.
const CANCELLATION_MAX: f64 = 1e6;

/// Whether the multipliers `lg`, `lh` of a passed KKT test balance ∇f by
/// rows that cancel each other beyond [`CANCELLATION_MAX`]: a circle
/// written twice, h₂ = h₁(1 + x²) — dependent at every feasible point —,
/// was `converged` at a non-stationary point of it with λ = (3.0e9,
/// −1.7e9), its residual the differences' error times those multipliers.
/// Such a test is not taken (the run goes on, or a stall stays a stall).
/// Differenced Jacobians only: an analytic one has no such error, and a
/// true KKT point in a narrow wedge of rows has large multipliers too.
fn cancelling(s: &SqpState, lg: &[f64], lh: &[f64], tol: f64, analytic: bool) -> bool {
    if analytic {
        return false;
    }
    let jac = &s.jac;
    let term = |rows: &[Vec<f64>], l: &[f64], i: usize| -> f64 {
        rows.iter().zip(l).map(|(r, l)| (r[i] * l).abs()).sum()
    };
    let rows = (0..s.x.len())
        .map(|i| term(&jac.dg, lg, i) + term(&jac.dh, lh, i))
        .fold(0.0f64, f64::max);
    let df = jac.df.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    rows > CANCELLATION_MAX * df.max(tol)
}

/// The relative singular-value cut of [`best_multipliers`]' polish:
/// round-off only.
const ROUND_OFF_CUT: f64 = 1e-12;

/// Whether the multipliers the state holds cancel (see [`cancelling`])
/// with no other set to take their place: rows dependent to within
/// 1/[`CANCELLATION_MAX`] are then treated as dependent — the least-squares
/// multipliers are polished with that singular-value cut, the smallest
/// that fit — and if those pass the KKT test without cancelling they are
/// the point's (Rosenbrock on the line x + y = 2 tangent to x² + y² ≤ 2:
/// at (1, 1) ∇f = 0, the QP's λ = (103, −206) cancel, λ = 0 is the KKT
/// point's).
fn cancels_unsettled(s: &mut SqpState, lo: &[f64], hi: &[f64], tol: f64, analytic: bool) -> bool {
    if !cancelling(s, &s.lambda_g, &s.lambda_h, tol, analytic) {
        return false;
    }
    let Some(m) = best_multipliers(&s.x, &s.e, &s.jac, lo, hi, 1.0 / CANCELLATION_MAX) else {
        return true;
    };
    let kkt = kkt_residual(s, &m.0, &m.1, &m.2, lo, hi);
    if kkt <= tol && !cancelling(s, &m.0, &m.1, tol, analytic) {
        s.kkt = kkt;
        (s.lambda_g, s.lambda_h, s.bound_multipliers) = m;
        return false;
    }
    true
}

fn kkt_at(
    x: &[f64],
    e: &Evaluation,
    jac: &Jacobian,
    (lg, lh, mu): (&[f64], &[f64], &[f64]),
    lo: &[f64],
    hi: &[f64],
) -> f64 {
    let n = x.len();
    let mut worst = 0.0f64;
    for i in 0..n {
        let st = jac.df[i]
            + jac.dg.iter().zip(lg).map(|(r, l)| r[i] * l).sum::<f64>()
            + jac.dh.iter().zip(lh).map(|(r, l)| r[i] * l).sum::<f64>()
            - mu[i];
        worst = worst.max(st.abs());
        let gap = if mu[i] > 0.0 {
            x[i] - lo[i]
        } else {
            hi[i] - x[i]
        };
        if mu[i] != 0.0 {
            worst = worst.max((mu[i] * gap.min(1.0)).abs());
        }
    }
    for (g, l) in e.g.iter().zip(lg) {
        worst = worst.max((l * g.min(0.0)).abs());
    }
    worst
}

/// Rows and bounds within this (scaled) of being active take part in
/// [`best_multipliers`]; the others keep a zero multiplier.
const NEAR_ACTIVE: f64 = 1e-3;

/// Multipliers (λ of g, ν of h, μ of the bounds).
type Multipliers = (Vec<f64>, Vec<f64>, Vec<f64>);

/// The multipliers (λ ≥ 0, ν, μ) that fit the KKT conditions best at the
/// state's point, in least squares: min ‖∇f + J_gᵀλ + J_hᵀν − μ‖² +
/// Σ(λᵢ gᵢ)² + Σ(μⱼ gapⱼ)², over the rows with gᵢ ≥ −[`NEAR_ACTIVE`] and
/// the variables that near a bound (μⱼ of that bound's sign), solved as a
/// QP on the normal equations. `None` when the QP fails.
fn best_multipliers(
    x: &[f64],
    e: &Evaluation,
    jac: &Jacobian,
    lo: &[f64],
    hi: &[f64],
    cut: f64,
) -> Option<Multipliers> {
    let n = x.len();
    let rows: Vec<usize> = (0..e.g.len()).filter(|&i| e.g[i] >= -NEAR_ACTIVE).collect();
    // Per variable near a bound: (index, sign of μ, gap).
    let bounds: Vec<(usize, f64, f64)> = (0..n)
        .filter_map(|j| {
            let (dl, du) = (x[j] - lo[j], hi[j] - x[j]);
            if dl <= du && dl <= NEAR_ACTIVE {
                Some((j, 1.0, dl.min(1.0)))
            } else if du <= NEAR_ACTIVE {
                Some((j, -1.0, du.min(1.0)))
            } else {
                None
            }
        })
        .collect();
    let (kg, kh) = (rows.len(), e.h.len());
    let k = kg + kh + bounds.len();
    if k == 0 {
        return Some((vec![0.0; e.g.len()], vec![], vec![0.0; n]));
    }
    // Columns of the residual's linear map A (n stationarity rows, then
    // one complementarity row per multiplier that has one) and b = ∇f.
    let m = n + kg + bounds.len();
    let mut a = vec![vec![0.0; k]; m];
    let mut b = vec![0.0; m];
    b[..n].copy_from_slice(&jac.df);
    for (c, &i) in rows.iter().enumerate() {
        for (r, v) in jac.dg[i].iter().enumerate() {
            a[r][c] = *v;
        }
        a[n + c][c] = e.g[i].min(0.0);
    }
    for (c, row) in jac.dh.iter().enumerate() {
        for (r, v) in row.iter().enumerate() {
            a[r][kg + c] = *v;
        }
    }
    for (c, &(j, sign, gap)) in bounds.iter().enumerate() {
        a[j][kg + kh + c] = -sign;
        a[n + kg + c][kg + kh + c] = gap;
    }
    // ½zᵀ(AᵀA)z + (Aᵀb)ᵀz subject to z ≥ 0 on λ and on |μ|.
    let h: Vec<Vec<f64>> = (0..k)
        .map(|p| {
            (0..k)
                .map(|q| (0..m).map(|r| a[r][p] * a[r][q]).sum())
                .collect()
        })
        .collect();
    let q: Vec<f64> = (0..k)
        .map(|p| (0..m).map(|r| a[r][p] * b[r]).sum())
        .collect();
    if !h.iter().flatten().chain(&q).all(|v| v.is_finite()) {
        return None;
    }
    let signed: Vec<usize> = (0..kg).chain(kg + kh..k).collect();
    let cons: Vec<Vec<f64>> = signed
        .iter()
        .map(|&p| {
            let mut row = vec![0.0; k];
            row[p] = -1.0;
            row
        })
        .collect();
    let sol = solve_qp(&h, &q, &cons, &vec![0.0; signed.len()]);
    if !sol.solved || !sol.d.iter().all(|v| v.is_finite()) {
        return None;
    }
    // The interior-point solution sits slightly inside z ≥ 0 (a residual
    // of ~1e-7): polished by least squares on its support (the signed
    // multipliers above 1e-6 of the largest, and ν), kept where that stays
    // of the right sign.
    let ipm = sol.d;
    let mut z = ipm.clone();
    let big = signed.iter().fold(0.0f64, |a, &p| a.max(z[p]));
    let support: Vec<usize> = (0..k)
        .filter(|&p| (kg..kg + kh).contains(&p) || z[p] > 1e-6 * big)
        .collect();
    if !support.is_empty() {
        let am = DMatrix::from_fn(m, support.len(), |r, c| a[r][support[c]]);
        let rhs = -DVector::from_column_slice(&b);
        let svd = am.svd(true, true);
        let abs_cut = cut * svd.singular_values.max();
        if let Ok(zs) = svd.solve(&rhs, abs_cut) {
            let ok = support.iter().zip(zs.iter()).all(|(&p, v)| {
                // Past round-off (dependent rows taken as such) the
                // least-norm solution's round-off negatives are
                // clamped to 0, and the residual judges the result.
                let signed_ok = (kg..kg + kh).contains(&p) || *v >= 0.0 || cut > ROUND_OFF_CUT;
                v.is_finite() && signed_ok
            });
            if ok {
                z.iter_mut().for_each(|v| *v = 0.0);
                for (&p, v) in support.iter().zip(zs.iter()) {
                    z[p] = *v;
                }
            }
        }
    }
    let unpack = |z: &[f64]| -> Multipliers {
        let mut lg = vec![0.0; e.g.len()];
        for (c, &i) in rows.iter().enumerate() {
            lg[i] = z[c].max(0.0);
        }
        let lh = z[kg..kg + kh].to_vec();
        let mut mu = vec![0.0; n];
        for (c, &(j, sign, _)) in bounds.iter().enumerate() {
            mu[j] = sign * z[kg + kh + c].max(0.0);
        }
        (lg, lh, mu)
    };
    let residual = |m: &Multipliers| kkt_at(x, e, jac, (&m.0, &m.1, &m.2), lo, hi);
    let (polished, raw) = (unpack(&z), unpack(&ipm));
    // Past round-off the least-norm set is what was asked for (the
    // interior point's, on dependent rows, is any point of their null
    // space).
    Some(
        if cut > ROUND_OFF_CUT || residual(&polished) <= residual(&raw) {
            polished
        } else {
            raw
        },
    )
}

/// What the direction QP adds to B's diagonal: round-off's share of its
/// largest diagonal entry.
fn regularisation(b: &DMatrix<f64>) -> f64 {
    1e-12
        * (0..b.nrows())
            .map(|i| b[(i, i)].abs())
            .fold(1e-12, f64::max)
}

/// Damped BFGS update of B (Powell's damping keeps B positive definite).
pub(crate) fn bfgs_update(b: &mut DMatrix<f64>, s: &DVector<f64>, y: &DVector<f64>) {
    let bs = &*b * s;
    let sbs = s.dot(&bs);
    if !(sbs > 1e-300) || !y.iter().all(|v| v.is_finite()) {
        return;
    }
    let sy = s.dot(y);
    let y = if sy < 0.2 * sbs {
        let th = 0.8 * sbs / (sbs - sy);
        y * th + &bs * (1.0 - th)
    } else {
        y.clone()
    };
    let sy = s.dot(&y);
    if !(sy > 1e-300) {
        return;
    }
    *b += &y * y.transpose() / sy - &bs * bs.transpose() / sbs;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::opt::EvalError;

    /// min x₀² + x₁² on a box (a state to validate).
    struct Bowl;
    impl NlpProblem for Bowl {
        fn num_vars(&self) -> usize {
            2
        }
        fn num_ineq(&self) -> usize {
            0
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![-2.0; 2], vec![2.0; 2])
        }
        fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
            Ok(Evaluation {
                f: x[0] * x[0] + x[1] * x[1],
                g: vec![],
                h: vec![],
            })
        }
    }

    /// A B whose last Cholesky pivot is round-off below zero (as hundreds
    /// of damped updates leave it) is positive definite to the QP, which
    /// regularises it, and a checkpoint holding it resumes; a B that is
    /// indefinite beyond that is refused.
    #[test]
    fn a_state_holds_b_positive_definite_up_to_the_qps_regularisation() {
        let solver = Sqp::new(SqpSettings::default()).unwrap();
        let mut state = solver.start(&Bowl, &[1.0, 1.0]).unwrap();
        state.b = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0 - 1e-13]);
        assert!(state.b.clone().cholesky().is_none());
        assert_eq!(state.validate(&Bowl), Ok(()));
        state.b = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0 - 1e-9]);
        assert!(state
            .validate(&Bowl)
            .unwrap_err()
            .contains("positive definite"));
    }

    /// min x₀ + x₁ s.t. 1 − x₀ − x₁ ≤ 0 (active, written twice: the QP
    /// may split λ = 1 between the copies any way), −x₀ ≤ 0.5 (slack),
    /// x₁ ≥ 0 at its bound: the best fit leaves no residual, puts nothing
    /// on the slack row and is never worse than another choice.
    #[test]
    fn the_best_multipliers_fit_the_kkt_conditions() {
        let x = [1.0, 0.0];
        let e = Evaluation {
            f: 1.0,
            g: vec![0.0, 0.0, -0.5],
            h: vec![],
        };
        let jac = Jacobian {
            df: vec![1.0, 1.0],
            dg: vec![vec![-1.0, -1.0], vec![-1.0, -1.0], vec![-1.0, 0.0]],
            dh: vec![],
        };
        let (lo, hi) = ([-10.0, 0.0], [10.0, 10.0]);
        let (lg, lh, mu) = best_multipliers(&x, &e, &jac, &lo, &hi, ROUND_OFF_CUT).unwrap();
        let kkt = kkt_at(&x, &e, &jac, (&lg, &lh, &mu), &lo, &hi);
        assert!(kkt < 1e-12, "kkt {kkt}: λ {lg:?}, μ {mu:?}");
        assert!((lg[0] + lg[1] - 1.0).abs() < 1e-6, "{lg:?}");
        assert!(lg[2].abs() < 1e-7, "{lg:?}");
        assert!(lg.iter().all(|l| *l >= 0.0) && mu[1] >= 0.0);
        // Multipliers a QP could leave: λ on the slack row, none on the
        // active ones; their residual is worse.
        let other = kkt_at(&x, &e, &jac, (&[0.0, 0.0, 1.0], &[], &[0.0, 1.0]), &lo, &hi);
        assert!(other > 0.4, "{other}");
    }

    /// min x₀ − x₁ on the box [0, 1] × [0, 2] with no constraints: x₀ at
    /// its lower bound (μ₀ = +1), x₁ at its upper one (μ₁ = −1).
    #[test]
    fn the_best_multipliers_take_each_bound_with_its_sign() {
        let x = [0.0, 2.0];
        let e = Evaluation {
            f: -2.0,
            g: vec![],
            h: vec![],
        };
        let jac = Jacobian {
            df: vec![1.0, -1.0],
            dg: vec![],
            dh: vec![],
        };
        let (lo, hi) = ([0.0, 0.0], [1.0, 2.0]);
        let (lg, lh, mu) = best_multipliers(&x, &e, &jac, &lo, &hi, ROUND_OFF_CUT).unwrap();
        assert!(lg.is_empty() && lh.is_empty());
        assert!(
            (mu[0] - 1.0).abs() < 1e-9 && (mu[1] + 1.0).abs() < 1e-9,
            "{mu:?}"
        );
        assert!(kkt_at(&x, &e, &jac, (&lg, &lh, &mu), &lo, &hi) < 1e-9);
    }
}
