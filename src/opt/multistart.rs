//! Deterministic multistart: starting points from a Halton sequence in the
//! bounds (plus the user's start first), runs in parallel, best kept by
//! (status converged/feasible, f — the violation where none is feasible —,
//! index): the same for any thread count.

use super::{Minimizer, NlpProblem, OptResult, Status};
use rayon::prelude::*;

/// Bases of the Halton sequence, one per coordinate (cycled).
pub const PRIMES: [u64; 16] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53];

/// The i-th element of the van der Corput sequence in base b, in [0, 1).
pub fn halton(mut i: u64, b: u64) -> f64 {
    let (mut f, mut r) = (1.0, 0.0);
    while i > 0 {
        f /= b as f64;
        r += f * (i % b) as f64;
        i /= b;
    }
    r
}

/// `count` starting points: x0 first, then Halton points in the box (on
/// unbounded coordinates, x0 ± 1 × the Halton offset).
pub fn starting_points(x0: &[f64], lo: &[f64], hi: &[f64], count: usize) -> Vec<Vec<f64>> {
    let mut pts = vec![x0.to_vec()];
    for k in 1..count {
        pts.push(
            (0..x0.len())
                .map(|j| {
                    let u = halton(k as u64, PRIMES[j % PRIMES.len()]);
                    if lo[j].is_finite() && hi[j].is_finite() {
                        lo[j] + u * (hi[j] - lo[j])
                    } else {
                        x0[j] + 2.0 * u - 1.0
                    }
                })
                .collect(),
        );
    }
    pts
}

/// Violation up to which an unconverged result still counts as feasible
/// when ranking.
const FEASIBLE: f64 = 1e-6;

/// (class, key): 0 converged (or unbounded) and feasible within `tol`,
/// 1 feasible, 2 neither; the key is f in classes 0 and 1 and the
/// violation in class 2 — of results that are all infeasible the least
/// infeasible is the best, whatever its f (a lower f bought with a larger
/// violation is no better answer). An unbounded start outranks every
/// converged one by its f: the problem has no minimum, and the local one
/// another start found must not be reported as the best.
pub fn rank(r: &OptResult, tol: f64) -> (u8, f64) {
    let feasible = r.is_feasible(tol) && r.status != Status::EvaluationFailed;
    let ended = r.status.is_converged() || r.status == Status::Unbounded;
    let (class, key) = if ended && feasible {
        (0, r.f)
    } else if feasible {
        (1, r.f)
    } else {
        (2, r.max_violation)
    };
    (class, if key.is_finite() { key } else { f64::INFINITY })
}

/// The index of the best result by [`rank`], ties to the earliest — the
/// same whatever order the runs finished in.
pub fn best_index(results: &[OptResult], tol: f64) -> usize {
    (0..results.len())
        .min_by(|&a, &b| {
            let (ra, rb) = (rank(&results[a], tol), rank(&results[b], tol));
            ra.0.cmp(&rb.0).then(ra.1.total_cmp(&rb.1)).then(a.cmp(&b))
        })
        .unwrap_or(0)
}

/// Runs the solver from each start in parallel; returns all results and
/// the index of the best.
pub fn multistart<S: Minimizer + Sync, P: NlpProblem + ?Sized>(
    solver: &S,
    p: &P,
    starts: &[Vec<f64>],
) -> (Vec<OptResult>, usize) {
    let results: Vec<OptResult> = starts
        .par_iter()
        .map(|x0| solver.minimize_from(p, x0))
        .collect();
    let best = best_index(&results, FEASIBLE);
    (results, best)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ended(status: Status, f: f64) -> OptResult {
        let mut r = OptResult::failed(vec![0.0], 1, 0.0);
        (r.status, r.f, r.max_violation) = (status, f, 0.0);
        r
    }

    /// min x³ − 3x on the line: a local minimum at x = 1 (f = −2) from one
    /// start, f → −∞ from another: the unbounded run is the best.
    #[test]
    fn an_unbounded_start_outranks_a_local_minimum() {
        let runs = [
            ended(Status::Converged, -2.0),
            ended(Status::Unbounded, -3e12),
            ended(Status::Stalled, -5.0),
        ];
        assert_eq!(best_index(&runs, 1e-6), 1);
    }

    /// Of starts that all end infeasible, the least infeasible is kept,
    /// not the one of lowest f (found on an input-shaped case whose second
    /// start reached f 76× lower at 13× the violation).
    #[test]
    fn of_infeasible_ends_the_least_infeasible_is_best() {
        let mut a = ended(Status::Infeasible, 15.9);
        a.max_violation = 0.068;
        let mut b = ended(Status::Infeasible, 0.21);
        b.max_violation = 0.86;
        assert_eq!(best_index(&[b.clone(), a.clone()], 1e-6), 1);
        assert!(rank(&a, 1e-6) < rank(&b, 1e-6));
        // Feasible ones still rank by f, above every infeasible one.
        let c = ended(Status::Stalled, 20.0);
        assert_eq!(best_index(&[a, b, c], 1e-6), 2);
    }
}
