//! Which closed-loop mode an input shaper is designed for (MODEL.md §7a):
//! the lightly damped pole pair with the largest residue in the tip
//! deflection's transfer function from the reference, and the same pair
//! followed as the gains move. Linear algebra only.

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
    /// |Res_{s=λ} H(s)|, H(s) = c (sI − A)⁻¹ b, the largest over the
    /// output rows c: how strongly the reference makes that mode ring.
    pub residue: f64,
}

impl ModeResidue {
    pub fn lightly_damped(&self) -> bool {
        self.zeta < LIGHT_DAMPING
    }
}

/// The oscillatory pole pairs (ζ < 1) of ẋ = A x + b r with the residue of
/// each in the outputs `rows`, largest residue first. A pair whose residue
/// cannot be evaluated (a defective pole) is left out.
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
        if !(zeta < 1.0) {
            continue;
        }
        // Res at λ of c(sI − A)⁻¹b ≈ ε·c(sI − A)⁻¹b at s = λ + ε: the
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
                (cx * eps).norm()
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

/// The mode to shape for: with no mode to follow, the lightly damped pair
/// of largest residue; else the oscillatory pair nearest to `follow` (so
/// the choice, and the shaper, move continuously with the gains).
pub fn shaped_mode(modes: &[ModeResidue], follow: Option<Eig>) -> Option<ModeResidue> {
    match follow {
        None => modes.iter().find(|m| m.lightly_damped()).copied(),
        Some(f) => {
            let d = |m: &ModeResidue| (m.pole.re - f.re).hypot(m.pole.im - f.im);
            modes.iter().min_by(|a, b| d(a).total_cmp(&d(b))).copied()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three decoupled second-order modes, ẍ + 2ζω ẋ + ω² x = ω² g r,
    /// output x: the residue of H(s) = ω²g/(s² + 2ζωs + ω²) at λ is
    /// ω²g/(2iω_d), of modulus ωg/(2√(1−ζ²)); to 1e-6 relative (the ε of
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
        assert_eq!(r.len(), 3);
        // The heavily damped mode (ζ = 0.9) is not the one shaped for, even
        // where its residue is the largest.
        let first = shaped_mode(&r, None).unwrap();
        assert!((first.omega - 20.0).abs() < 1e-9, "{first:?}");
        // Followed from near 3 rad/s, the 3 rad/s pair is chosen.
        let near = Eig { re: -0.2, im: 2.9 };
        assert!((shaped_mode(&r, Some(near)).unwrap().omega - 3.0).abs() < 1e-9);
        for m in &r {
            let &(w, z, g) = modes
                .iter()
                .find(|(w, ..)| (m.omega - w).abs() < 1e-9 * w)
                .unwrap();
            assert!((m.zeta - z).abs() < 1e-12);
            let exact = w * g / (2.0 * (1.0 - z * z).sqrt());
            assert!(
                (m.residue - exact).abs() < 1e-6 * exact,
                "{} vs {exact}",
                m.residue
            );
        }
        assert!(r[0].residue >= r[1].residue && r[1].residue >= r[2].residue);
    }
}
