//! Which closed-loop mode an input shaper is designed for (MODEL.md §7a):
//! the lightly damped pole pair with the largest residue in the tip
//! deflection's response to the reference step. Linear algebra only.

use super::{eigenvalues, Eig};
use nalgebra::{Complex, DMatrix, DVector};

/// A pole pair is lightly damped below this damping ratio: 1/√2, the
/// largest ζ at which a second-order mode still has a resonant peak (and so
/// still rings visibly in a step response).
pub const LIGHT_DAMPING: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// One candidate mode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeResidue {
    pub pole: Eig,
    /// |λ| (rad/s) and −Re λ/|λ|.
    pub omega: f64,
    pub zeta: f64,
    /// |Res_{s=λ} W(s)|, W(s) = c (sI − A)⁻¹ b / s, the largest over the
    /// output rows c: the amplitude that mode leaves in the step response.
    pub residue: f64,
}

/// The lightly damped pole pairs of ẋ = A x + b r (r a unit step) with the
/// residue of each in the outputs `rows`, largest residue first. A pair
/// whose residue cannot be evaluated (a defective pole) is left out.
pub fn tip_residues(a: &DMatrix<f64>, b: &DVector<f64>, rows: &[DVector<f64>]) -> Vec<ModeResidue> {
    let n = a.nrows();
    let mut out = Vec::new();
    for pole in eigenvalues(a) {
        if pole.im <= 0.0 {
            continue;
        }
        let lam = Complex::new(pole.re, pole.im);
        let omega = lam.norm();
        let zeta = -pole.re / omega;
        if !(zeta < LIGHT_DAMPING) {
            continue;
        }
        // Res at λ of c(sI − A)⁻¹b/s ≈ ε·c(sI − A)⁻¹b/s at s = λ + ε: the
        // error is O(ε / distance to the next pole), 1e-7 relative here.
        let eps = lam * 1e-7;
        let s = lam + eps;
        let m = DMatrix::from_fn(n, n, |i, j| {
            let d = if i == j { s } else { Complex::new(0.0, 0.0) };
            d - Complex::new(a[(i, j)], 0.0)
        });
        let rhs = DVector::from_fn(n, |i, _| Complex::new(b[i], 0.0));
        let Some(x) = m.lu().solve(&rhs) else {
            continue;
        };
        let residue = rows
            .iter()
            .map(|c| {
                let cx: Complex<f64> = (0..n).map(|i| x[i] * c[i]).sum();
                (cx * eps / s).norm()
            })
            .fold(0.0, f64::max);
        if residue.is_finite() {
            out.push(ModeResidue {
                pole,
                omega,
                zeta,
                residue,
            });
        }
    }
    out.sort_by(|p, q| q.residue.total_cmp(&p.residue));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three decoupled second-order modes, ẍ + 2ζω ẋ + ω² x = ω² g r,
    /// output x: the residue of X(s) = ω²g/(s(s² + 2ζωs + ω²)) at λ is
    /// ω²g/(λ·2iω_d), of modulus g/(2√(1−ζ²)); to 1e-6 relative (the ε of
    /// the estimate is 1e-7).
    #[test]
    fn residues_of_decoupled_modes_match_the_closed_form() {
        let modes = [(3.0, 0.05, 1.0), (20.0, 0.02, 0.5), (5.0, 0.9, 1.0)];
        let n = 2 * modes.len();
        let mut a = DMatrix::zeros(n, n);
        let mut b = DVector::zeros(n);
        let mut c = DVector::zeros(n);
        for (k, &(w, z, g)) in modes.iter().enumerate() {
            a[(2 * k, 2 * k + 1)] = 1.0;
            a[(2 * k + 1, 2 * k)] = -w * w;
            a[(2 * k + 1, 2 * k + 1)] = -2.0 * z * w;
            b[2 * k + 1] = w * w * g;
            c[2 * k] = 1.0;
        }
        let r = tip_residues(&a, &b, &[c]);
        // The heavily damped mode (ζ = 0.9) is not a candidate.
        assert_eq!(r.len(), 2);
        for m in &r {
            let &(_, z, g) = modes
                .iter()
                .find(|(w, ..)| (m.omega - w).abs() < 1e-9 * w)
                .unwrap();
            assert!((m.zeta - z).abs() < 1e-12);
            let exact = g / (2.0 * (1.0 - z * z).sqrt());
            assert!(
                (m.residue - exact).abs() < 1e-6 * exact,
                "{} vs {exact}",
                m.residue
            );
        }
        assert!(r[0].residue >= r[1].residue);
    }
}
