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
    solve_as_posed(h, r, a, b)
}

/// [`solve_qp`], and where Clarabel cannot solve the QP as posed, once
/// more in scaled variables (see [`solve_qp_equilibrated`]); a QP solved as
/// posed is that answer. GRG's direction QP uses it, whose failure leaves
/// a projected-gradient step. SQP's does not: a failed direction QP there
/// resets B or raises the penalty, and a design run's restart of a stalled
/// case rests on that (the tiny problem's case 3 with T_req = 5 s ended
/// unconverged when its failing elastic QPs were solved scaled instead).
pub fn solve_qp_rescued(h: &[Vec<f64>], r: &[f64], a: &[Vec<f64>], b: &[f64]) -> QpSolution {
    let first = solve_as_posed(h, r, a, b);
    if first.solved {
        return first;
    }
    solve_qp_equilibrated(h, r, a, b).unwrap_or(first)
}

/// The QP in variables u = d/D, with D each variable's widest one-sided
/// extent (from its single-variable rows; 1 where it has none), the rows
/// divided by their largest entry and the objective by its largest
/// gradient entry. A trust box of 2e8 beside rows of width 1 (min −x−y on
/// the band |x − y| ≤ 1, far out) left Clarabel with `InsufficientProgress`
/// at every tolerance, and GRG fell back to a unit step there, forever.
pub fn solve_qp_equilibrated(
    h: &[Vec<f64>],
    r: &[f64],
    a: &[Vec<f64>],
    b: &[f64],
) -> Option<QpSolution> {
    let n = r.len();
    let mut dscale = vec![0.0f64; n];
    for (row, &bi) in a.iter().zip(b) {
        let mut nz = row.iter().enumerate().filter(|(_, v)| **v != 0.0);
        if let (Some((j, &v)), None) = (nz.next(), nz.next()) {
            dscale[j] = dscale[j].max(bi / v.abs());
        }
    }
    for d in &mut dscale {
        if !(d.is_finite() && *d > 0.0) {
            *d = 1.0;
        }
    }
    let hs: Vec<Vec<f64>> = (0..n)
        .map(|i| (0..n).map(|j| h[i][j] * dscale[i] * dscale[j]).collect())
        .collect();
    let rs: Vec<f64> = (0..n).map(|j| r[j] * dscale[j]).collect();
    // The gradient to unit size (by H's largest entry the objective at
    // the band's solution was 1e-9, within the duality gap's tolerance,
    // and the step came out half its size).
    let rmax = rs.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let c = if rmax > 0.0 {
        rmax
    } else {
        hs.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()))
    };
    if !(c.is_finite() && c > 0.0) {
        return None;
    }
    let hs: Vec<Vec<f64>> = hs
        .iter()
        .map(|row| row.iter().map(|v| v / c).collect())
        .collect();
    let rs: Vec<f64> = rs.iter().map(|v| v / c).collect();
    let mut w = Vec::with_capacity(b.len());
    let mut as_ = Vec::with_capacity(b.len());
    let mut bs = Vec::with_capacity(b.len());
    for (row, &bi) in a.iter().zip(b) {
        let scaled: Vec<f64> = row.iter().zip(&dscale).map(|(v, d)| v * d).collect();
        let m = scaled.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let wi = if m > 0.0 && m.is_finite() {
            1.0 / m
        } else {
            1.0
        };
        as_.push(scaled.iter().map(|v| v * wi).collect::<Vec<_>>());
        bs.push(bi * wi);
        w.push(wi);
    }
    // A round-off entry alone in a row can set a scale of 1e20 and H's
    // entries past f64: such a scaling is no rescue.
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !(hs.iter().all(|r| finite(r))
        && finite(&rs)
        && as_.iter().all(|r| finite(r))
        && finite(&bs))
    {
        return None;
    }
    let sol = solve_as_posed(&hs, &rs, &as_, &bs);
    if !(sol.solved && finite(&sol.duals)) {
        return None;
    }
    Some(QpSolution {
        d: sol.d.iter().zip(&dscale).map(|(u, d)| u * d).collect(),
        duals: sol.duals.iter().zip(&w).map(|(z, wi)| z * wi * c).collect(),
        solved: true,
    })
}

fn solve_as_posed(h: &[Vec<f64>], r: &[f64], a: &[Vec<f64>], b: &[f64]) -> QpSolution {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// GRG's direction QP on the band |x − y| ≤ 1 at x ≈ 2e8 (its reduced
    /// Hessian after ten BFGS updates along (1, 1)): Clarabel stops with
    /// `InsufficientProgress` as posed. Solved in scaled variables, the
    /// step is the model's minimum along (1, 1), and the duals satisfy
    /// stationarity (to 1e-9 of the gradient: Clarabel's tolerance of
    /// 1e-12 relative, times the box's 2e8).
    #[test]
    fn a_badly_scaled_direction_qp_is_solved() {
        let h = vec![
            vec![0.5000000102900001, -0.4999999897600001],
            vec![-0.4999999897600001, 0.5000000102900001],
        ];
        let r = vec![-1.0, -1.0];
        let a = vec![
            vec![1.0, 0.0],
            vec![-1.0, 0.0],
            vec![0.0, 1.0],
            vec![0.0, -1.0],
            vec![1.0, -1.0],
            vec![-1.0, 1.0],
        ];
        let w = 195232724.7405658;
        let b = vec![w, w, w, w, 1.0, 1.0];
        assert!(
            !solve_as_posed(&h, &r, &a, &b).solved,
            "the case no longer fails as posed"
        );
        let q = solve_qp_rescued(&h, &r, &a, &b);
        assert!(q.solved);
        // Along (1, 1) the rows do not bind: the minimum is at t = 2/c,
        // c = (1, 1)H(1, 1)ᵀ = 4.1e-8, inside the box.
        let t = 2.0 / (h[0][0] + h[0][1] + h[1][0] + h[1][1]);
        assert!(t < w);
        assert!(
            (q.d[0] / t - 1.0).abs() < 1e-6 && (q.d[1] / t - 1.0).abs() < 1e-6,
            "{:?}",
            q.d
        );
        for j in 0..2 {
            let stat = (0..2).map(|k| h[j][k] * q.d[k]).sum::<f64>()
                + r[j]
                + a.iter()
                    .zip(&q.duals)
                    .map(|(row, z)| row[j] * z)
                    .sum::<f64>();
            assert!(stat.abs() < 1e-9 * w, "stationarity {j}: {stat:e}");
        }
        assert!(q.duals.iter().all(|z| *z >= -1e-9));
    }
}
