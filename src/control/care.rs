//! Continuous algebraic Riccati equation AᵀP + PA − PBR⁻¹BᵀP + Q = 0.
//!
//! Route (no maintained Rust CARE solver works on nalgebra): the matrix
//! sign function of the Hamiltonian
//! with determinant scaling, P from the least-squares solve of
//! [W12; W22 + I] P = −[W11 + I; W21], then Newton–Kleinman polishing steps
//! (each a Lyapunov solve). The answer is checked — residual, symmetry,
//! closed-loop stability — and an error is returned when a check fails.

use nalgebra::DMatrix;
use std::time::Instant;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CareError {
    #[error("matrix dimensions do not fit: {0}")]
    Dimensions(String),
    #[error("R is not positive definite")]
    RNotPositive,
    #[error("the Hamiltonian has eigenvalues on (or near) the imaginary axis: the pair is not stabilisable/detectable")]
    SignFunctionFailed,
    #[error("the solution failed its check: {0}")]
    CheckFailed(String),
}

/// A CARE solution with its quality figures.
#[derive(Clone, Debug)]
pub struct CareSolution {
    pub p: DMatrix<f64>,
    /// K = R⁻¹BᵀP.
    pub k: DMatrix<f64>,
    /// ‖AᵀP + PA − PBR⁻¹BᵀP + Q‖_F divided by the sum of the terms' norms.
    pub relative_residual: f64,
    /// Largest real part of the eigenvalues of A − BK.
    pub max_closed_loop_real: f64,
    pub sign_iterations: usize,
    pub newton_steps: usize,
    pub seconds: f64,
}

fn fro(m: &DMatrix<f64>) -> f64 {
    m.norm()
}

/// Residual matrix of the CARE at P.
fn residual(
    a: &DMatrix<f64>,
    s: &DMatrix<f64>,
    q: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> (DMatrix<f64>, f64) {
    let atp = a.transpose() * p;
    let psp = p * s * p;
    let r = &atp + atp.transpose() - &psp + q;
    let scale = fro(q) + 2.0 * fro(&atp) + fro(&psp);
    let rel = fro(&r) / scale.max(f64::MIN_POSITIVE);
    (r, rel)
}

/// Solves AᵀX + XA + C = 0 by the Kronecker form (n ≤ ~30 here, so the
/// n² × n² LU is cheap and exact to round-off).
pub fn lyapunov(a: &DMatrix<f64>, c: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let mut big = DMatrix::zeros(n * n, n * n);
    // vec(AᵀX + XA) = (I ⊗ Aᵀ + Aᵀ ⊗ I) vec(X), column-major vec.
    for j in 0..n {
        for i in 0..n {
            let row = j * n + i;
            for k in 0..n {
                // (AᵀX)_{ij} = Σ_k A_{ki} X_{kj}
                big[(row, j * n + k)] += a[(k, i)];
                // (XA)_{ij} = Σ_k X_{ik} A_{kj}
                big[(row, k * n + i)] += a[(k, j)];
            }
        }
    }
    let rhs = DMatrix::from_iterator(n * n, 1, c.iter().map(|v| -v));
    let x = big.lu().solve(&rhs)?;
    let x = DMatrix::from_iterator(n, n, x.iter().copied());
    Some((&x + x.transpose()) * 0.5)
}

/// Max real part of the eigenvalues of a square matrix (NaN when they
/// cannot be computed, see [`super::complex_eigenvalues`]).
pub fn max_real_eig(m: &DMatrix<f64>) -> f64 {
    super::complex_eigenvalues(m).map_or(f64::NAN, |e| {
        e.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max)
    })
}

/// Solves the CARE for (A, B, Q, R); see the module doc.
pub fn solve_care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<CareSolution, CareError> {
    let start = Instant::now();
    let n = a.nrows();
    let m = b.ncols();
    if a.ncols() != n || b.nrows() != n || q.shape() != (n, n) || r.shape() != (m, m) {
        return Err(CareError::Dimensions(format!(
            "A {:?}, B {:?}, Q {:?}, R {:?}",
            a.shape(),
            b.shape(),
            q.shape(),
            r.shape()
        )));
    }
    let rchol = r.clone().cholesky().ok_or(CareError::RNotPositive)?;
    let rinv = rchol.inverse();
    let s = b * &rinv * b.transpose();
    // Hamiltonian H = [[A, −S], [−Q, −Aᵀ]].
    let mut h = DMatrix::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(a);
    h.view_mut((0, n), (n, n)).copy_from(&(-&s));
    h.view_mut((n, 0), (n, n)).copy_from(&(-q));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    let mut z = h;
    let mut iters = 0;
    let dim = (2 * n) as f64;
    loop {
        iters += 1;
        let lu = z.clone().lu();
        // Determinant scaling c = |det Z|^{1/(2n)}, from the LU diagonal in
        // logarithms (the determinant itself over/underflows).
        let logdet: f64 = lu.u().diagonal().iter().map(|d| d.abs().ln()).sum();
        let zinv = lu.try_inverse().ok_or(CareError::SignFunctionFailed)?;
        let c = (logdet / dim).exp();
        let c = if c.is_finite() && c > 0.0 { c } else { 1.0 };
        let znew = (&z / c + &zinv * c) * 0.5;
        let change = fro(&(&znew - &z)) / fro(&z).max(f64::MIN_POSITIVE);
        z = znew;
        if change < 1e-13 {
            break;
        }
        if iters >= 100 || !change.is_finite() {
            return Err(CareError::SignFunctionFailed);
        }
    }
    let w11 = z.view((0, 0), (n, n)).into_owned();
    let w12 = z.view((0, n), (n, n)).into_owned();
    let w21 = z.view((n, 0), (n, n)).into_owned();
    let w22 = z.view((n, n), (n, n)).into_owned();
    let id = DMatrix::<f64>::identity(n, n);
    let mut lhs = DMatrix::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n)).copy_from(&w12);
    lhs.view_mut((n, 0), (n, n)).copy_from(&(&w22 + &id));
    let mut rhs = DMatrix::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n)).copy_from(&(-(&w11 + &id)));
    rhs.view_mut((n, 0), (n, n)).copy_from(&(-&w21));
    let svd = lhs.svd(true, true);
    let mut p = svd
        .solve(&rhs, 1e-14)
        .map_err(|e| CareError::CheckFailed(e.to_string()))?;
    p = (&p + p.transpose()) * 0.5;

    // Newton–Kleinman polishing from the (stabilising) sign-function answer.
    let mut newton = 0;
    let (_, mut rel) = residual(a, &s, q, &p);
    for _ in 0..4 {
        if rel < 1e-14 {
            break;
        }
        let k = &rinv * b.transpose() * &p;
        let ak = a - b * &k;
        let c = q + k.transpose() * r * &k;
        let Some(pn) = lyapunov(&ak, &c) else { break };
        let (_, rn) = residual(a, &s, q, &pn);
        newton += 1;
        if rn < rel {
            p = pn;
            rel = rn;
        } else {
            break;
        }
    }
    let k = &rinv * b.transpose() * &p;
    let max_re = max_real_eig(&(a - b * &k));
    let asym = fro(&(&p - p.transpose())) / fro(&p).max(f64::MIN_POSITIVE);
    if !(rel < 1e-8) {
        return Err(CareError::CheckFailed(format!(
            "relative residual {rel:.3e}"
        )));
    }
    if !(asym < 1e-12) {
        return Err(CareError::CheckFailed(format!(
            "P not symmetric ({asym:.3e})"
        )));
    }
    if !(max_re < 0.0) {
        return Err(CareError::CheckFailed(format!(
            "closed loop not stable (max Re λ = {max_re:.3e})"
        )));
    }
    Ok(CareSolution {
        p,
        k,
        relative_residual: rel,
        max_closed_loop_real: max_re,
        sign_iterations: iters,
        newton_steps: newton,
        seconds: start.elapsed().as_secs_f64(),
    })
}
