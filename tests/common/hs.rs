//! A Hock–Schittkowski problem as data: closures for f, g (g ≤ 0, i.e.
//! −c for the collection's c ≥ 0) and h, bounds, the published start and
//! optimum.

use slewgear::opt::{EvalError, Evaluation, NlpProblem};

/// An unbounded side of a variable's box.
pub const INF: f64 = f64::INFINITY;

/// The constraint function of a problem without rows of that kind.
pub fn none(_: &[f64]) -> Vec<f64> {
    vec![]
}

pub type F = fn(&[f64]) -> f64;
pub type V = fn(&[f64]) -> Vec<f64>;

pub struct Hs {
    pub name: &'static str,
    pub n: usize,
    pub f: F,
    /// Inequalities in the g(x) ≤ 0 form (HS states c(x) ≥ 0: g = −c).
    pub g: V,
    pub mg: usize,
    pub h: V,
    pub mh: usize,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub x0: Vec<f64>,
    pub fstar: f64,
}

impl NlpProblem for Hs {
    fn num_vars(&self) -> usize {
        self.n
    }
    fn num_ineq(&self) -> usize {
        self.mg
    }
    fn num_eq(&self) -> usize {
        self.mh
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (self.lo.clone(), self.hi.clone())
    }
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        Ok(Evaluation {
            f: (self.f)(x),
            g: (self.g)(x),
            h: (self.h)(x),
        })
    }
}
