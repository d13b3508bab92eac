//! Clamped–free assumed modes of a uniform Euler–Bernoulli beam (MODEL.md §3):
//! βᵢL roots of 1 + cos βL cosh βL = 0 by a bracketed root solver, and mode
//! shapes in a form without catastrophic cancellation.

use crate::num::find_root;

/// βᵢL for i = 1..=count: roots of cos x + 1/cosh x = 0 (the characteristic
/// equation divided by cosh x, well conditioned for large x), each bracketed
/// within ±0.4 of (i − ½)π.
pub fn clamped_free_roots(count: usize) -> Vec<f64> {
    (1..=count)
        .map(|i| {
            let c = (i as f64 - 0.5) * std::f64::consts::PI;
            find_root(|x| x.cos() + 1.0 / x.cosh(), c - 0.4, c + 0.4, 1e-15).unwrap_or(c)
        })
        .collect()
}

/// One clamped–free mode φ(x) = cosh βx − cos βx − σ(sinh βx − sin βx),
/// normalised so that ∫₀ᴸ φ² dx = L.
#[derive(Clone, Copy, Debug)]
pub struct Mode {
    /// β (1/m).
    pub beta: f64,
    /// σ = (cosh βL + cos βL)/(sinh βL + sin βL).
    pub sigma: f64,
    /// 1 − σ computed without cancellation (it is ≈ 2e^{−βL} for high modes).
    one_minus_sigma: f64,
}

impl Mode {
    pub fn new(beta_l: f64, length: f64) -> Self {
        let b = beta_l;
        let den = b.sinh() + b.sin();
        let sigma = (b.cosh() + b.cos()) / den;
        // 1 − σ = (sinh B − cosh B + sin B − cos B)/den, sinh − cosh = −e^{−B}.
        let one_minus_sigma = (-(-b).exp() + b.sin() - b.cos()) / den;
        Mode {
            beta: b / length,
            sigma,
            one_minus_sigma,
        }
    }

    /// [φ, φ′, φ″, φ‴] at x. The growing hyperbolic parts are combined as
    /// ½[(1−σ)e^{z} ± (1+σ)e^{−z}], whose terms are each O(1), so no large
    /// numbers cancel.
    pub fn eval(&self, x: f64) -> [f64; 4] {
        let z = self.beta * x;
        let (ep, em) = (z.exp(), (-z).exp());
        let (s, c) = z.sin_cos();
        let a = 0.5 * (self.one_minus_sigma * ep + (1.0 + self.sigma) * em);
        let bh = 0.5 * (self.one_minus_sigma * ep - (1.0 + self.sigma) * em);
        let sg = self.sigma;
        let b = self.beta;
        [
            a - c + sg * s,
            b * (bh + s + sg * c),
            b * b * (a + c - sg * s),
            b * b * b * (bh - s - sg * c),
        ]
    }
}

/// The first `count` modes of a beam of length L.
pub fn clamped_free_modes(count: usize, length: f64) -> Vec<Mode> {
    clamped_free_roots(count)
        .into_iter()
        .map(|bl| Mode::new(bl, length))
        .collect()
}
