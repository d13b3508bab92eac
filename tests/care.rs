//! CARE solver against problems with known solutions.

mod common;

use nalgebra::{dmatrix, DMatrix};
use slewgear::control::{lyapunov, max_real_eig, solve_care, CareError};

#[test]
fn scalar_care_has_the_closed_form_root() {
    // 2ap − p²b²/r + q = 0 ⇒ p = r(a + √(a² + b²q/r))/b².
    for (a, b, q, r) in [
        (1.0, 1.0, 1.0, 1.0),
        (-2.0, 0.5, 3.0, 0.1),
        (0.3, 2.0, 1e-3, 10.0),
    ] {
        let s = solve_care(&dmatrix![a], &dmatrix![b], &dmatrix![q], &dmatrix![r]).unwrap();
        let p = r * (a + (a * a + b * b * q / r).sqrt()) / (b * b);
        assert!(
            (s.p[(0, 0)] - p).abs() < 1e-12 * p.max(1.0),
            "{} vs {p}",
            s.p[(0, 0)]
        );
    }
}

#[test]
fn double_integrator() {
    // A = [[0,1],[0,0]], B = [0;1], Q = I, R = 1 ⇒ P = [[√3, 1], [1, √3]].
    let a = dmatrix![0.0, 1.0; 0.0, 0.0];
    let b = dmatrix![0.0; 1.0];
    let s = solve_care(&a, &b, &DMatrix::identity(2, 2), &dmatrix![1.0]).unwrap();
    let r3 = 3f64.sqrt();
    let expect = dmatrix![r3, 1.0; 1.0, r3];
    assert!((s.p - expect).norm() < 1e-12);
}

#[test]
fn carex_example_with_known_solution() {
    // The double integrator with Q = diag(1, 2), R = 1 (Benner–Laub–Mehrmann
    // CAREX collection form): X = [[2, 1], [1, 2]] exactly.
    let a = dmatrix![0.0, 1.0; 0.0, 0.0];
    let b = dmatrix![0.0; 1.0];
    let q = dmatrix![1.0, 0.0; 0.0, 2.0];
    let s = solve_care(&a, &b, &q, &dmatrix![1.0]).unwrap();
    assert!((s.p - dmatrix![2.0, 1.0; 1.0, 2.0]).norm() < 1e-12);
}

#[test]
fn random_systems_agree_with_newton_kleinman_from_a_stable_start() {
    // Independent route: for a stable A, Newton–Kleinman from K = 0
    // converges to the stabilising solution; compare after 30 steps.
    let mut seed = 7u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    };
    for n in [3, 6, 10] {
        let mut a = DMatrix::from_fn(n, n, |_, _| rnd());
        let shift = max_real_eig(&a) + 0.5;
        a -= DMatrix::identity(n, n) * shift;
        let b = DMatrix::from_fn(n, 2, |_, _| rnd());
        let q = DMatrix::identity(n, n);
        let r = DMatrix::identity(2, 2);
        let s = solve_care(&a, &b, &q, &r).unwrap();
        assert!(
            s.relative_residual < 1e-12,
            "n = {n}: {}",
            s.relative_residual
        );
        let mut p = DMatrix::zeros(n, n);
        for _ in 0..30 {
            let k = b.transpose() * &p;
            let ak = &a - &b * &k;
            p = lyapunov(&ak, &(&q + k.transpose() * &k)).unwrap();
        }
        assert!((&s.p - &p).norm() < 1e-9 * p.norm(), "n = {n}");
    }
}

#[test]
fn unstabilisable_pair_is_an_error_not_an_answer() {
    // An unstable mode that B cannot reach.
    let a = dmatrix![1.0, 0.0; 0.0, -1.0];
    let b = dmatrix![0.0; 1.0];
    let r = solve_care(&a, &b, &DMatrix::identity(2, 2), &dmatrix![1.0]);
    assert!(r.is_err(), "{r:?}");
    let r = solve_care(&a, &b, &DMatrix::identity(2, 2), &dmatrix![-1.0]);
    assert_eq!(r.unwrap_err(), CareError::RNotPositive);
}

#[test]
fn one_beam_residual_is_below_1e_9_relative() {
    let s = common::one_beam_study();
    let (a, b) = s.circular.linearise();
    let c = &s.lqr.care;
    assert!(c.relative_residual < 1e-9, "{}", c.relative_residual);
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&s.q_diag));
    let p = &c.p;
    let res = a.transpose() * p + p * &a - p * &b * b.transpose() * p / s.r + &q;
    assert!(res.norm() / (q.norm() + 2.0 * (a.transpose() * p).norm()) < 1e-9);
    assert!((p - p.transpose()).norm() < 1e-12 * p.norm());
    assert!(c.max_closed_loop_real < 0.0);
    // G₀ = K C_f⁺ is the least-squares fit: the residual is orthogonal to
    // the row space of C_f.
    let resid = &s.lqr.k - &s.lqr.g0 * &s.circular.cf;
    assert!((resid * s.circular.cf.transpose()).norm() < 1e-10 * s.lqr.k.norm());
}
