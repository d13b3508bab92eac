//! The matrix exponential of a small fixed-size matrix: Higham's (2005)
//! scaling and squaring with the Padé approximant of the lowest degree
//! (3, 5, 7, 9 or 13) whose backward error bound holds at double
//! precision for the matrix's 1-norm. No allocation: everything is an
//! `SMatrix`. Used by the exponential integrator ([`super::lawson`]) when it
//! builds the propagators of a step size.

use nalgebra::SMatrix;

/// Largest 1-norm for which degree 3, 5, 7, 9, 13 is accurate to unit
/// roundoff (Higham 2005, table 2.3).
const THETA: [f64; 5] = [
    1.495_585_217_958_292e-2,
    2.539_398_330_063_23e-1,
    9.504_178_996_162_932e-1,
    2.097_847_961_257_068,
    5.371_920_351_148_152,
];

/// Padé coefficients b₀…b₁₃ of degree 13.
const B13: [f64; 14] = [
    64_764_752_532_480_000.0,
    32_382_376_266_240_000.0,
    7_771_770_303_897_600.0,
    1_187_353_796_428_800.0,
    129_060_195_264_000.0,
    10_559_470_521_600.0,
    670_442_572_800.0,
    33_522_128_640.0,
    1_323_241_920.0,
    40_840_800.0,
    960_960.0,
    16_380.0,
    182.0,
    1.0,
];

/// Padé coefficients of degrees 3, 5, 7, 9.
const B3: [f64; 4] = [120.0, 60.0, 12.0, 1.0];
const B5: [f64; 6] = [30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0];
const B7: [f64; 8] = [
    17_297_280.0,
    8_648_640.0,
    1_995_840.0,
    277_200.0,
    25_200.0,
    1512.0,
    56.0,
    1.0,
];
const B9: [f64; 10] = [
    17_643_225_600.0,
    8_821_612_800.0,
    2_075_673_600.0,
    302_702_400.0,
    30_270_240.0,
    2_162_160.0,
    110_880.0,
    3960.0,
    90.0,
    1.0,
];

fn one_norm<const M: usize>(a: &SMatrix<f64, M, M>) -> f64 {
    a.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// U and V of a Padé approximant of degree 2m+1 ≤ 9 from the even powers
/// A², A⁴, …: U = A Σ b₂ₖ₊₁ A²ᵏ, V = Σ b₂ₖ A²ᵏ.
fn pade_low<const M: usize>(
    a: &SMatrix<f64, M, M>,
    b: &[f64],
) -> (SMatrix<f64, M, M>, SMatrix<f64, M, M>) {
    let id = SMatrix::<f64, M, M>::identity();
    let a2 = a * a;
    let mut pow = id;
    let mut u = SMatrix::<f64, M, M>::zeros();
    let mut v = SMatrix::<f64, M, M>::zeros();
    for k in 0..b.len() / 2 {
        v += pow * b[2 * k];
        u += pow * b[2 * k + 1];
        if 2 * k + 2 < b.len() {
            pow *= a2;
        }
    }
    (a * u, v)
}

/// U and V of degree 13 (Higham's grouping: three powers, six products).
fn pade13<const M: usize>(a: &SMatrix<f64, M, M>) -> (SMatrix<f64, M, M>, SMatrix<f64, M, M>) {
    let b = &B13;
    let id = SMatrix::<f64, M, M>::identity();
    let a2 = a * a;
    let a4 = a2 * a2;
    let a6 = a4 * a2;
    let u_in =
        a6 * (a6 * b[13] + a4 * b[11] + a2 * b[9]) + a6 * b[7] + a4 * b[5] + a2 * b[3] + id * b[1];
    let u = a * u_in;
    let v =
        a6 * (a6 * b[12] + a4 * b[10] + a2 * b[8]) + a6 * b[6] + a4 * b[4] + a2 * b[2] + id * b[0];
    (u, v)
}

/// exp(A). Returns `None` when A is not finite or the Padé denominator is
/// singular (neither happens for a finite matrix of moderate norm).
pub fn expm<const M: usize>(a: &SMatrix<f64, M, M>) -> Option<SMatrix<f64, M, M>> {
    if !a.iter().all(|v| v.is_finite()) {
        return None;
    }
    let norm = one_norm(a);
    let (u, v, squarings) = if norm <= THETA[0] {
        let (u, v) = pade_low(a, &B3);
        (u, v, 0)
    } else if norm <= THETA[1] {
        let (u, v) = pade_low(a, &B5);
        (u, v, 0)
    } else if norm <= THETA[2] {
        let (u, v) = pade_low(a, &B7);
        (u, v, 0)
    } else if norm <= THETA[3] {
        let (u, v) = pade_low(a, &B9);
        (u, v, 0)
    } else {
        let s = (norm / THETA[4]).log2().ceil().max(0.0) as i32;
        let scaled = a * 2f64.powi(-s);
        let (u, v) = pade13(&scaled);
        (u, v, s)
    };
    let mut r = solve(v - u, v + u)?;
    for _ in 0..squarings {
        r = r * r;
    }
    r.iter().all(|x| x.is_finite()).then_some(r)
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
    use nalgebra::{DMatrix, Matrix2, SMatrix};

    /// exp of a damped rotation is known in closed form: every degree of
    /// the Padé ladder (norms from 1e-3 to 50) within 1e-13 relative.
    #[test]
    fn damped_rotation_is_exact() {
        for scale in [1e-3, 0.1, 0.5, 1.5, 4.0, 50.0] {
            let (s, w) = (-0.3 * scale, 2.0 * scale);
            let a = Matrix2::new(s, -w, w, s);
            let e = expm(&a).unwrap();
            let want = Matrix2::new(w.cos(), -w.sin(), w.sin(), w.cos()) * s.exp();
            let err = (e - want).norm() / want.norm();
            assert!(err < 1e-13, "scale {scale}: {err:e}");
        }
    }

    /// A general 8×8 matrix against nalgebra's own (dynamic-size) expm.
    #[test]
    fn agrees_with_nalgebra() {
        for scale in [0.01, 0.3, 1.0, 3.0, 20.0] {
            let a = SMatrix::<f64, 8, 8>::from_fn(|i, j| {
                scale
                    * (((i * 7 + j * 3) % 11) as f64 / 11.0 - 0.5 + if i == j { -0.4 } else { 0.0 })
            });
            let want = DMatrix::from_column_slice(8, 8, a.as_slice()).exp();
            let e = expm(&a).unwrap();
            let err = (DMatrix::from_column_slice(8, 8, e.as_slice()) - &want).norm() / want.norm();
            assert!(err < 1e-12, "scale {scale}: {err:e}");
        }
    }

    #[test]
    fn solve_inverts_and_refuses_a_singular_matrix() {
        let a = SMatrix::<f64, 3, 3>::new(0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 4.0);
        let x = solve(a, SMatrix::<f64, 3, 3>::identity()).unwrap();
        assert!((a * x - SMatrix::<f64, 3, 3>::identity()).norm() < 1e-14);
        let s = SMatrix::<f64, 2, 2>::new(1.0, 2.0, 2.0, 4.0);
        assert!(solve(s, SMatrix::<f64, 2, 1>::new(1.0, 1.0)).is_none());
    }

    #[test]
    fn non_finite_input_gives_none() {
        let a = Matrix2::new(f64::NAN, 0.0, 0.0, 1.0);
        assert!(expm(&a).is_none());
    }
}
