//! Gains (MODEL.md §5): a checked CARE solver ([`care`]), the LQR gain of
//! the plant linearised at the target, its least-squares mapping to output
//! feedback G₀ = argmin ‖G C_f − K‖_F, and closed-loop eigenvalues.

pub mod care;
pub mod shaping;

pub use care::{lyapunov, max_real_eig, solve_care, CareError, CareSolution};

use nalgebra::DMatrix;
use serde::Serialize;

/// A complex eigenvalue, serialisable.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Eig {
    pub re: f64,
    pub im: f64,
}

/// LQR and output-feedback gains of one plant.
#[derive(Clone, Debug)]
pub struct LqrGains {
    /// Full-state gain K = R⁻¹BᵀP (motors × states).
    pub k: DMatrix<f64>,
    /// Least-squares output feedback G₀ (motors × outputs).
    pub g0: DMatrix<f64>,
    pub care: CareSolution,
    /// Eigenvalues of A − BK and of A − B G₀ C_f, sorted by real part.
    pub eig_state: Vec<Eig>,
    pub eig_output: Vec<Eig>,
}

/// Eigenvalues sorted by (real, imaginary) so reports are reproducible;
/// all NaN when the matrix is not finite or its Schur iteration does not
/// converge (nalgebra's unbounded iteration spins forever on a matrix with
/// entries near 1e308, e.g. from a gain of 1e308 in a damaged file).
pub fn eigenvalues(m: &DMatrix<f64>) -> Vec<Eig> {
    let nan = || {
        vec![
            Eig {
                re: f64::NAN,
                im: f64::NAN
            };
            m.nrows()
        ]
    };
    let Some(eig) = complex_eigenvalues(m) else {
        return nan();
    };
    let mut v: Vec<Eig> = eig.iter().map(|z| Eig { re: z.re, im: z.im }).collect();
    v.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    v
}

/// The eigenvalues of a square matrix by a Schur decomposition with a
/// bounded iteration: `None` for a matrix that is not finite or whose
/// iteration does not converge.
pub fn complex_eigenvalues(m: &DMatrix<f64>) -> Option<nalgebra::DVector<nalgebra::Complex<f64>>> {
    if !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    // Far more sweeps than any finite, sanely scaled matrix needs.
    let schur = m.clone().try_schur(f64::EPSILON, 1000 * m.nrows().max(1))?;
    let eig = schur.complex_eigenvalues();
    eig.iter()
        .all(|z| z.re.is_finite() && z.im.is_finite())
        .then_some(eig)
}

/// G₀ = K C_f⁺ (the minimum-norm least-squares solution of G C_f = K).
pub fn output_feedback(k: &DMatrix<f64>, cf: &DMatrix<f64>) -> DMatrix<f64> {
    let svd = cf.transpose().svd(true, true);
    // Relative to the largest singular value: a sensor whose gain is many
    // orders below the others' is one the solve cannot see, whatever the
    // units (an absolute cut-off kept it at 1e-11 V/rad and dropped it at
    // 1e-12).
    let cut = 1e-12 * svd.singular_values.max();
    match svd.solve(&k.transpose(), cut) {
        Ok(gt) => gt.transpose(),
        Err(_) => DMatrix::zeros(k.nrows(), cf.nrows()),
    }
}

/// Closed-loop matrix A − B G C_f.
pub fn closed_loop(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    g: &DMatrix<f64>,
    cf: &DMatrix<f64>,
) -> DMatrix<f64> {
    a - b * g * cf
}

/// LQR of (A, B) with diagonal weights, mapped to output feedback through C_f.
pub fn lqr_gains(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q_diag: &[f64],
    r_diag: &[f64],
    cf: &DMatrix<f64>,
) -> Result<LqrGains, CareError> {
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(q_diag));
    let r = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(r_diag));
    let care = solve_care(a, b, &q, &r)?;
    let k = care.k.clone();
    let g0 = output_feedback(&k, cf);
    Ok(LqrGains {
        eig_state: eigenvalues(&(a - b * &k)),
        eig_output: eigenvalues(&closed_loop(a, b, &g0, cf)),
        k,
        g0,
        care,
    })
}
