//! Small numerical kernels shared by the models: Gauss–Legendre quadrature,
//! safeguarded scalar root finding and minimisation, and monotone cubic
//! (Fritsch–Carlson PCHIP) interpolation, and a fixed-size symmetric
//! positive definite solve for the kernels' mass matrices; a serde reader
//! for the NaN that JSON holds as `null`; numbers for messages.

use nalgebra::{SMatrix, SVector};

/// A number as a message shows it: as written for everyday sizes, in
/// e-notation beyond them (1e300 printed as `{}` is 301 digits).
pub fn show(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e6).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// A residual in a report's sentence or table, to three digits. One that
/// is not finite is written to result.json as null and read back as NaN,
/// so inf and NaN read alike ("not finite") and a report drawn again from
/// the file says what the run said.
pub fn sci(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2e}")
    } else {
        "not finite".into()
    }
}

/// Gauss–Legendre nodes and weights on [−1, 1] (Newton on Pₙ, Golub-free).
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n.div_ceil(2) {
        // Tricomi's initial guess, then Newton.
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 { 1.0 } else { p1 };
            let pnm1 = if n == 1 { 1.0 } else { p0 };
            dp = n as f64 * (z * pn - pnm1) / (z * z - 1.0);
            let dz = pn / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        x[i] = -z;
        x[n - 1 - i] = z;
        w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
        w[n - 1 - i] = w[i];
    }
    (x, w)
}

/// Eight-point Gauss–Legendre rule used by the composite integrators.
#[derive(Clone, Debug)]
pub struct Gl8 {
    x: [f64; 8],
    w: [f64; 8],
}

impl Gl8 {
    pub fn new() -> Self {
        let (x, w) = gauss_legendre(8);
        Gl8 {
            x: x.try_into().unwrap_or([0.0; 8]),
            w: w.try_into().unwrap_or([0.0; 8]),
        }
    }
    /// ∫ₐᵇ f over one panel.
    pub fn panel(&self, f: &mut impl FnMut(f64) -> f64, a: f64, b: f64) -> f64 {
        let (m, h) = (0.5 * (a + b), 0.5 * (b - a));
        let mut s = 0.0;
        for k in 0..8 {
            s += self.w[k] * f(m + h * self.x[k]);
        }
        s * h
    }
    /// Composite rule over `panels` equal panels.
    pub fn integrate(&self, mut f: impl FnMut(f64) -> f64, a: f64, b: f64, panels: usize) -> f64 {
        let h = (b - a) / panels as f64;
        (0..panels)
            .map(|k| self.panel(&mut f, a + k as f64 * h, a + (k + 1) as f64 * h))
            .sum()
    }
}

impl Default for Gl8 {
    fn default() -> Self {
        Self::new()
    }
}

/// Root of f on [a, b] with f(a), f(b) of opposite sign (bisection + secant,
/// i.e. the Illinois variant of regula falsi); `None` if not bracketed.
pub fn find_root(mut f: impl FnMut(f64) -> f64, mut a: f64, mut b: f64, tol: f64) -> Option<f64> {
    let (mut fa, mut fb) = (f(a), f(b));
    if !(fa.is_finite() && fb.is_finite()) || fa * fb > 0.0 {
        return None;
    }
    if fa == 0.0 {
        return Some(a);
    }
    if fb == 0.0 {
        return Some(b);
    }
    let mut side = 0;
    for _ in 0..200 {
        let c = (a * fb - b * fa) / (fb - fa);
        let c = if c.is_finite() && c > a.min(b) && c < a.max(b) {
            c
        } else {
            0.5 * (a + b)
        };
        let fc = f(c);
        if fc == 0.0 || (b - a).abs() < tol {
            return Some(c);
        }
        if fc * fb < 0.0 {
            a = b;
            fa = fb;
            b = c;
            fb = fc;
            side = 0;
        } else {
            b = c;
            fb = fc;
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        }
        if (b - a).abs() < tol {
            return Some(b);
        }
    }
    Some(b)
}

/// Minimum of f over [lo, hi]: a dense scan of `samples` points, then a
/// golden-section refinement around the best sample. Returns (x, f(x)).
pub fn minimise_scan(
    mut f: impl FnMut(f64) -> f64,
    lo: f64,
    hi: f64,
    samples: usize,
) -> (f64, f64) {
    let n = samples.max(3);
    let h = (hi - lo) / (n - 1) as f64;
    let (mut bi, mut bf) = (0, f64::INFINITY);
    for i in 0..n {
        let v = f(lo + i as f64 * h);
        if v < bf || (v.is_nan() && bf.is_finite()) {
            bi = i;
            bf = v;
        }
    }
    let mut a = lo + (bi.saturating_sub(1)) as f64 * h;
    let mut b = (lo + (bi + 1) as f64 * h).min(hi);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = b - g * (b - a);
    let mut x2 = a + g * (b - a);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..60 {
        if f1 < f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - g * (b - a);
            f1 = f(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + g * (b - a);
            f2 = f(x2);
        }
    }
    let (xm, fm) = if f1 < f2 { (x1, f1) } else { (x2, f2) };
    if fm < bf {
        (xm, fm)
    } else {
        (lo + bi as f64 * h, bf)
    }
}

/// Monotone piecewise-cubic Hermite interpolant (Fritsch–Carlson slopes).
#[derive(Clone, Debug)]
pub struct Pchip {
    x: Vec<f64>,
    y: Vec<f64>,
    d: Vec<f64>,
}

impl Pchip {
    /// Points must have strictly increasing x (checked by problem validation).
    pub fn new(x: Vec<f64>, y: Vec<f64>) -> Self {
        let n = x.len();
        let mut d = vec![0.0; n];
        let h: Vec<f64> = (0..n - 1).map(|i| x[i + 1] - x[i]).collect();
        let del: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
        if n == 2 {
            d[0] = del[0];
            d[1] = del[0];
        } else {
            for i in 1..n - 1 {
                if del[i - 1] * del[i] > 0.0 {
                    let w1 = 2.0 * h[i] + h[i - 1];
                    let w2 = h[i] + 2.0 * h[i - 1];
                    d[i] = (w1 + w2) / (w1 / del[i - 1] + w2 / del[i]);
                }
            }
            // One-sided three-point end slopes, limited to keep monotonicity.
            let end = |h0: f64, h1: f64, d0: f64, d1: f64| {
                let s = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
                if s * d0 <= 0.0 {
                    0.0
                } else if d0 * d1 <= 0.0 && s.abs() > 3.0 * d0.abs() {
                    3.0 * d0
                } else {
                    s
                }
            };
            d[0] = end(h[0], h[1], del[0], del[1]);
            d[n - 1] = end(h[n - 2], h[n - 3], del[n - 2], del[n - 3]);
        }
        Pchip { x, y, d }
    }

    /// Value and first two derivatives at t. Outside the points the value
    /// holds the end point's: a cubic extrapolated from an end segment
    /// grows as ((t − x)/h)³, which for a narrow segment overflowed to NaN
    /// within the margin around the table that the angle maps span.
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let n = self.x.len();
        if t < self.x[0] {
            return (self.y[0], 0.0, 0.0);
        }
        if t > self.x[n - 1] {
            return (self.y[n - 1], 0.0, 0.0);
        }
        let i = match self.x.partition_point(|&xi| xi <= t) {
            0 => 0,
            k if k >= n => n - 2,
            k => k - 1,
        };
        let h = self.x[i + 1] - self.x[i];
        let s = (t - self.x[i]) / h;
        let (y0, y1, d0, d1) = (self.y[i], self.y[i + 1], self.d[i] * h, self.d[i + 1] * h);
        // Hermite basis in s.
        let h00 = 2.0 * s.powi(3) - 3.0 * s * s + 1.0;
        let h10 = s.powi(3) - 2.0 * s * s + s;
        let h01 = -2.0 * s.powi(3) + 3.0 * s * s;
        let h11 = s.powi(3) - s * s;
        let v = h00 * y0 + h10 * d0 + h01 * y1 + h11 * d1;
        let dv = (6.0 * s * s - 6.0 * s) * y0
            + (3.0 * s * s - 4.0 * s + 1.0) * d0
            + (-6.0 * s * s + 6.0 * s) * y1
            + (3.0 * s * s - 2.0 * s) * d1;
        let d2v = (12.0 * s - 6.0) * y0
            + (6.0 * s - 4.0) * d0
            + (-12.0 * s + 6.0) * y1
            + (6.0 * s - 2.0) * d1;
        (v, dv / h, d2v / (h * h))
    }

    pub fn knots(&self) -> &[f64] {
        &self.x
    }
}

/// Solves M x = b for a symmetric positive definite M (only its lower
/// triangle is read) by Cholesky, on fixed-size arrays: no allocation and
/// loops the compiler unrolls. It is the two-beam kernel's solve at every
/// evaluation, where nalgebra's generic factorisation and triangular solves
/// took nearly half of a slew. None when M is not positive definite (or
/// holds a NaN).
#[inline]
#[allow(clippy::needless_range_loop)] // the index form of the textbook recurrences
pub fn spd_solve<const D: usize>(
    m: &SMatrix<f64, D, D>,
    b: &SVector<f64, D>,
) -> Option<SVector<f64, D>> {
    // Row-major lower factor and the inverse of its diagonal.
    let mut l = [[0.0f64; D]; D];
    let mut inv = [0.0f64; D];
    for j in 0..D {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if !(d > 0.0) {
            return None;
        }
        let ljj = d.sqrt();
        l[j][j] = ljj;
        inv[j] = 1.0 / ljj;
        for i in j + 1..D {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s * inv[j];
        }
    }
    let mut y = [0.0f64; D];
    for i in 0..D {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s * inv[i];
    }
    let mut x = SVector::<f64, D>::zeros();
    for i in (0..D).rev() {
        let mut s = y[i];
        for k in i + 1..D {
            s -= l[k][i] * x[k];
        }
        x[i] = s * inv[i];
    }
    Some(x)
}

/// serde: an `f64` field that serde_json wrote as `null` (as it writes NaN
/// and ±∞) read back as NaN, so a result holding a failed case's NaN
/// reads back instead of being refused as damaged.
pub fn f64_or_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    use serde::Deserialize;
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

#[cfg(test)]
mod tests {
    #[test]
    fn message_numbers_switch_to_e_notation_beyond_everyday_sizes() {
        use super::show;
        assert_eq!(show(0.25), "0.25");
        assert_eq!(show(-4.0), "-4");
        assert_eq!(show(0.0), "0");
        assert_eq!(show(1e300), "1e300");
        assert_eq!(show(1e-12), "1e-12");
        assert_eq!(show(f64::NAN), "NaN");
    }

    #[test]
    fn spd_solve_matches_nalgebra_and_refuses_indefinite() {
        // A deterministic SPD 8×8 (AᵀA + I, entries from a fixed LCG),
        // conditioned like the two-beam mass matrix (1e-4 … 1).
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let a = nalgebra::SMatrix::<f64, 8, 8>::from_fn(|_, _| rnd());
        let s = nalgebra::SMatrix::<f64, 8, 8>::from_fn(|i, j| {
            if i == j {
                10f64.powi(-(i as i32) / 2)
            } else {
                0.0
            }
        });
        let m = s * (a.transpose() * a + nalgebra::SMatrix::identity()) * s;
        let b = nalgebra::SVector::<f64, 8>::from_fn(|_, _| rnd());
        let x = spd_solve(&m, &b).unwrap();
        let reference = m.cholesky().unwrap().solve(&b);
        // Both are backward stable; cond(M) ~ 1e5, so agreement to ~1e-11.
        assert!((x - reference).norm() <= 1e-10 * reference.norm());
        assert!((m * x - b).norm() <= 1e-12 * b.norm().max(1.0));
        let mut bad = m;
        bad[(3, 3)] = -1.0;
        assert!(spd_solve(&bad, &b).is_none());
        bad[(3, 3)] = f64::NAN;
        assert!(spd_solve(&bad, &b).is_none());
    }

    use super::*;

    #[test]
    fn gauss_legendre_integrates_polynomials_exactly() {
        // An n-point rule is exact to degree 2n − 1.
        let (x, w) = gauss_legendre(8);
        let s: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(14)).sum();
        assert!((s - 2.0 / 15.0).abs() < 1e-14);
        let (x, w) = gauss_legendre(64);
        let s: f64 = x.iter().zip(&w).map(|(x, w)| w * x.cos()).sum();
        assert!((s - 2.0 * 1f64.sin()).abs() < 1e-14);
    }

    #[test]
    fn root_and_minimum() {
        let r = find_root(|x| x * x - 2.0, 0.0, 2.0, 1e-14).unwrap();
        assert!((r - 2f64.sqrt()).abs() < 1e-12);
        let (x, f) = minimise_scan(|x| (x - 0.3).powi(2) + 1.0, -1.0, 1.0, 11);
        assert!((x - 0.3).abs() < 1e-7 && (f - 1.0).abs() < 1e-12);
    }

    #[test]
    fn pchip_reproduces_data_and_monotonicity() {
        let p = Pchip::new(vec![0.0, 1.0, 2.0, 3.0], vec![0.0, 1.0, 1.0, 2.0]);
        assert!((p.eval(1.0).0 - 1.0).abs() < 1e-15);
        let mut prev = -1.0;
        for i in 0..=300 {
            let v = p.eval(i as f64 / 100.0).0;
            assert!(v >= prev - 1e-15);
            prev = v;
        }
        // A straight line is reproduced exactly, with zero curvature.
        let p = Pchip::new(vec![0.0, 0.5, 2.0], vec![1.0, 2.0, 5.0]);
        let (v, d, d2) = p.eval(1.3);
        assert!((v - 3.6).abs() < 1e-14 && (d - 2.0).abs() < 1e-14 && d2.abs() < 1e-12);
    }
}
