//! A general constrained optimiser of the Generalized Reduced Gradient
//! family, independent of the rest of the crate (it imports nothing from it).
//!
//! In the argmin style: a problem is a type implementing [`NlpProblem`]
//! (one vector-valued evaluation gives f, g and h, since one simulation gives
//! all); the solver is [`grg::Grg`], configured by [`GrgSettings`]; progress
//! goes to [`Observer`]s; the outcome is an [`OptResult`] with a [`Status`].
//! Derivatives are analytic when the problem supplies them, otherwise finite
//! differences ([`fd`]) evaluated in parallel with a fixed reduction order.

mod eval;
pub mod fd;
pub mod grg;
pub mod multistart;
pub mod qp;
pub mod scaled;
pub mod sqp;

pub use grg::{Grg, GrgState};
pub use sqp::{Sqp, SqpState};

use crate::num::show;
use serde::{Deserialize, Serialize};
use std::any::Any;

/// f, g (≤ 0) and h (= 0) at one point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub f: f64,
    pub g: Vec<f64>,
    pub h: Vec<f64>,
}

impl Evaluation {
    pub fn is_finite(&self) -> bool {
        self.f.is_finite()
            && self.g.iter().all(|v| v.is_finite())
            && self.h.iter().all(|v| v.is_finite())
    }
}

/// A failed evaluation (the optimiser shortens its step; it never aborts a
/// run for it, nor lets it into the Hessian).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("evaluation failed: {0}")]
pub struct EvalError(pub String);

/// Jacobians at a point: ∇f (n), ∂g/∂x (m_g × n, row-major), ∂h/∂x.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Jacobian {
    pub df: Vec<f64>,
    pub dg: Vec<Vec<f64>>,
    pub dh: Vec<Vec<f64>>,
}

/// Opaque state a problem may attach to a base point for derivative
/// evaluations near it (for example a frozen discretisation, so that finite
/// differences see a smooth function).
pub type DerivativeContext = Box<dyn Any + Send + Sync>;

/// A smooth constrained problem: min f(x) s.t. g(x) ≤ 0, h(x) = 0, lo ≤ x ≤ hi.
pub trait NlpProblem: Sync {
    fn num_vars(&self) -> usize;
    fn num_ineq(&self) -> usize;
    fn num_eq(&self) -> usize {
        0
    }
    /// Lower and upper bounds (±∞ allowed).
    fn bounds(&self) -> (Vec<f64>, Vec<f64>);
    /// One evaluation of f, g and h.
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError>;
    /// Analytic Jacobians, if the problem has them.
    fn jacobian(&self, _x: &[f64]) -> Option<Result<Jacobian, EvalError>> {
        None
    }
    /// Relative noise of an evaluation, if known (else it is estimated).
    fn noise(&self) -> Option<f64> {
        None
    }
    /// The objective's natural scale, if the problem knows it (a design
    /// run's objective is normalised already: 1). Default: from the start,
    /// max(|f(x₀)|, ‖∇f(x₀)‖∞) — see [`scaled`].
    fn objective_scale(&self) -> Option<f64> {
        None
    }
    /// Context for finite differences around `x` (default: none).
    fn derivative_context(&self, _x: &[f64]) -> Option<DerivativeContext> {
        None
    }
    /// Evaluation at `x` near a base point with context `ctx`.
    fn evaluate_near(&self, _ctx: &DerivativeContext, x: &[f64]) -> Result<Evaluation, EvalError> {
        self.evaluate(x)
    }
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// KKT conditions met within tolerance at a feasible point.
    Converged,
    /// Phase 1 ended at a (local) minimum of infeasibility above tolerance.
    Infeasible,
    /// The iteration limit was reached.
    MaxIterations,
    /// No acceptable step along the search direction (a kink or noise);
    /// the point is feasible and the best found. (GRG's phase 1 does not
    /// use f and may end feasible where f is not finite: phase 2 then
    /// stalls at once, with f and the KKT residual NaN.)
    Stalled,
    /// No acceptable step, and the point violates the constraints.
    StalledInfeasible,
    /// The objective fell below −[`scaled::UNBOUNDED`] times its scale at
    /// a feasible point with a variable far out on an open side of its box
    /// ([`scaled::is_unbounded`]): unbounded below along the path taken (or
    /// with a minimum beyond any useful size). The point is feasible, not
    /// a minimum.
    Unbounded,
    /// The convergence test passed on one frozen discretisation after
    /// another (a problem's derivative context) and failed on the point's
    /// own each time, without progress in the merit: a cycle (SQP). The
    /// point's values are its own; it may be infeasible.
    Unsettled,
    /// The starting point (or its derivatives) could not be evaluated.
    EvaluationFailed,
    /// Stopped by the caller (a checkpoint callback); resumable.
    Interrupted,
}

impl Status {
    /// The KKT test passed at a feasible point.
    pub fn is_converged(self) -> bool {
        self == Status::Converged
    }
    /// A short phrase for people ("stalled at an infeasible point").
    pub fn describe(self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::Infeasible => "infeasible (a local minimum of the violation)",
            Status::MaxIterations => "ran out of iterations",
            Status::Stalled => "stalled (no acceptable step, feasible)",
            Status::StalledInfeasible => "stalled at an infeasible point",
            Status::Unbounded => {
                "unbounded below (f past -1e12 times its scale, x far out, feasible)"
            }
            Status::Unsettled => "unsettled (each discretisation's optimum fails on the next)",
            Status::EvaluationFailed => "the start could not be evaluated",
            Status::Interrupted => "interrupted",
        }
    }
}

/// A setting out of its range, named by field (from a settings `build()`).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SettingsError {
    #[error("{field} must be positive and finite, got {value}")]
    NotPositive { field: &'static str, value: f64 },
    #[error("{field} must be at least 1")]
    ZeroLimit { field: &'static str },
    #[error("{field} must be below 1, got {value}")]
    NotBelowOne { field: &'static str, value: f64 },
    #[error("{field} must be at least {min:e}, got {value:e}")]
    BelowMinimum {
        field: &'static str,
        value: f64,
        min: f64,
    },
}

/// SQP's trust box never shrinks below this (relative to max(1, |xⱼ|)),
/// nor starts there.
pub const MIN_TRUST: f64 = 1e-12;

fn positive(field: &'static str, value: f64) -> Result<(), SettingsError> {
    if value > 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(SettingsError::NotPositive { field, value })
    }
}

fn at_least_one(field: &'static str, value: usize) -> Result<(), SettingsError> {
    if value >= 1 {
        Ok(())
    } else {
        Err(SettingsError::ZeroLimit { field })
    }
}

fn below_one(field: &'static str, value: f64) -> Result<(), SettingsError> {
    positive(field, value)?;
    if value < 1.0 {
        Ok(())
    } else {
        Err(SettingsError::NotBelowOne { field, value })
    }
}

/// SQP settings, with documented defaults. Build with
/// [`SqpSettings::builder`]; `build()` validates every field.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SqpSettings {
    /// Iteration limit (200).
    pub max_iterations: usize,
    /// KKT tolerance on stationarity and complementarity of the scaled
    /// problem f/s (see [`scaled`]) (1e-7: ten times above the floor that
    /// forward differences and round-off in f leave, ~1e-8).
    pub kkt_tolerance: f64,
    /// Constraint violation tolerance, absolute in the constraints' units (1e-8).
    pub feasibility_tolerance: f64,
    /// Step cap, relative to max(1, |xⱼ|) per variable: the first
    /// line-search trial is shortened to it (10).
    pub initial_trust: f64,
    /// Rejected trial steps per iteration before the remedies (central
    /// differences, a fresh B) are tried, and after them a stop (20).
    pub max_line_search: usize,
    /// A trial step is accepted when the merit falls by at least this
    /// fraction of the QP model's prediction (1e-4).
    pub armijo: f64,
    /// Floor of the ℓ1 merit's penalty weights, in units of the scaled
    /// objective per unit of constraint (0: Powell's rule alone). A floor
    /// keeps a step that trades a large violation for a small decrease of
    /// f from being accepted while the multipliers are still small.
    pub min_penalty: f64,
    /// A problem's derivative context is made afresh once an iterate is
    /// farther than this (relative to max(1, |xⱼ|), any variable) from the
    /// point it was made at (∞: never; 0: every iteration, as GRG does).
    pub context_refresh: f64,
    /// A point that meets the KKT test on a context made elsewhere is
    /// evaluated on its own; it counts as converged when the two agree to
    /// this in f and every constraint (scaled units), else the run goes on
    /// from its own (1e-3).
    pub context_agreement: f64,
    pub fd: FdSettings,
}

impl Default for SqpSettings {
    fn default() -> Self {
        SqpSettings {
            max_iterations: 200,
            kkt_tolerance: 1e-7,
            feasibility_tolerance: 1e-8,
            initial_trust: 10.0,
            max_line_search: 20,
            armijo: 1e-4,
            min_penalty: 0.0,
            context_refresh: 0.0,
            context_agreement: 1e-3,
            fd: FdSettings::default(),
        }
    }
}

/// Builder of [`SqpSettings`].
#[derive(Clone, Debug, Default)]
pub struct SqpSettingsBuilder(SqpSettings);

impl SqpSettings {
    pub fn builder() -> SqpSettingsBuilder {
        SqpSettingsBuilder::default()
    }
    /// Checks every field.
    pub fn validated(self) -> Result<Self, SettingsError> {
        at_least_one("max_iterations", self.max_iterations)?;
        at_least_one("max_line_search", self.max_line_search)?;
        // Scaled units: a tolerance of 1 or more accepts anything.
        below_one("kkt_tolerance", self.kkt_tolerance)?;
        below_one("feasibility_tolerance", self.feasibility_tolerance)?;
        positive("initial_trust", self.initial_trust)?;
        if self.initial_trust < MIN_TRUST {
            return Err(SettingsError::BelowMinimum {
                field: "initial_trust",
                value: self.initial_trust,
                min: MIN_TRUST,
            });
        }
        below_one("armijo", self.armijo)?;
        if !(self.min_penalty >= 0.0 && self.min_penalty.is_finite()) {
            return Err(SettingsError::NotPositive {
                field: "min_penalty",
                value: self.min_penalty,
            });
        }
        positive("context_agreement", self.context_agreement)?;
        if !(self.context_refresh >= 0.0) {
            return Err(SettingsError::NotPositive {
                field: "context_refresh",
                value: self.context_refresh,
            });
        }
        if let Some(r) = self.fd.relative_step {
            below_one("fd.relative_step", r)?;
        }
        Ok(self)
    }
}

/// Chained setters `name(v)` of a settings builder (a tuple struct around
/// its settings), one per listed field.
macro_rules! setters {
    ($($name:ident: $ty:ty),* $(,)?) => {
        $(
            pub fn $name(mut self, v: $ty) -> Self {
                self.0.$name = v;
                self
            }
        )*
    };
}

impl SqpSettingsBuilder {
    setters!(
        max_iterations: usize,
        kkt_tolerance: f64,
        feasibility_tolerance: f64,
        initial_trust: f64,
        max_line_search: usize,
        armijo: f64,
        min_penalty: f64,
        context_refresh: f64,
        context_agreement: f64,
    );
    pub fn central_differences(mut self, v: bool) -> Self {
        self.0.fd.central = v;
        self
    }
    pub fn relative_step(mut self, v: Option<f64>) -> Self {
        self.0.fd.relative_step = v;
        self
    }
    pub fn build(self) -> Result<SqpSettings, SettingsError> {
        self.0.validated()
    }
}

/// Finite-difference settings (default: forward, step from the noise).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct FdSettings {
    /// Central differences (2n evaluations) instead of forward (n).
    pub central: bool,
    /// Relative step; `None`: from the noise level (√ε forward, ε^⅓ central).
    pub relative_step: Option<f64>,
}

/// GRG settings, with documented defaults. Build with
/// [`GrgSettings::builder`]; `build()` validates every field.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct GrgSettings {
    /// Iteration limit (200).
    pub max_iterations: usize,
    /// KKT tolerance on the projected reduced gradient of the scaled
    /// problem f/s (see [`scaled`]) (1e-7).
    pub kkt_tolerance: f64,
    /// Constraint violation tolerance, absolute (1e-8).
    pub feasibility_tolerance: f64,
    /// Newton iterations allowed to restore the basic variables (10).
    pub newton_iterations: usize,
    /// Initial trust-region half-width of a step, per variable (1.0).
    pub initial_trust: f64,
    /// Line-search trials per iteration (25).
    pub max_line_search: usize,
    /// Armijo constant (1e-4).
    pub armijo: f64,
    /// Pivots below this (relative to the row) are rejected (1e-9).
    pub pivot_tolerance: f64,
    /// A slack within this of zero makes its constraint active (1e-7;
    /// raise it to the constraints' noise level for simulation problems).
    pub activity_tolerance: f64,
    pub fd: FdSettings,
}

impl Default for GrgSettings {
    fn default() -> Self {
        GrgSettings {
            max_iterations: 200,
            kkt_tolerance: 1e-7,
            feasibility_tolerance: 1e-8,
            newton_iterations: 10,
            initial_trust: 1.0,
            max_line_search: 25,
            armijo: 1e-4,
            pivot_tolerance: 1e-9,
            activity_tolerance: 1e-7,
            fd: FdSettings::default(),
        }
    }
}

/// Builder of [`GrgSettings`].
#[derive(Clone, Debug, Default)]
pub struct GrgSettingsBuilder(GrgSettings);

impl GrgSettings {
    pub fn builder() -> GrgSettingsBuilder {
        GrgSettingsBuilder::default()
    }
    /// Checks every field.
    pub fn validated(self) -> Result<Self, SettingsError> {
        at_least_one("max_iterations", self.max_iterations)?;
        at_least_one("newton_iterations", self.newton_iterations)?;
        at_least_one("max_line_search", self.max_line_search)?;
        // Scaled units: a tolerance of 1 or more accepts anything.
        below_one("kkt_tolerance", self.kkt_tolerance)?;
        below_one("feasibility_tolerance", self.feasibility_tolerance)?;
        positive("initial_trust", self.initial_trust)?;
        below_one("armijo", self.armijo)?;
        below_one("pivot_tolerance", self.pivot_tolerance)?;
        positive("activity_tolerance", self.activity_tolerance)?;
        if let Some(r) = self.fd.relative_step {
            below_one("fd.relative_step", r)?;
        }
        Ok(self)
    }
}

impl GrgSettingsBuilder {
    setters!(
        max_iterations: usize,
        kkt_tolerance: f64,
        feasibility_tolerance: f64,
        initial_trust: f64,
        activity_tolerance: f64,
        newton_iterations: usize,
    );
    pub fn central_differences(mut self, v: bool) -> Self {
        self.0.fd.central = v;
        self
    }
    pub fn build(self) -> Result<GrgSettings, SettingsError> {
        self.0.validated()
    }
}

/// One iteration, as observers see it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct IterRecord {
    pub iteration: usize,
    /// 1 (minimising infeasibility) or 2 (minimising f).
    pub phase: u8,
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub f: f64,
    /// Phase-1 objective: the sum of elastic variables.
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub infeasibility: f64,
    /// Largest constraint violation max(gᵢ⁺, |hⱼ|).
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub max_violation: f64,
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub kkt: f64,
    /// Step length ‖Δx‖∞.
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub step: f64,
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub line_search_alpha: f64,
    pub evaluations: usize,
}

/// A solver that can be run from a start to an outcome (what multistart
/// and the comparisons need of GRG and SQP alike).
pub trait Minimizer {
    fn minimize_from<P: NlpProblem + ?Sized>(&self, p: &P, x0: &[f64]) -> OptResult;
}

impl Minimizer for Grg {
    fn minimize_from<P: NlpProblem + ?Sized>(&self, p: &P, x0: &[f64]) -> OptResult {
        self.minimize(p, x0, &mut [])
    }
}

impl Minimizer for Sqp {
    fn minimize_from<P: NlpProblem + ?Sized>(&self, p: &P, x0: &[f64]) -> OptResult {
        self.minimize(p, x0, &mut [])
    }
}

/// Progress observer.
pub trait Observer {
    fn observe(&mut self, record: &IterRecord);
}

/// The outcome of a run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct OptResult {
    pub status: Status,
    pub x: Vec<f64>,
    pub f: f64,
    pub g: Vec<f64>,
    pub h: Vec<f64>,
    /// Multipliers with ∇f + λ_gᵀ∇g + λ_hᵀ∇h − μ = 0 (λ_g ≥ 0 at a KKT point).
    pub lambda_g: Vec<f64>,
    pub lambda_h: Vec<f64>,
    /// Bound multipliers μ (positive at an active lower bound, negative at
    /// an active upper bound), from the QP's duals.
    pub bound_multipliers: Vec<f64>,
    pub kkt_residual: f64,
    pub max_violation: f64,
    pub iterations: usize,
    pub phase1_iterations: usize,
    pub evaluations: usize,
    pub seconds: f64,
    /// The objective scale s the solver worked with (it minimised f/s; the
    /// KKT residual is in those units).
    pub objective_scale: f64,
    pub history: Vec<IterRecord>,
    /// Where `history` goes on from an earlier run's end point (the
    /// number its first iteration has in `history`) and how, so the
    /// history holds the whole path to this result.
    #[serde(default)]
    pub continuations: Vec<(usize, Continuation)>,
}

impl OptResult {
    /// Checks a result read back (a checkpoint's finished run) against the
    /// problem it claims to solve: lengths, x finite and within the bounds.
    pub fn validate<P: NlpProblem + ?Sized>(&self, p: &P) -> Result<(), String> {
        let (n, mg, mh) = (p.num_vars(), p.num_ineq(), p.num_eq());
        for (name, got, want) in [
            ("x", self.x.len(), n),
            ("g", self.g.len(), mg),
            ("h", self.h.len(), mh),
            ("lambda_g", self.lambda_g.len(), mg),
            ("lambda_h", self.lambda_h.len(), mh),
            ("bound_multipliers", self.bound_multipliers.len(), n),
        ] {
            if got != want {
                return Err(format!("{name}: length {got}, expected {want}"));
            }
        }
        within_bounds(&self.x, p)
    }

    /// Checks what a result read back claims against its own numbers and
    /// the tolerances it was run with: `converged` only within them, the
    /// violation the one its g and h give, multipliers finite (λ of an
    /// inequality never negative), an objective unless the start failed
    /// (or GRG stalled where f is not finite, its residual NaN), and at
    /// least one evaluation per iteration. The error names the field.
    ///
    /// `kkt_tolerance` is the one the run was judged with: the settings'
    /// where the problem declares its objective scale (every design run),
    /// else the settings' times [`scaled::kkt_growth`]`(true, f / s)` with
    /// s = `objective_scale` — the solvers grow it with |f/s| where s is
    /// the start's guess, and the bare setting would refuse a true claim.
    pub fn check_claims(
        &self,
        kkt_tolerance: f64,
        feasibility_tolerance: f64,
    ) -> Result<(), String> {
        if self.status.is_converged()
            && !(self.kkt_residual <= kkt_tolerance && self.max_violation <= feasibility_tolerance)
        {
            return Err(format!(
                "status: `converged`, but kkt_residual {:e} and max_violation {:e} against the \
                 tolerances {kkt_tolerance:e} and {feasibility_tolerance:e}",
                self.kkt_residual, self.max_violation
            ));
        }
        let own = max_violation(&Evaluation {
            f: 0.0,
            g: self.g.clone(),
            h: self.h.clone(),
        });
        // The statuses that name the point's feasibility must agree with
        // it (a re-signed checkpoint's case 3 turned `infeasible` at a
        // feasible point was run again, to another result).
        let feasible = self.max_violation <= feasibility_tolerance;
        let says = match self.status {
            Status::Stalled | Status::Unbounded => Some(true),
            Status::Infeasible | Status::StalledInfeasible => Some(false),
            _ => None,
        };
        if says.is_some_and(|f| f != feasible) {
            return Err(format!(
                "status: `{}` at max_violation {:e} against the tolerance {feasibility_tolerance:e}",
                self.status.describe(),
                self.max_violation
            ));
        }
        if !(self.objective_scale > 0.0 && self.objective_scale.is_finite()) {
            return Err(format!(
                "objective_scale: {} must be positive and finite",
                show(self.objective_scale)
            ));
        }
        for (name, v) in [
            ("lambda_g", &self.lambda_g),
            ("lambda_h", &self.lambda_h),
            ("bound_multipliers", &self.bound_multipliers),
        ] {
            if let Some(i) = v.iter().position(|a| !a.is_finite()) {
                return Err(format!("{name}[{i}] = {} is not finite", show(v[i])));
            }
        }
        if self.status.is_converged() {
            // Complementarity: an inactive row's multiplier times its slack
            // is within the KKT tolerance (scaled units). SQP's residual
            // holds that term; GRG counts a row within its activity
            // tolerance (1e-7) as active, so rows within 1e-6 of their
            // limit are not judged.
            let s = self.objective_scale;
            for (i, (l, g)) in self.lambda_g.iter().zip(&self.g).enumerate() {
                let term = if *g < -1e-6 { (l / s * g).abs() } else { 0.0 };
                if !(term <= kkt_tolerance * (1.0 + 1e-9)) {
                    return Err(format!(
                        "lambda_g[{i}] = {} on a row with slack {}: λ·|g| = {term:e} is beyond the \
                         KKT tolerance {kkt_tolerance:e} a `converged` run meets",
                        show(*l),
                        show(-g)
                    ));
                }
            }
        }

        if self.status != Status::EvaluationFailed
            && !((own - self.max_violation).abs() <= 1e-12 * own.abs().max(1.0))
        {
            return Err(format!(
                "max_violation: {:e}, but its g and h give {own:e}",
                self.max_violation
            ));
        }
        if let Some(i) = self.lambda_g.iter().position(|l| *l < 0.0) {
            return Err(format!(
                "lambda_g[{i}] = {} < 0: an inequality's multiplier is never negative",
                show(self.lambda_g[i])
            ));
        }
        // (GRG's phase 2 stalls at once, f and the residual NaN, where
        // phase 1 ended feasible at a point without a finite f.)
        let nan_stall = self.status == Status::Stalled && self.kkt_residual.is_nan();
        if self.status != Status::EvaluationFailed && !nan_stall && !self.f.is_finite() {
            return Err(format!("f = {} is not finite", show(self.f)));
        }
        counts_within(&[
            ("iterations", self.iterations),
            ("phase1_iterations", self.phase1_iterations),
            ("evaluations", self.evaluations),
        ])?;
        if self.evaluations < self.iterations {
            return Err(format!(
                "evaluations: {} for {} iterations (each takes at least one)",
                self.evaluations, self.iterations
            ));
        }
        Ok(())
    }
}

/// The most wall time a saved state may say a run has taken (1e9 s, some
/// 30 years): more is an edited file (and would print as 300 digits).
pub const MAX_SECONDS: f64 = 1e9;

/// A count read back is one a run can reach: far below where adding to it
/// wraps (a re-signed checkpoint's 2⁶⁴ − 1 evaluations wrapped to a small
/// count in the result).
pub(crate) fn counts_within(counts: &[(&str, usize)]) -> Result<(), String> {
    match counts.iter().find(|(_, v)| *v > MAX_COUNT) {
        Some((name, v)) => Err(format!(
            "{name}: {v} is more than any run counts (at most {MAX_COUNT})"
        )),
        None => Ok(()),
    }
}

/// Iterations or evaluations of a run at most (2⁵⁰: centuries of slews).
pub const MAX_COUNT: usize = 1 << 50;

/// A point read back is finite and inside the problem's bounds.
pub(crate) fn within_bounds<P: NlpProblem + ?Sized>(x: &[f64], p: &P) -> Result<(), String> {
    let (lo, hi) = p.bounds();
    for (j, v) in x.iter().enumerate() {
        if !v.is_finite() || *v < lo[j] || *v > hi[j] {
            return Err(format!("x[{j}] = {} is outside its bounds", show(*v)));
        }
    }
    Ok(())
}

/// How a run went on from where an earlier one ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Continuation {
    /// The same problem again with fresh solver state (after a stall).
    Restart,
    /// A changed problem from the same point (a design's refinement round:
    /// new back-offs on its constraints).
    Refinement,
}

impl OptResult {
    /// Prefixes this result's history with `before`'s, the run it went on
    /// from, numbering its iterations on from there; each record's
    /// `evaluations` stays its own run's count (it starts again at each
    /// mark in `continuations`). Costs (iterations, evaluations) are the
    /// caller's to add up.
    pub fn continue_from(&mut self, before: &OptResult, how: Continuation) {
        // A run numbers its iterations from 1: this one's first follows
        // the last of `before`.
        let offset = before.history.last().map_or(0, |h| h.iteration);
        let first = self.history.first().map_or(1, |h| h.iteration) + offset;
        let mut history = before.history.clone();
        history.extend(self.history.iter().map(|h| IterRecord {
            iteration: h.iteration + offset,
            ..h.clone()
        }));
        let mut continuations = before.continuations.clone();
        continuations.push((first, how));
        continuations.extend(self.continuations.iter().map(|&(i, k)| (i + offset, k)));
        self.history = history;
        self.continuations = continuations;
    }

    /// The result of a start that could not be evaluated.
    pub fn failed(x: Vec<f64>, evaluations: usize, seconds: f64) -> Self {
        OptResult {
            status: Status::EvaluationFailed,
            x,
            f: f64::NAN,
            g: vec![],
            h: vec![],
            lambda_g: vec![],
            lambda_h: vec![],
            bound_multipliers: vec![],
            kkt_residual: f64::NAN,
            max_violation: f64::NAN,
            iterations: 0,
            phase1_iterations: 0,
            evaluations,
            seconds,
            objective_scale: 1.0,
            history: vec![],
            continuations: vec![],
        }
    }
    /// Every constraint holds within `tol`.
    pub fn is_feasible(&self, tol: f64) -> bool {
        self.max_violation <= tol
    }
}

/// x0 projected into [lo, hi].
pub(crate) fn project(x0: &[f64], lo: &[f64], hi: &[f64]) -> Vec<f64> {
    x0.iter()
        .zip(lo.iter().zip(hi))
        .map(|(v, (l, h))| v.clamp(*l, *h))
        .collect()
}

/// max(gᵢ⁺, |hⱼ|).
pub fn max_violation(e: &Evaluation) -> f64 {
    e.g.iter()
        .map(|v| v.max(0.0))
        .chain(e.h.iter().map(|v| v.abs()))
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(iterations: &[usize], f: f64) -> OptResult {
        let mut r = OptResult::failed(vec![0.0], 0, 0.0);
        r.history = iterations
            .iter()
            .map(|&i| IterRecord {
                iteration: i,
                phase: 2,
                f,
                infeasibility: 0.0,
                max_violation: 0.0,
                kkt: 0.0,
                step: 0.0,
                line_search_alpha: 1.0,
                evaluations: 0,
            })
            .collect();
        r
    }

    #[test]
    fn continued_histories_number_on_and_keep_their_marks() {
        let first = run(&[1, 2, 3], 3.0);
        let mut second = run(&[1, 2], 2.0);
        second.continue_from(&first, Continuation::Restart);
        let mut third = run(&[1, 2, 3, 4], 1.0);
        third.continue_from(&second, Continuation::Refinement);
        let its: Vec<usize> = third.history.iter().map(|h| h.iteration).collect();
        assert_eq!(its, (1..=9).collect::<Vec<_>>());
        assert_eq!(
            third.continuations,
            vec![(4, Continuation::Restart), (6, Continuation::Refinement)]
        );
        // Each mark is the first iteration of its run.
        assert_eq!(third.history[3].f, 2.0);
        assert_eq!(third.history[5].f, 1.0);
        assert_eq!(third.history[4].f, 2.0);
    }
}
