//! A general constrained optimiser of the Generalized Reduced Gradient
//! family, independent of the rest of the crate (it imports nothing from it).
//!
//! In the argmin style: a problem is a type implementing [`NlpProblem`]
//! (one vector-valued evaluation gives f, g and h, since one simulation gives
//! all); the solver is [`grg::Grg`], configured by [`GrgSettings`]; progress
//! goes to [`Observer`]s; the outcome is an [`OptResult`] with a [`Status`].
//! Derivatives are analytic when the problem supplies them, otherwise finite
//! differences ([`fd`]) evaluated in parallel with a fixed reduction order.

pub mod fd;
pub mod grg;
pub mod multistart;
pub mod qp;

pub use grg::{Grg, GrgState};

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
    /// the point is feasible and the best found.
    Stalled,
    /// The starting point (or its derivatives) could not be evaluated.
    EvaluationFailed,
    /// Stopped by the caller (a checkpoint callback); resumable.
    Interrupted,
}

/// Finite-difference settings (default: forward, step from the noise).
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct FdSettings {
    /// Central differences (2n evaluations) instead of forward (n).
    pub central: bool,
    /// Relative step; `None`: from the noise level (√ε forward, ε^⅓ central).
    pub relative_step: Option<f64>,
}

/// GRG settings, with documented defaults. Build with [`GrgSettings::default`]
/// and the chained setters, then [`GrgSettings::validate`].
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct GrgSettings {
    /// Iteration limit (200).
    pub max_iterations: usize,
    /// KKT tolerance on the projected reduced gradient, relative to
    /// max(1, |f|) (1e-6).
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
    /// A slack within this of zero makes its constraint active (1e-9;
    /// raise it to the constraints' noise level for simulation problems).
    pub activity_tolerance: f64,
    pub fd: FdSettings,
}

impl Default for GrgSettings {
    fn default() -> Self {
        GrgSettings {
            max_iterations: 200,
            kkt_tolerance: 1e-6,
            feasibility_tolerance: 1e-8,
            newton_iterations: 10,
            initial_trust: 1.0,
            max_line_search: 25,
            armijo: 1e-4,
            pivot_tolerance: 1e-9,
            activity_tolerance: 1e-9,
            fd: FdSettings::default(),
        }
    }
}

impl GrgSettings {
    pub fn max_iterations(mut self, v: usize) -> Self {
        self.max_iterations = v;
        self
    }
    pub fn kkt_tolerance(mut self, v: f64) -> Self {
        self.kkt_tolerance = v;
        self
    }
    pub fn feasibility_tolerance(mut self, v: f64) -> Self {
        self.feasibility_tolerance = v;
        self
    }
    pub fn initial_trust(mut self, v: f64) -> Self {
        self.initial_trust = v;
        self
    }
    pub fn activity_tolerance(mut self, v: f64) -> Self {
        self.activity_tolerance = v;
        self
    }
    pub fn central_differences(mut self, v: bool) -> Self {
        self.fd.central = v;
        self
    }
    /// Checks every setting; an error names the field.
    pub fn validate(self) -> Result<Self, String> {
        let pos = |name: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(format!("{name} must be positive, got {v}"))
            }
        };
        pos("kkt_tolerance", self.kkt_tolerance)?;
        pos("feasibility_tolerance", self.feasibility_tolerance)?;
        pos("initial_trust", self.initial_trust)?;
        pos("armijo", self.armijo)?;
        pos("pivot_tolerance", self.pivot_tolerance)?;
        pos("activity_tolerance", self.activity_tolerance)?;
        if self.max_iterations == 0 || self.newton_iterations == 0 || self.max_line_search == 0 {
            return Err("iteration limits must be at least 1".into());
        }
        if let Some(r) = self.fd.relative_step {
            pos("fd.relative_step", r)?;
        }
        Ok(self)
    }
}

/// One iteration, as observers see it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct IterRecord {
    pub iteration: usize,
    /// 1 (minimising infeasibility) or 2 (minimising f).
    pub phase: u8,
    pub f: f64,
    /// Phase-1 objective: the sum of elastic variables.
    pub infeasibility: f64,
    /// Largest constraint violation max(gᵢ⁺, |hⱼ|).
    pub max_violation: f64,
    pub kkt: f64,
    /// Step length ‖Δx‖∞.
    pub step: f64,
    pub line_search_alpha: f64,
    pub evaluations: usize,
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
    pub history: Vec<IterRecord>,
}

/// max(gᵢ⁺, |hⱼ|).
pub fn max_violation(e: &Evaluation) -> f64 {
    e.g.iter()
        .map(|v| v.max(0.0))
        .chain(e.h.iter().map(|v| v.abs()))
        .fold(0.0, f64::max)
}
