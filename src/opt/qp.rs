//! The direction-finding QP, solved with Clarabel:
//! min ½ dᵀHd + rᵀd  s.t.  A d ≤ b  (only finite rows are passed).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// A solved QP: the step and the inequality duals (≥ 0).
#[derive(Clone, Debug)]
pub struct QpSolution {
    pub d: Vec<f64>,
    pub duals: Vec<f64>,
    pub solved: bool,
}

/// Solves the QP; `h` is dense n × n (row-major, symmetric), `a` dense m × n.
pub fn solve_qp(h: &[Vec<f64>], r: &[f64], a: &[Vec<f64>], b: &[f64]) -> QpSolution {
    let n = r.len();
    let m = b.len();
    let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    for (j, hj) in h.iter().enumerate().take(n) {
        for (i, hi) in h.iter().enumerate().take(j + 1) {
            let v = 0.5 * (hi[j] + hj[i]);
            if v != 0.0 {
                pi.push(i);
                pj.push(j);
                pv.push(v);
            }
        }
    }
    let p = CscMatrix::new_from_triplets(n, n, pi, pj, pv);
    let (mut ai, mut aj, mut av) = (Vec::new(), Vec::new(), Vec::new());
    for (i, row) in a.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            if v != 0.0 {
                ai.push(i);
                aj.push(j);
                av.push(v);
            }
        }
    }
    let amat = CscMatrix::new_from_triplets(m, n, ai, aj, av);
    let cones = [SupportedConeT::NonnegativeConeT(m)];
    let fail = QpSolution {
        d: vec![0.0; n],
        duals: vec![0.0; m],
        solved: false,
    };
    // Tight tolerances first (the KKT test reads the duals); a QP that
    // cannot make progress to them (badly scaled rows: Clarabel's
    // `InsufficientProgress`) is solved again to 1e-8, which is still far
    // below the outer iteration's tolerances.
    for tol in [1e-12, 1e-8] {
        let Ok(settings) = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .tol_gap_abs(tol)
            .tol_gap_rel(tol)
            .tol_feas(tol)
            .max_iter(200)
            .build()
        else {
            return fail;
        };
        let Ok(mut solver) = DefaultSolver::new(&p, r, &amat, b, &cones, settings) else {
            return fail;
        };
        solver.solve();
        let s = &solver.solution;
        if matches!(s.status, SolverStatus::Solved | SolverStatus::AlmostSolved)
            && s.x.iter().all(|v| v.is_finite())
        {
            return QpSolution {
                d: s.x.clone(),
                duals: s.z.clone(),
                solved: true,
            };
        }
    }
    fail
}
