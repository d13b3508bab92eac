//! The real modal form of a linear part for the exponential integrator:
//! A = P B P⁻¹ with B block-diagonal — a 1×1 block per real eigenvalue, a
//! 2×2 block [[α, β], [−β, α]] per complex pair α ± iβ — so that
//! exp(τA) = P exp(τB) P⁻¹ and exp(τB) is a set of scaled rotations: O(M)
//! to form and to apply, for any τ. Built once per slew (the eigenvalues
//! from nalgebra's real Schur form, each eigenvector by inverse iteration);
//! refused when the eigenvectors are nearly dependent (a near-defective A),
//! where the integrator falls back to DOPRI5.

use nalgebra::{Complex, DMatrix, DVector, SMatrix, SVector};

/// A block-diagonal matrix of 1×1 and 2×2 blocks: row i is
/// c\[i\]·x\[i\] + s\[i\]·x\[partner(i)\].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Blocks<const M: usize> {
    c: SVector<f64, M>,
    s: SVector<f64, M>,
}

/// The modal form of A.
pub struct Modal<const M: usize> {
    pub p: SMatrix<f64, M, M>,
    pub p_inv: SMatrix<f64, M, M>,
    /// B itself.
    pub b: Blocks<M>,
    /// Per row: its block partner (itself for a 1×1 block).
    partner: [usize; M],
    /// Per row: the block's eigenvalue α + iβ, β ≥ 0 (β = 0: real).
    lambda: [(f64, f64); M],
}

/// Largest accepted condition number ‖P‖‖P⁻¹‖ (max norms, eigenvectors
/// scaled to a largest component of 1): beyond it rounding in the modal coordinates would
/// reach the tolerances a verification slew is held to.
const MAX_CONDITION: f64 = 1e8;

impl<const M: usize> Modal<M> {
    /// The modal form of `a`, or `None` when A is not diagonalisable to
    /// working precision (or the eigenvalue iteration fails).
    pub fn of(a: &SMatrix<f64, M, M>) -> Option<Self> {
        if !a.iter().all(|v| v.is_finite()) {
            return None;
        }
        let dm = DMatrix::from_column_slice(M, M, a.as_slice());
        let eig = dm
            .clone()
            .try_schur(f64::EPSILON, 1000 * M.max(1))?
            .complex_eigenvalues();
        let mut p = SMatrix::<f64, M, M>::zeros();
        let mut partner = [0usize; M];
        let mut lambda = [(0.0, 0.0); M];
        let mut col = 0;
        for l in eig.iter().filter(|l| l.im >= 0.0) {
            let x = eigenvector(&dm, *l)?;
            if l.im == 0.0 {
                if col >= M {
                    return None;
                }
                p.set_column(col, &SVector::from_fn(|i, _| x[i].re));
                partner[col] = col;
                lambda[col] = (l.re, 0.0);
                col += 1;
            } else {
                if col + 1 >= M {
                    return None;
                }
                p.set_column(col, &SVector::from_fn(|i, _| x[i].re));
                p.set_column(col + 1, &SVector::from_fn(|i, _| x[i].im));
                partner[col] = col + 1;
                partner[col + 1] = col;
                lambda[col] = (l.re, l.im);
                lambda[col + 1] = (l.re, l.im);
                col += 2;
            }
        }
        if col != M {
            return None;
        }
        // The eigenvectors are scaled to a largest component of 1 (a
        // pair's two columns together, which keeps its block's form).
        let p_inv = solve(p, SMatrix::identity())?;
        if p.amax() * p_inv.amax() > MAX_CONDITION {
            return None;
        }
        let mut modal = Modal {
            p,
            p_inv,
            b: Blocks {
                c: SVector::zeros(),
                s: SVector::zeros(),
            },
            partner,
            lambda,
        };
        modal.b = modal.blocks(|al, be| (al, be));
        // The form must reproduce A: ‖AP − PB‖ small against ‖A‖‖P‖.
        let mut b = SMatrix::<f64, M, M>::zeros();
        for j in 0..M {
            let e = SVector::<f64, M>::from_fn(|i, _| f64::from(u8::from(i == j)));
            b.set_column(j, &modal.apply(&modal.b, &e));
        }
        let residual = (a * modal.p - modal.p * b).amax();
        if !(residual <= 1e-9 * a.amax().max(1e-300) * modal.p.amax()) {
            return None;
        }
        Some(modal)
    }

    /// A block matrix whose 2×2 block of α ± iβ is
    /// [[c, s], [−s, c]] with (c, s) = `f(α, β)` (1×1: c = f(λ, 0).0).
    fn blocks(&self, f: impl Fn(f64, f64) -> (f64, f64)) -> Blocks<M> {
        let mut b = Blocks {
            c: SVector::zeros(),
            s: SVector::zeros(),
        };
        let mut i = 0;
        while i < M {
            let (al, be) = self.lambda[i];
            let (c, s) = f(al, be);
            b.c[i] = c;
            if self.partner[i] == i {
                i += 1;
            } else {
                b.c[i + 1] = c;
                b.s[i] = s;
                b.s[i + 1] = -s;
                i += 2;
            }
        }
        b
    }

    /// exp(τB).
    pub fn exp(&self, tau: f64) -> Blocks<M> {
        self.blocks(|al, be| {
            let r = (al * tau).exp();
            let (sn, cs) = (be * tau).sin_cos();
            (r * cs, r * sn)
        })
    }

    /// The largest |β| of A's eigenvalues α ± iβ (rad/s).
    pub fn max_frequency(&self) -> f64 {
        self.lambda.iter().map(|l| l.1.abs()).fold(0.0, f64::max)
    }

    /// The fastest decay rate −α of A's eigenvalues (0 when none decays).
    pub fn max_decay(&self) -> f64 {
        self.lambda.iter().map(|l| -l.0).fold(0.0, f64::max)
    }

    /// τφ₁(τB) = (exp(τB) − I)B⁻¹, also where B is singular: per
    /// eigenvalue (e^{λτ} − 1)/λ, by its series τΣ(λτ)ᵏ/(k+1)! where
    /// |λτ| < 0.5 (the direct form would lose digits; 15 terms leave
    /// 0.5¹⁵/16! ≈ 1.5e-18).
    pub fn phi1(&self, tau: f64) -> Blocks<M> {
        self.blocks(|al, be| {
            let z = Complex::new(al * tau, be * tau);
            let v = if z.norm() < 0.5 {
                // 1 + z/2 (1 + z/3 (1 + … (1 + z/15))).
                let mut acc = Complex::new(1.0, 0.0);
                for k in (2..=15).rev() {
                    acc = Complex::new(1.0, 0.0) + z * acc / k as f64;
                }
                acc * tau
            } else {
                (z.exp() - Complex::new(1.0, 0.0)) / Complex::new(al, be)
            };
            (v.re, v.im)
        })
    }

    /// The block matrix times x.
    #[inline]
    pub fn apply(&self, b: &Blocks<M>, x: &SVector<f64, M>) -> SVector<f64, M> {
        // The partners gathered first, then two whole-vector products: the
        // same c·x + s·x_partner per row as a row-by-row form, in a shape
        // the compiler vectorises (this is the integrator's inner loop).
        let mut xp = *x;
        for (v, &j) in xp.iter_mut().zip(&self.partner) {
            *v = x[j];
        }
        b.c.component_mul(x) + b.s.component_mul(&xp)
    }
}

/// An eigenvector of A for λ by inverse iteration (two solves with a
/// shift 1e-10 off λ), scaled to a largest component of 1.
fn eigenvector(a: &DMatrix<f64>, l: Complex<f64>) -> Option<DVector<Complex<f64>>> {
    let n = a.nrows();
    let mu = l + Complex::new(1e-10 * l.norm().max(1.0), 0.0);
    let shifted = DMatrix::from_fn(n, n, |i, j| {
        Complex::new(a[(i, j)], 0.0) - if i == j { mu } else { Complex::new(0.0, 0.0) }
    });
    let lu = shifted.lu();
    let mut x = DVector::from_fn(n, |i, _| Complex::new(1.0 + 0.1 * i as f64, 0.0));
    for _ in 0..2 {
        x = lu.solve(&x)?;
        let big = x
            .iter()
            .copied()
            .max_by(|p, q| p.norm().total_cmp(&q.norm()))?;
        if !(big.norm() > 0.0) || !big.norm().is_finite() {
            return None;
        }
        x /= big;
    }
    Some(x)
}

/// X with A X = B by Gaussian elimination with partial pivoting (nalgebra's
/// LU does not take a generic fixed size); `None` when A is singular to
/// working precision.
pub fn solve<const M: usize, const K: usize>(
    mut a: SMatrix<f64, M, M>,
    mut b: SMatrix<f64, M, K>,
) -> Option<SMatrix<f64, M, K>> {
    let scale = a.amax();
    for c in 0..M {
        let (p, piv) = (c..M)
            .map(|r| (r, a[(r, c)].abs()))
            .fold((c, -1.0), |best, x| if x.1 > best.1 { x } else { best });
        if !(piv > 1e-14 * scale) {
            return None;
        }
        a.swap_rows(c, p);
        b.swap_rows(c, p);
        for r in c + 1..M {
            let l = a[(r, c)] / a[(c, c)];
            if l != 0.0 {
                for k in c..M {
                    a[(r, k)] -= l * a[(c, k)];
                }
                for k in 0..K {
                    b[(r, k)] -= l * b[(c, k)];
                }
            }
        }
    }
    for c in (0..M).rev() {
        for k in 0..K {
            let mut x = b[(c, k)];
            for j in c + 1..M {
                x -= a[(c, j)] * b[(j, k)];
            }
            b[(c, k)] = x / a[(c, c)];
        }
    }
    b.iter().all(|x| x.is_finite()).then_some(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solve_inverts_and_refuses_a_singular_matrix() {
        let a = SMatrix::<f64, 3, 3>::new(0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 4.0);
        let x = solve(a, SMatrix::<f64, 3, 3>::identity()).unwrap();
        assert!((a * x - SMatrix::<f64, 3, 3>::identity()).norm() < 1e-14);
        let s = SMatrix::<f64, 2, 2>::new(1.0, 2.0, 2.0, 4.0);
        assert!(solve(s, SMatrix::<f64, 2, 1>::new(1.0, 1.0)).is_none());
    }

    /// A damped oscillator, a real mode and a coupling: exp(τA) from the
    /// modal form equals nalgebra's Padé exponential to 1e-12.
    #[test]
    fn the_modal_form_reproduces_the_exponential() {
        let a = SMatrix::<f64, 4, 4>::new(
            0.0, 1.0, 0.0, 0.0, //
            -400.0, -0.4, 30.0, 0.0, //
            0.0, 0.0, 0.0, 1.0, //
            5.0, 0.0, -9.0, -7.0,
        );
        let m = Modal::of(&a).unwrap();
        for tau in [1e-3, 0.05, 0.7] {
            let d = DMatrix::from_column_slice(4, 4, (a * tau).as_slice()).exp();
            let e = SMatrix::<f64, 4, 4>::from_column_slice(d.as_slice());
            let eb = m.exp(tau);
            let em = SMatrix::<f64, 4, 4>::from_fn(|i, j| {
                let pe = m.apply(&eb, &SVector::from_fn(|k, _| m.p_inv[(k, j)]));
                m.p.row(i).dot(&pe.transpose())
            });
            let err = (em - e).amax() / e.amax();
            assert!(err < 1e-12, "τ {tau}: {err:e}");
        }
        // B τφ₁(τB) = exp(τB) − I.
        let x = SVector::<f64, 4>::new(1.0, -2.0, 0.5, 3.0);
        for tau in [1e-4, 0.3] {
            let lhs = m.apply(&m.b, &m.apply(&m.phi1(tau), &x));
            let rhs = m.apply(&m.exp(tau), &x) - x;
            assert!((lhs - rhs).amax() < 1e-12 * x.amax(), "τ {tau}");
        }
    }

    /// A Jordan block has no basis of eigenvectors: refused.
    #[test]
    fn a_defective_matrix_is_refused() {
        let a = SMatrix::<f64, 2, 2>::new(-1.0, 1.0, 0.0, -1.0);
        assert!(Modal::of(&a).is_none());
    }
}
