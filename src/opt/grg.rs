//! The GRG method (after Lasdon's GRG2 and CONOPT: slacks, a basis by
//! pivoting, reduced gradient, restoration by Newton on the basics).
//!
//! * Inequalities get slacks, gᵢ(x) + sᵢ − tᵢ = 0, and equalities elastic
//!   pairs, hⱼ(x) − pⱼ + qⱼ = 0; all of z = (x, s, t, p, q) are bounded.
//!   Phase 1 minimises Σt + Σp + Σq from any start (the elastic start is
//!   feasible by construction); phase 2 fixes t = p = q = 0 and minimises f.
//! * One basic variable per constraint row: a slack (or elastic) strictly
//!   inside its bounds where there is one, else an x chosen by Gaussian
//!   elimination with pivots weighted by distance to the bounds (tiny
//!   pivots rejected). The rest are nonbasic (at a bound) or superbasic.
//! * Reduced gradient r = ∇_N F − Nᵀu with Bᵀu = ∇_B F.
//! * Direction: the QP min ½dᵀ(ZᵀWZ)d + rᵀd over the nonbasic moves, subject
//!   to their bounds, a trust box, and the basic variables' bounds
//!   linearised through the tangent d_B = −B⁻¹N d (Clarabel); W is a
//!   damped-BFGS approximation of the Lagrangian's Hessian in x.
//! * Line search with the basics restored by simplified Newton on c(z) = 0;
//!   a step that drives a basic variable through a bound is cut to land on
//!   it, and the next basis makes that variable nonbasic (basis change).
//!   Failed evaluations shorten the step and never enter the Hessian.
//! * Stop on the KKT test (projected reduced gradient within tolerance at a
//!   feasible point); multipliers are reported.
//!
//! [`Grg::run`] drives a `Walk` (the state with its counted problem, bounds
//! and layout), one method per part of an iteration: `basis`,
//! `restore_start`, `reduce`, `direction`, the line search, then `accept`
//! or `after_failed_search`.

use super::eval::Counted;
use super::fd::estimate_noise;
use super::qp::solve_qp_rescued;
use super::scaled::{choose_scale, gradient_scale, is_unbounded, kkt_growth, Scaled};
use super::sqp::bfgs_update;
use super::{
    max_violation, Evaluation, GrgSettings, IterRecord, Jacobian, NlpProblem, Observer, OptResult,
    SettingsError, Status,
};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// The solver.
#[derive(Clone, Debug)]
pub struct Grg {
    settings: GrgSettings,
}

/// Index layout of z = [x | s | t | p | q].
#[derive(Clone, Copy, Debug)]
struct Layout {
    n: usize,
    mg: usize,
    mh: usize,
}

impl Layout {
    fn of<P: NlpProblem + ?Sized>(p: &P) -> Self {
        Layout {
            n: p.num_vars(),
            mg: p.num_ineq(),
            mh: p.num_eq(),
        }
    }
    fn nz(&self) -> usize {
        self.n + 2 * self.mg + 2 * self.mh
    }
    fn m(&self) -> usize {
        self.mg + self.mh
    }
    fn s(&self, i: usize) -> usize {
        self.n + i
    }
    fn t(&self, i: usize) -> usize {
        self.n + self.mg + i
    }
    fn p(&self, j: usize) -> usize {
        self.n + 2 * self.mg + j
    }
    fn q(&self, j: usize) -> usize {
        self.n + 2 * self.mg + self.mh + j
    }
    /// The row's own (slack or elastic) columns.
    fn own(&self, row: usize) -> [usize; 2] {
        if row < self.mg {
            [self.s(row), self.t(row)]
        } else {
            let j = row - self.mg;
            [self.p(j), self.q(j)]
        }
    }
    fn residual(&self, z: &[f64], e: &Evaluation) -> Vec<f64> {
        let mut c = Vec::with_capacity(self.m());
        for i in 0..self.mg {
            c.push(e.g[i] + z[self.s(i)] - z[self.t(i)]);
        }
        for j in 0..self.mh {
            c.push(e.h[j] - z[self.p(j)] + z[self.q(j)]);
        }
        c
    }
    fn elastic_sum(&self, z: &[f64]) -> f64 {
        z[self.n + self.mg..].iter().sum::<f64>()
    }
    fn objective(&self, z: &[f64], e: &Evaluation, phase: u8) -> f64 {
        if phase == 1 {
            self.elastic_sum(z)
        } else {
            e.f
        }
    }
    /// ∂c/∂z, dense m × nz.
    fn jacobian_z(&self, jac: &Jacobian) -> Vec<Vec<f64>> {
        let nz = self.nz();
        let mut rows = Vec::with_capacity(self.m());
        for i in 0..self.mg {
            let mut r = vec![0.0; nz];
            r[..self.n].copy_from_slice(&jac.dg[i]);
            r[self.s(i)] = 1.0;
            r[self.t(i)] = -1.0;
            rows.push(r);
        }
        for j in 0..self.mh {
            let mut r = vec![0.0; nz];
            r[..self.n].copy_from_slice(&jac.dh[j]);
            r[self.p(j)] = -1.0;
            r[self.q(j)] = 1.0;
            rows.push(r);
        }
        rows
    }
    /// ∇_z F.
    fn objective_gradient(&self, jac: &Jacobian, phase: u8) -> Vec<f64> {
        let mut g = vec![0.0; self.nz()];
        if phase == 1 {
            for v in &mut g[self.n + self.mg..] {
                *v = 1.0;
            }
        } else {
            g[..self.n].copy_from_slice(&jac.df);
        }
        g
    }
}

/// Phase 1 ends when the elastic variables sum below this (constraint
/// units); the residual this leaves is removed by the restoration that
/// opens phase 2, which enforces the feasibility tolerance.
const PHASE1_DONE: f64 = 1e-6;

/// Distance tolerance below which a variable counts as at its bound.
fn at_bound_tol(v: f64) -> f64 {
    1e-7 * v.abs().max(1.0)
}

fn at_lower(z: f64, lo: f64) -> bool {
    lo.is_finite() && z - lo <= at_bound_tol(lo)
}

fn at_upper(z: f64, hi: f64) -> bool {
    hi.is_finite() && hi - z <= at_bound_tol(hi)
}

/// Whether variable j of z is at its lower bound; slacks and elastics
/// (j ≥ n) use the activity tolerance, so a constraint within it of its
/// limit is treated as active (no zigzag on a noisy boundary).
fn at_lower_j(j: usize, n: usize, act: f64, z: f64, lo: f64) -> bool {
    if j < n {
        at_lower(z, lo)
    } else {
        // The activity tolerance alone: a floor here would override the
        // settings (a 1e-9 tolerance acting as 1e-7).
        lo.is_finite() && z - lo <= act
    }
}

/// One basic column per row (see the module doc).
fn select_basis(
    lay: &Layout,
    z: &[f64],
    lo: &[f64],
    hi: &[f64],
    jz: &[Vec<f64>],
    piv_tol: f64,
    act: f64,
) -> Vec<usize> {
    let m = lay.m();
    let free = |j: usize| {
        lo[j] < hi[j] && !at_lower_j(j, lay.n, act, z[j], lo[j]) && !at_upper(z[j], hi[j])
    };
    let mut basis = vec![usize::MAX; m];
    let mut pending = Vec::new();
    for (row, b) in basis.iter_mut().enumerate() {
        let own = lay.own(row);
        let best = own
            .iter()
            .copied()
            .filter(|&j| free(j))
            .max_by(|&a, &b| z[a].total_cmp(&z[b]));
        match best {
            Some(j) => *b = j,
            None => pending.push(row),
        }
    }
    // Gaussian elimination on the x-columns of the pending rows.
    let n = lay.n;
    let weight = |j: usize| {
        if !free(j) {
            return 0.0;
        }
        let d = (z[j] - lo[j]).min(hi[j] - z[j]);
        d.clamp(1e-6, 1.0)
    };
    let mut mrows: Vec<Vec<f64>> = pending.iter().map(|&r| jz[r][..n].to_vec()).collect();
    let mut used = vec![false; n];
    for k in 0..pending.len() {
        let row = pending[k];
        let rowmax = mrows[k].iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let original = jz[row][..n].iter().fold(0.0f64, |a, v| a.max(v.abs()));
        // A row that elimination empties to the differences' error (√ε ~
        // 1e-8 of the row, with a margin of 100) is a linear combination of
        // the rows before it: no x column is its pivot (below).
        let dependent = rowmax <= 1e-6 * original;
        let mut best: Option<(usize, f64)> = None;
        for c in 0..n {
            if used[c] {
                continue;
            }
            let score = mrows[k][c].abs() * weight(c);
            if score > 0.0 && best.is_none_or(|(_, s)| score > s) {
                best = Some((c, score));
            }
        }
        let pick = best.filter(|&(c, _)| {
            !dependent
                && mrows[k][c].abs() > piv_tol * rowmax.max(1e-300)
                && mrows[k][c].abs() > 1e-14
        });
        // Eliminates column c of row k from the rows after it (whichever
        // way c was chosen: a later row that depends on this one must be
        // found empty, or its own x column makes the basis singular).
        let eliminate = |mrows: &mut Vec<Vec<f64>>, c: usize| {
            let pivot_row = mrows[k].clone();
            if pivot_row[c] == 0.0 {
                return;
            }
            for other in mrows.iter_mut().skip(k + 1) {
                let f = other[c] / pivot_row[c];
                if f != 0.0 {
                    for (o, p) in other.iter_mut().zip(&pivot_row) {
                        *o -= f * p;
                    }
                }
            }
        };
        match pick {
            Some((c, _)) => {
                basis[row] = c;
                used[c] = true;
                eliminate(&mut mrows, c);
            }
            None => {
                // Degenerate row: keep a slack basic at its bound (an
                // inequality), or the elastic of a row that elimination
                // emptied (a linear combination of the rows before it: its
                // multiplier is 0, and an x column taken for it would make
                // the basis singular — x0 + x1 = 2 written twice then
                // `converged` at f = 10 against f* = 2); else the best x
                // column regardless of weight.
                let own = lay.own(row)[0];
                basis[row] = if lo[own] < hi[own] || dependent {
                    own
                } else {
                    (0..n)
                        .filter(|&c| !used[c] && lo[c] < hi[c])
                        .max_by(|&a, &b| mrows[k][a].abs().total_cmp(&mrows[k][b].abs()))
                        .unwrap_or(own)
                };
                if basis[row] < n {
                    let c = basis[row];
                    used[c] = true;
                    // (Only on a pivot of some size: a tiny one would
                    // scale the rows after it by its inverse.)
                    if mrows[k][c].abs() > (piv_tol * rowmax).max(1e-14) {
                        eliminate(&mut mrows, c);
                    }
                }
            }
        }
    }
    basis
}

/// Clamps the basic variables of a restored point into their bounds (an
/// overshoot within round-off, or the line search's clip); where that moves an x, the
/// point is evaluated again: the evaluation must be of the x it is stored
/// with, or the next differences, with steps of ~1e-7·|x|, difference two
/// points (HS118 with its objective ×1e-6 had ∂f/∂x off by 40 % after a
/// clip of 1e-8 and reported multipliers that missed stationarity).
fn clamp_basics<P: NlpProblem + ?Sized>(
    ctx: &Counted<'_, P>,
    lay: &Layout,
    z: &mut [f64],
    basis: &[usize],
    lo: &[f64],
    hi: &[f64],
    e: Evaluation,
) -> Result<Evaluation, super::EvalError> {
    let mut moved = false;
    for &j in basis {
        let c = z[j].clamp(lo[j], hi[j]);
        moved |= j < lay.n && c != z[j];
        z[j] = c;
    }
    if moved {
        ctx.eval_trial(&z[..lay.n])
    } else {
        Ok(e)
    }
}

/// After a fresh evaluation, puts the (noise-sized) change of each row's
/// residual into its slack or elastic where that one is free, so that only
/// active rows keep a residual.
fn absorb_residual(lay: &Layout, z: &mut [f64], e: &Evaluation, lo: &[f64], hi: &[f64]) {
    let c = lay.residual(z, e);
    for (row, cr) in c.iter().enumerate() {
        let [a, _] = lay.own(row);
        // c = g + s − t (or h − p + q): the first own column enters with
        // sign +1 for g rows and −1 for h rows.
        let sign = if row < lay.mg { 1.0 } else { -1.0 };
        let new = z[a] - sign * cr;
        if lo[a] < hi[a] && z[a] > lo[a] && new > lo[a] && new < hi[a] {
            z[a] = new;
        }
    }
}

/// The optimiser's whole state between iterations (what a checkpoint
/// holds). Bounds are not stored: they follow from the problem and phase.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GrgState {
    pub z: Vec<f64>,
    pub e: Evaluation,
    pub jac: Jacobian,
    pub w: DMatrix<f64>,
    pub w_fresh: bool,
    pub trust: f64,
    pub phase: u8,
    pub iteration: usize,
    pub phase1_iterations: usize,
    pub last_u: Vec<f64>,
    pub last_r: Vec<(usize, f64)>,
    pub kkt: f64,
    pub central: bool,
    pub noise: f64,
    /// The objective scale s (the solver minimises f/s).
    pub scale: f64,
    /// Whether s is the start's guess: phase 2's KKT test is then relative
    /// to max(s, |f|) (as the SQP's, see `SqpState::guessed_scale`).
    // Left out when false (every design run's), so a checkpoint written
    // before the field existed reads back to the same bytes (its checksum).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub guessed_scale: bool,
    pub evaluations: usize,
    pub seconds: f64,
    pub history: Vec<IterRecord>,
}

struct Trial {
    z: Vec<f64>,
    e: Evaluation,
    alpha: f64,
}

impl Grg {
    /// A solver with validated settings.
    pub fn new(settings: GrgSettings) -> Result<Self, SettingsError> {
        Ok(Grg {
            settings: settings.validated()?,
        })
    }

    pub fn settings(&self) -> &GrgSettings {
        &self.settings
    }

    /// Minimises from x0 (projected into the bounds).
    pub fn minimize<P: NlpProblem + ?Sized>(
        &self,
        p: &P,
        x0: &[f64],
        observers: &mut [&mut dyn Observer],
    ) -> OptResult {
        match self.start(p, x0) {
            Ok(state) => self.run(p, state, observers, &mut |_| true),
            Err(r) => *r,
        }
    }

    /// The state before the first iteration: the start evaluated, slacks and
    /// elastics set, noise estimated, derivatives taken.
    pub fn start<P: NlpProblem + ?Sized>(
        &self,
        p: &P,
        x0: &[f64],
    ) -> Result<GrgState, Box<OptResult>> {
        let start = Instant::now();
        let set = &self.settings;
        let lay = Layout::of(p);
        let (lx, hx) = p.bounds();
        let x0 = super::project(x0, &lx, &hx);
        let mut ctx = Counted::new(p, 0, p.noise().unwrap_or(1e-15), &set.fd, set.fd.central);
        // Phase 1 does not use f: a start with a non-finite objective but
        // finite constraints is a valid phase-1 start.
        ctx.need_f = false;
        let fail = |x: Vec<f64>, evals: usize| {
            Box::new(OptResult::failed(x, evals, start.elapsed().as_secs_f64()))
        };
        let Ok(mut e) = ctx.eval(&x0) else {
            return Err(fail(x0, ctx.evaluations()));
        };
        if p.noise().is_none() && p.jacobian(&x0).is_none() {
            ctx.noise = estimate_noise(p, &x0, &e, &ctx.count);
        }
        let nz = lay.nz();
        let mut z = vec![0.0; nz];
        z[..lay.n].copy_from_slice(&x0);
        for i in 0..lay.mg {
            z[lay.s(i)] = (-e.g[i]).max(0.0);
            z[lay.t(i)] = e.g[i].max(0.0);
        }
        for j in 0..lay.mh {
            z[lay.p(j)] = e.h[j].max(0.0);
            z[lay.q(j)] = (-e.h[j]).max(0.0);
        }
        let phase = if max_violation(&e) <= set.feasibility_tolerance {
            for v in &mut z[lay.n + lay.mg..] {
                *v = 0.0;
            }
            2
        } else {
            1
        };
        if phase == 2 && !e.f.is_finite() {
            return Err(fail(x0, ctx.evaluations()));
        }
        ctx.base = p.derivative_context(&x0);
        let Ok(mut jac) = ctx.derivatives(&x0, &e) else {
            return Err(fail(x0, ctx.evaluations()));
        };
        let check = match p.objective_scale() {
            None => ctx.start_differences(&x0, &e, &jac.df),
            Some(_) => None,
        };
        let g = gradient_scale(e.f, &jac.df, check.as_ref());
        let (scale, guessed_scale) = choose_scale(p.objective_scale(), e.f, g);
        e.f /= scale;
        for v in &mut jac.df {
            *v /= scale;
        }
        Ok(GrgState {
            z,
            e,
            jac,
            w: DMatrix::identity(lay.n, lay.n),
            w_fresh: true,
            trust: set.initial_trust,
            phase,
            iteration: 0,
            phase1_iterations: 0,
            last_u: vec![0.0; lay.m()],
            last_r: Vec::new(),
            kkt: f64::MAX,
            central: ctx.central,
            noise: ctx.noise,
            scale,
            guessed_scale,
            evaluations: ctx.evaluations(),
            seconds: start.elapsed().as_secs_f64(),
            history: Vec::new(),
        })
    }

    /// Iterates from `state` until a stop; `checkpoint` sees the state
    /// before every iteration after the first and may interrupt the run by
    /// returning false (status [`Status::Interrupted`]). Running on from a
    /// saved state gives bit for bit the run that was not interrupted.
    pub fn run<P: NlpProblem + ?Sized>(
        &self,
        p: &P,
        state: GrgState,
        observers: &mut [&mut dyn Observer],
        checkpoint: &mut dyn FnMut(&GrgState) -> bool,
    ) -> OptResult {
        let clock = Instant::now();
        let sp = Scaled {
            inner: p,
            scale: state.scale,
        };
        let seconds_before = state.seconds;
        let mut w = Walk::new(self, &sp, state);
        let first = w.s.iteration;
        let mut status = Status::MaxIterations;
        // A start restored to feasibility repeats its iteration, without a
        // checkpoint in between and without restoring again.
        let mut restored = false;
        while w.s.iteration < self.settings.max_iterations {
            if w.s.iteration > first && !restored {
                w.sync(seconds_before + clock.elapsed().as_secs_f64());
                if !checkpoint(&w.s) {
                    status = Status::Interrupted;
                    break;
                }
            }
            w.s.iteration += 1;
            if w.s.phase == 1 {
                w.s.phase1_iterations += 1;
            }
            match w.iterate(&mut restored, observers) {
                Next::Go => {}
                Next::Again => {
                    w.s.iteration -= 1;
                    if w.s.phase == 1 {
                        w.s.phase1_iterations -= 1;
                    }
                }
                Next::Stop(st) => {
                    status = st;
                    break;
                }
            }
        }
        w.sync(seconds_before + clock.elapsed().as_secs_f64());
        w.finish(status)
    }
}

/// What an iteration leads to.
enum Next {
    /// The next iteration.
    Go,
    /// The start was restored to feasibility: the same iteration again.
    Again,
    Stop(Status),
}

/// The basis at z: one basic column per row, B and its LU.
struct Basis {
    basis: Vec<usize>,
    bmat: DMatrix<f64>,
    lu: nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
    /// The constraints' Jacobian in z.
    jz: Vec<Vec<f64>>,
}

/// The reduced problem at z: the free nonbasic columns, how the basics
/// move with them (d_B = D d), the multipliers u and the reduced gradient.
struct Reduced {
    nonbasic: Vec<usize>,
    dmat: DMatrix<f64>,
    u: DVector<f64>,
    r: Vec<f64>,
}

/// A run in progress: the state with its counted problem, bounds and
/// layout; an iteration is basis → (restoration) → reduced gradient → KKT
/// test → direction QP → line search → accept.
struct Walk<'s, 'p, P: NlpProblem + ?Sized> {
    solver: &'s Grg,
    lay: Layout,
    ctx: Counted<'p, Scaled<'p, P>>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    s: GrgState,
    /// Elastics within the activity tolerance count as at zero in the KKT
    /// test, so phase 1 must also end there (else a feasible-to-tolerance
    /// point would be called infeasible).
    phase1_done: f64,
}

impl<'s, 'p, P: NlpProblem + ?Sized> Walk<'s, 'p, P> {
    fn new(solver: &'s Grg, sp: &'p Scaled<'p, P>, s: GrgState) -> Self {
        let set = &solver.settings;
        let lay = Layout::of(sp.inner);
        let (lx, hx) = sp.inner.bounds();
        let nz = lay.nz();
        let mut ctx = Counted::new(sp, s.evaluations, s.noise, &set.fd, s.central);
        ctx.base = sp.derivative_context(&s.z[..lay.n]);
        ctx.need_f = s.phase == 2;
        let mut lo = vec![0.0; nz];
        let mut hi = vec![f64::INFINITY; nz];
        lo[..lay.n].copy_from_slice(&lx);
        hi[..lay.n].copy_from_slice(&hx);
        let mut w = Walk {
            solver,
            lay,
            ctx,
            lo,
            hi,
            s,
            phase1_done: PHASE1_DONE.max(set.activity_tolerance * lay.m().max(1) as f64),
        };
        if w.s.phase == 2 {
            w.fix_elastics();
        }
        w
    }

    /// Phase 2: the elastic variables fixed at zero.
    fn fix_elastics(&mut self) {
        let from = self.lay.n + self.lay.mg;
        self.s.z[from..].iter_mut().for_each(|v| *v = 0.0);
        self.hi[from..].iter_mut().for_each(|v| *v = 0.0);
    }

    /// Into phase 2, with a fresh W.
    fn enter_phase2(&mut self) {
        self.s.phase = 2;
        self.ctx.need_f = true;
        self.fix_elastics();
        self.s.w = DMatrix::identity(self.lay.n, self.lay.n);
        self.s.w_fresh = true;
    }

    /// The counters the state holds for a checkpoint or the result.
    fn sync(&mut self, seconds: f64) {
        self.s.central = self.ctx.central;
        self.s.noise = self.ctx.noise;
        self.s.evaluations = self.ctx.evaluations();
        self.s.seconds = seconds;
    }

    /// Records the iteration (step length, line-search α) for history and
    /// observers, as phase `phase`.
    fn record(&mut self, observers: &mut [&mut dyn Observer], phase: u8, step: f64, alpha: f64) {
        let s = &self.s;
        let rec = IterRecord {
            iteration: s.iteration,
            phase,
            f: s.e.f * s.scale,
            infeasibility: self.lay.elastic_sum(&s.z),
            max_violation: max_violation(&s.e),
            kkt: s.kkt,
            step,
            line_search_alpha: alpha,
            evaluations: self.ctx.evaluations(),
        };
        for o in observers.iter_mut() {
            o.observe(&rec);
        }
        self.s.history.push(rec);
    }

    /// Records in the current phase and stops with `status`.
    fn stop(&mut self, observers: &mut [&mut dyn Observer], status: Status) -> Next {
        self.record(observers, self.s.phase, 0.0, 0.0);
        Next::Stop(status)
    }

    /// Stalled in phase 2, infeasible in phase 1.
    fn no_progress(&self) -> Status {
        if self.s.phase == 2 {
            Status::Stalled
        } else {
            Status::Infeasible
        }
    }

    fn iterate(&mut self, restored: &mut bool, observers: &mut [&mut dyn Observer]) -> Next {
        let fval = self.lay.objective(&self.s.z, &self.s.e, self.s.phase);
        let b = self.basis();
        // Restore feasibility first where the last step (a clipped
        // overshoot, a phase switch) left a residual.
        if !*restored {
            match self.restore_start(&b) {
                Some(Ok(())) => {
                    *restored = true;
                    return Next::Again;
                }
                Some(Err(st)) => return Next::Stop(st),
                None => {}
            }
        }
        *restored = false;
        let tol = self.solver.settings.feasibility_tolerance;
        let n = self.lay.n;
        let (x, lo, hi) = (&self.s.z[..n], &self.lo[..n], &self.hi[..n]);
        if self.s.phase == 2 && is_unbounded(self.s.e.f, max_violation(&self.s.e), tol, x, lo, hi) {
            return self.stop(observers, Status::Unbounded);
        }
        if self.s.phase == 2 && !self.s.e.f.is_finite() {
            // Phase 1, which does not use f, ended feasible where f is not
            // finite (its differences of f are 0 there): no KKT test can
            // pass, and none is reported.
            self.s.kkt = f64::NAN;
            return self.stop(observers, Status::Stalled);
        }
        let red = match self.reduce(&b) {
            Ok(red) => red,
            Err(st) => return Next::Stop(st),
        };
        // Phase 1 does not use f.
        let grown = kkt_growth(self.s.guessed_scale && self.s.phase == 2, self.s.e.f);
        if self.s.kkt <= self.solver.settings.kkt_tolerance * grown {
            if self.s.phase == 2 {
                // Converged means feasible too: a restoration that gave up
                // (a row whose gradient vanishes at the solution, as
                // (x² + y² − 1)² = 0's does) leaves a residual the KKT
                // test does not see; `finish` names the stall infeasible.
                if max_violation(&self.s.e) > tol {
                    return self.stop(observers, Status::Stalled);
                }
                match self.differences_too_coarse(grown) {
                    Some(true) => return Next::Again,
                    Some(false) => {}
                    // No central Jacobian at the point: the test rests on
                    // the forward one just judged too coarse.
                    None => return self.stop(observers, Status::Stalled),
                }
                return self.stop(observers, Status::Converged);
            }
            if self.lay.elastic_sum(&self.s.z) <= self.phase1_done {
                self.enter_phase2();
                self.record(observers, 1, 0.0, 0.0);
                return Next::Go;
            }
            return self.stop(observers, Status::Infeasible);
        }
        let (d, slope) = self.direction(&b, &red);
        if !(slope < 0.0) {
            return self.stop(observers, self.no_progress());
        }
        let s = &self.s;
        let trial = self.solver.line_search(
            &self.ctx,
            &self.lay,
            &s.z,
            &s.e,
            fval,
            s.phase,
            &b.basis,
            &red.nonbasic,
            &d,
            &red.dmat,
            &b.lu,
            &self.lo,
            &self.hi,
            slope,
        );
        match trial {
            Some(trial) => self.accept(trial, &d, &red, observers),
            None => self.after_failed_search(observers),
        }
    }

    /// One basic column per row at z (see the module doc), B and its LU.
    fn basis(&self) -> Basis {
        let set = &self.solver.settings;
        let jz = self.lay.jacobian_z(&self.s.jac);
        let basis = select_basis(
            &self.lay,
            &self.s.z,
            &self.lo,
            &self.hi,
            &jz,
            set.pivot_tolerance,
            set.activity_tolerance,
        );
        let m = self.lay.m();
        let bmat = DMatrix::from_fn(m, m, |i, k| jz[i][basis[k]]);
        let lu = bmat.clone().lu();
        Basis {
            basis,
            bmat,
            lu,
            jz,
        }
    }

    /// Where the rows' residual exceeds the feasibility tolerance, Newton on
    /// the basics: `Some(Ok)` restored (within the basics' bounds, up to
    /// round-off) and evaluated afresh, `Some(Err)` a failed evaluation,
    /// `None` nothing to restore or no restoration found.
    fn restore_start(&mut self, b: &Basis) -> Option<Result<(), Status>> {
        let (lay, lo, hi) = (&self.lay, &self.lo, &self.hi);
        let c0 = lay.residual(&self.s.z, &self.s.e);
        let tol = self.solver.settings.feasibility_tolerance;
        if !c0.iter().any(|v| v.abs() > tol) || lay.m() == 0 {
            return None;
        }
        let mut zt = self.s.z.clone();
        let ev = self
            .solver
            .restore(&self.ctx, lay, &mut zt, &b.basis, &b.lu)?;
        let inside = b.basis.iter().all(|&j| {
            zt[j] >= lo[j] - 1e-7 * lo[j].abs().max(1.0)
                && zt[j] <= hi[j] + 1e-7 * hi[j].abs().max(1.0)
        });
        if !inside {
            return None;
        }
        let ev = clamp_basics(&self.ctx, lay, &mut zt, &b.basis, lo, hi, ev).ok()?;
        self.s.z = zt;
        let Ok(e) = self.ctx.rebase(&self.s.z[..lay.n], ev) else {
            return Some(Err(Status::Stalled));
        };
        self.s.e = e;
        absorb_residual(lay, &mut self.s.z, &self.s.e, lo, hi);
        match self.ctx.derivatives(&self.s.z[..lay.n], &self.s.e) {
            Ok(j) => self.s.jac = j,
            Err(_) => return Some(Err(Status::Stalled)),
        }
        Some(Ok(()))
    }

    /// The free nonbasic columns, the tangent map D = −B⁻¹N, the
    /// multipliers (Bᵀu = ∇_B F), the reduced gradient r = ∇_N F − Nᵀu and
    /// the KKT residual (the projected reduced gradient, into the state).
    fn reduce(&mut self, b: &Basis) -> Result<Reduced, Status> {
        let (lay, lo, hi, z) = (&self.lay, &self.lo, &self.hi, &self.s.z);
        let (m, nz) = (lay.m(), lay.nz());
        let mut is_basic = vec![false; nz];
        for &j in &b.basis {
            is_basic[j] = true;
        }
        let nonbasic: Vec<usize> = (0..nz).filter(|&j| !is_basic[j] && lo[j] < hi[j]).collect();
        let nn = nonbasic.len();
        let nmat = DMatrix::from_fn(m, nn, |i, k| b.jz[i][nonbasic[k]]);
        let dmat = if m > 0 {
            -b.lu.solve(&nmat).ok_or(Status::Stalled)?
        } else {
            DMatrix::zeros(0, nn)
        };
        let gz = lay.objective_gradient(&self.s.jac, self.s.phase);
        let gb = DVector::from_fn(m, |k, _| gz[b.basis[k]]);
        let u = if m > 0 {
            b.bmat
                .transpose()
                .lu()
                .solve(&gb)
                .unwrap_or_else(|| DVector::zeros(m))
        } else {
            DVector::zeros(0)
        };
        let r: Vec<f64> = nonbasic
            .iter()
            .map(|&j| gz[j] - (0..m).map(|i| b.jz[i][j] * u[i]).sum::<f64>())
            .collect();
        // Absolute in the scaled problem's units (f/s, s fixed at the
        // start): the same test whatever the units of f.
        let act = self.solver.settings.activity_tolerance;
        self.s.kkt = nonbasic
            .iter()
            .zip(&r)
            .map(|(&j, &rj)| {
                if at_lower_j(j, lay.n, act, z[j], lo[j]) {
                    (-rj).max(0.0)
                } else if at_upper(z[j], hi[j]) {
                    rj.max(0.0)
                } else {
                    rj.abs()
                }
            })
            .fold(0.0, f64::max);
        self.s.last_u = u.iter().copied().collect();
        self.s.last_r = nonbasic.iter().copied().zip(r.iter().copied()).collect();
        Ok(Reduced {
            nonbasic,
            dmat,
            u,
            r,
        })
    }

    /// The direction QP over the nonbasic moves (module doc), or projected
    /// steepest descent where it fails; with its slope rᵀd.
    fn direction(&self, b: &Basis, red: &Reduced) -> (Vec<f64>, f64) {
        let set = &self.solver.settings;
        let (lay, lo, hi, z) = (&self.lay, &self.lo, &self.hi, &self.s.z);
        let (nonbasic, dmat, r) = (&red.nonbasic, &red.dmat, &red.r);
        let (nn, trust) = (nonbasic.len(), self.s.trust);
        // Z_x: how x moves per unit nonbasic move.
        let mut zx = DMatrix::<f64>::zeros(lay.n, nn);
        for (k, &j) in nonbasic.iter().enumerate() {
            if j < lay.n {
                zx[(j, k)] = 1.0;
            }
        }
        for (row, &bj) in b.basis.iter().enumerate() {
            if bj < lay.n {
                for k in 0..nn {
                    zx[(bj, k)] += dmat[(row, k)];
                }
            }
        }
        // A fresh W = I is scaled so that the unconstrained step −r/σ
        // has the trust region's length.
        let sigma = if self.s.w_fresh {
            let rmax = r.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            (rmax / trust).max(1e-12)
        } else {
            1.0
        };
        let hred = zx.transpose() * &self.s.w * &zx * sigma;
        let mut hq: Vec<Vec<f64>> = (0..nn)
            .map(|i| (0..nn).map(|k| hred[(i, k)]).collect())
            .collect();
        let reg = 1e-10 * (0..nn).map(|i| hq[i][i].abs()).fold(1e-12, f64::max);
        for (i, row) in hq.iter_mut().enumerate() {
            row[i] += reg;
        }
        // Constraint rows A d ≤ b.
        let mut arows: Vec<Vec<f64>> = Vec::new();
        let mut bvec: Vec<f64> = Vec::new();
        let mut push = |row: Vec<f64>, b: f64| {
            if b.is_finite() {
                arows.push(row);
                bvec.push(b.max(0.0));
            }
        };
        for (k, &j) in nonbasic.iter().enumerate() {
            let box_size = if j < lay.n {
                trust * z[j].abs().max(1.0)
            } else {
                let row = if j < lay.n + lay.mg { j - lay.n } else { 0 };
                let rs = if row < lay.mg {
                    b.jz[row][..lay.n].iter().map(|v| v.abs()).sum::<f64>()
                } else {
                    1.0
                };
                trust * rs.max(1.0) * z[j].abs().max(1.0)
            };
            // A slack or elastic at a bound whose reduced gradient does
            // not point off it (beyond the KKT tolerance) stays there:
            // left free, the QP (indifferent to it) lifted it off zero
            // by round-off, the next basis made it basic and the step
            // after was cut where it came back to zero — a zigzag of
            // ever shorter steps along curved active constraints
            // (HS034: 200 iterations at 1e-3). An x at its bound stays
            // free: where its reduced gradient is 0 at a degenerate
            // point (HS033's x₂ = 0), leaving it to the QP is what lets
            // the run leave a saddle.
            let held_low = j >= lay.n
                && at_lower_j(j, lay.n, set.activity_tolerance, z[j], lo[j])
                && -r[k] <= set.kkt_tolerance;
            let held_high = j >= lay.n && at_upper(z[j], hi[j]) && r[k] <= set.kkt_tolerance;
            let up = if held_low {
                0.0
            } else {
                (hi[j] - z[j]).min(box_size)
            };
            let down = if held_high {
                0.0
            } else {
                (z[j] - lo[j]).min(box_size)
            };
            let mut e1 = vec![0.0; nn];
            e1[k] = 1.0;
            push(e1.clone(), up);
            let neg: Vec<f64> = e1.iter().map(|v| -v).collect();
            push(neg, down);
        }
        for (row, &bj) in b.basis.iter().enumerate() {
            let drow: Vec<f64> = (0..nn).map(|k| dmat[(row, k)]).collect();
            if hi[bj].is_finite() {
                push(drow.clone(), hi[bj] - z[bj]);
            }
            if lo[bj].is_finite() {
                push(drow.iter().map(|v| -v).collect(), z[bj] - lo[bj]);
            }
        }
        let qp = solve_qp_rescued(&hq, r, &arows, &bvec);
        let mut d = qp.d;
        let mut slope: f64 = r.iter().zip(&d).map(|(a, b)| a * b).sum();
        if !qp.solved || !(slope < 0.0) {
            // Projected steepest descent inside the box.
            d = nonbasic
                .iter()
                .zip(r)
                .map(|(&j, &rj)| {
                    let step = -rj;
                    let cap = trust * z[j].abs().max(1.0);
                    step.clamp((lo[j] - z[j]).max(-cap), (hi[j] - z[j]).min(cap))
                })
                .collect();
            slope = r.iter().zip(&d).map(|(a, b)| a * b).sum();
        }
        (d, slope)
    }

    /// Whether the KKT test that just passed rests on forward differences
    /// too coarse for it (as SQP's test of the same name): a forward
    /// difference of step hⱼ errs in ∂L/∂xⱼ by about ½hⱼ|∂²L/∂xⱼ²|, W
    /// being the estimate of ∇²L. If so they become central, the Jacobian
    /// is made again and the test must pass again. Osborne's first
    /// problem (MGH17) was `converged` at f 41 % above f*: on x₄ = 0.0116
    /// that error (0.034) cancelled ∂f/∂x₄ = −0.037. `None`: the central
    /// Jacobian could not be made. The iteration made again is
    /// checkpointed again under its number (resumable: the state holds
    /// `central` and the new Jacobian); the switch happens once.
    fn differences_too_coarse(&mut self, grown: f64) -> Option<bool> {
        let n = self.lay.n;
        let x = &self.s.z[..n];
        let Some(h) = self.ctx.forward_step(x) else {
            return Some(false);
        };
        let error = (0..n)
            .map(|j| 0.5 * h * x[j].abs().max(1.0) * self.s.w[(j, j)].abs())
            .fold(0.0, f64::max);
        let tol = self.solver.settings.kkt_tolerance * grown;
        if self.s.w_fresh || !(error > tol) || !self.ctx.go_central(x) {
            return Some(false);
        }
        self.s.jac = self.ctx.derivatives(&self.s.z[..n], &self.s.e).ok()?;
        Some(true)
    }

    /// No acceptable step: forward differences become central (the likely
    /// culprit near a solution: their error is O(√ε·|f″|)), then W is
    /// reset with half the trust region; after that the run stops.
    fn after_failed_search(&mut self, observers: &mut [&mut dyn Observer]) -> Next {
        let n = self.lay.n;
        if !self.ctx.central && self.ctx.p.jacobian(&self.s.z[..n]).is_none() {
            self.ctx.central = true;
            match self.ctx.derivatives(&self.s.z[..n], &self.s.e) {
                Ok(j) => self.s.jac = j,
                Err(_) => return Next::Stop(Status::Stalled),
            }
            self.record(observers, self.s.phase, 0.0, 0.0);
            return Next::Go;
        }
        if !self.s.w_fresh {
            self.s.w = DMatrix::identity(n, n);
            self.s.w_fresh = true;
            self.s.trust *= 0.5;
            self.record(observers, self.s.phase, 0.0, 0.0);
            return Next::Go;
        }
        self.stop(observers, self.no_progress())
    }

    /// Moves to the line search's point: its own evaluation and
    /// derivatives, the BFGS update of W, the trust region, the phase.
    fn accept(
        &mut self,
        mut trial: Trial,
        d: &[f64],
        red: &Reduced,
        observers: &mut [&mut dyn Observer],
    ) -> Next {
        let (lay, phase) = (self.lay, self.s.phase);
        let n = lay.n;
        let step: f64 = (0..n)
            .map(|i| (trial.z[i] - self.s.z[i]).abs())
            .fold(0.0, f64::max);
        let fresh = self.ctx.rebase(&trial.z[..n], trial.e.clone());
        let jac_new = match fresh.and_then(|ev| {
            trial.e = ev;
            absorb_residual(&lay, &mut trial.z, &trial.e, &self.lo, &self.hi);
            self.ctx.derivatives(&trial.z[..n], &trial.e)
        }) {
            Ok(j) => j,
            Err(_) => {
                self.s.z = trial.z;
                self.s.e = trial.e;
                self.record(observers, phase, step, trial.alpha);
                return Next::Stop(Status::Stalled);
            }
        };
        // BFGS on the Lagrangian gradient ∇_x F − J_xᵀu (same u at both ends).
        let (m, u) = (lay.m(), &red.u);
        let grad_l = |j: &Jacobian| {
            let gz = lay.objective_gradient(j, phase);
            let jz = lay.jacobian_z(j);
            DVector::from_fn(n, |i, _| {
                gz[i] - (0..m).map(|k| jz[k][i] * u[k]).sum::<f64>()
            })
        };
        let sx = DVector::from_fn(n, |i, _| trial.z[i] - self.s.z[i]);
        let yx = grad_l(&jac_new) - grad_l(&self.s.jac);
        if self.s.w_fresh {
            // Shanno–Phua scaling of the first approximation.
            let sy = sx.dot(&yx);
            let yy = yx.dot(&yx);
            if sy > 0.0 && yy > 0.0 {
                self.s.w = DMatrix::identity(n, n) * (yy / sy);
            }
        }
        bfgs_update(&mut self.s.w, &sx, &yx);
        self.s.w_fresh = false;
        let z = &self.s.z;
        let dmax = d
            .iter()
            .zip(&red.nonbasic)
            .map(|(v, &j)| v.abs() / z[j].abs().max(1.0))
            .fold(0.0, f64::max);
        let trust = self.s.trust;
        if trial.alpha >= 1.0 && dmax >= 0.9 * trust {
            self.s.trust = (2.0 * trust).min(1e3);
        } else if trial.alpha < 1.0 {
            // Next time ask the QP for a step about the size accepted.
            self.s.trust = (trial.alpha * dmax).clamp(0.1 * trust, trust).max(1e-8);
        }
        self.s.z = trial.z;
        self.s.e = trial.e;
        self.s.jac = jac_new;
        self.record(observers, phase, step, trial.alpha);
        if phase == 1 && lay.elastic_sum(&self.s.z) <= self.phase1_done {
            self.enter_phase2();
        }
        Next::Go
    }

    /// The result: x, multipliers in the problem's units, and a stall at
    /// an infeasible point named so.
    fn finish(self, status: Status) -> OptResult {
        let Walk {
            solver,
            lay,
            lo,
            hi,
            s,
            ..
        } = self;
        let x = s.z[..lay.n].to_vec();
        let mut bound_mult = vec![0.0; lay.n];
        for &(j, rj) in &s.last_r {
            if j < lay.n && (at_lower(s.z[j], lo[j]) || at_upper(s.z[j], hi[j])) {
                bound_mult[j] = rj;
            }
        }
        let violation = max_violation(&s.e);
        let tol = solver.settings.feasibility_tolerance;
        let status = match status {
            // Stalled means a feasible point; say so when it is not.
            Status::Stalled if violation > tol => Status::StalledInfeasible,
            // Phase 1 without progress at a point within the tolerance
            // (its elastic sum above its own target) is no infeasibility.
            Status::Infeasible if violation <= tol => Status::Stalled,
            other => other,
        };
        let scale = s.scale;
        // An inactive row's multiplier is zero, but Bᵀu = ∇F solved in
        // floating point leaves it at ±1e-16 of the others: a round-off
        // negative is set to 0 (an inequality's multiplier is never
        // negative; `OptResult::check_claims` refused colville1's −7.6e-16).
        // So is one within the KKT tolerance (scaled units): an active row
        // whose true multiplier is 0 (the unconstrained minimum on it, a
        // degenerate vertex) carries the differences' noise, −6.7e-9 on
        // xyz ≥ 6 at (1, 2, 3), which the test cannot tell from 0.
        let size = s.last_u.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let grown = kkt_growth(s.guessed_scale && s.phase == 2, s.e.f);
        let round_off = (1e-12 * size.max(1.0)).max(solver.settings.kkt_tolerance * grown);
        let lambda_g = s.last_u[..lay.mg]
            .iter()
            .map(|v| {
                if *v > 0.0 && *v <= round_off {
                    0.0
                } else {
                    -v * scale
                }
            })
            .collect();
        OptResult {
            status,
            f: s.e.f * scale,
            lambda_g,
            lambda_h: s.last_u[lay.mg..].iter().map(|v| -v * scale).collect(),
            bound_multipliers: bound_mult.iter().map(|v| v * scale).collect(),
            kkt_residual: s.kkt,
            max_violation: violation,
            g: s.e.g,
            h: s.e.h,
            x,
            iterations: s.iteration,
            phase1_iterations: s.phase1_iterations,
            evaluations: s.evaluations,
            seconds: s.seconds,
            objective_scale: scale,
            history: s.history,
            continuations: vec![],
        }
    }
}

impl Grg {
    /// Simplified Newton on c(z) = 0 for the basic variables (B fixed).
    fn restore<P: NlpProblem + ?Sized>(
        &self,
        ctx: &Counted<'_, P>,
        lay: &Layout,
        zt: &mut [f64],
        basis: &[usize],
        lu: &nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
    ) -> Option<Evaluation> {
        let set = &self.settings;
        let mut prev = f64::INFINITY;
        for it in 0..set.newton_iterations {
            let ev = ctx.eval_trial(&zt[..lay.n]).ok()?;
            let c = lay.residual(zt, &ev);
            let nc = c.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            if nc <= set.feasibility_tolerance {
                return Some(ev);
            }
            // Simplified Newton converges linearly; slower than halving the
            // residual means the step is too long for the curvature.
            if lay.m() == 0 || (it >= 1 && nc > 0.5 * prev) {
                return None;
            }
            prev = nc;
            let delta = lu.solve(&DVector::from_column_slice(&c))?;
            for (row, &b) in basis.iter().enumerate() {
                zt[b] -= delta[row];
            }
        }
        None
    }

    /// Backtracking along d with Newton restoration of the basic variables.
    #[allow(clippy::too_many_arguments)] // internal: the iteration's state
    fn line_search<P: NlpProblem + ?Sized>(
        &self,
        ctx: &Counted<'_, P>,
        lay: &Layout,
        z: &[f64],
        e0: &Evaluation,
        f0: f64,
        phase: u8,
        basis: &[usize],
        nonbasic: &[usize],
        d: &[f64],
        dmat: &DMatrix<f64>,
        lu: &nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
        lo: &[f64],
        hi: &[f64],
        slope: f64,
    ) -> Option<Trial> {
        let set = &self.settings;
        let mut alpha = 1.0;
        let _ = e0;
        for _ in 0..set.max_line_search {
            if alpha < 1e-10 {
                return None;
            }
            let mut zt = z.to_vec();
            for (k, &j) in nonbasic.iter().enumerate() {
                zt[j] = (z[j] + alpha * d[k]).clamp(lo[j], hi[j]);
            }
            for (row, &b) in basis.iter().enumerate() {
                let db: f64 = (0..nonbasic.len()).map(|k| dmat[(row, k)] * d[k]).sum();
                zt[b] = z[b] + alpha * db;
            }
            let restored = self.restore(ctx, lay, &mut zt, basis, lu);
            let Some(ev) = restored else {
                alpha *= 0.5;
                continue;
            };
            if phase == 1 {
                // In phase 1 a slack pushed below zero is absorbed by its
                // elastic partner (c unchanged): the row's violation grows
                // instead, and Armijo judges the step.
                for row in 0..lay.m() {
                    let [a, b] = lay.own(row);
                    let sign = if row < lay.mg { 1.0 } else { -1.0 };
                    let _ = sign;
                    if zt[a] < 0.0 {
                        zt[b] -= zt[a];
                        zt[a] = 0.0;
                    }
                    if zt[b] < 0.0 {
                        zt[a] -= zt[b];
                        zt[b] = 0.0;
                    }
                }
            }
            // A basic variable through its bound: cut the step to land on it.
            // Overshoots below OVERSHOOT are clipped (the next iteration's
            // restoration removes the small residual this leaves).
            const OVERSHOOT: f64 = 1e-7;
            let mut cut: f64 = 1.0;
            for &b in basis {
                let (z0, z1) = (z[b], zt[b]);
                for bound in [lo[b], hi[b]] {
                    let excess = if bound == lo[b] {
                        bound - z1
                    } else {
                        z1 - bound
                    };
                    if bound.is_finite()
                        && excess > OVERSHOOT * bound.abs().max(1.0)
                        && (z0 - z1).abs() > 0.0
                    {
                        cut = cut.min(((z0 - bound) / (z0 - z1)).clamp(0.0, 1.0));
                    }
                }
            }
            if cut < 1.0 {
                let next = alpha * cut;
                if next < 1e-12 {
                    return None;
                }
                alpha = if next > 0.999 * alpha {
                    0.5 * alpha
                } else {
                    next
                };
                continue;
            }
            let Ok(ev) = clamp_basics(ctx, lay, &mut zt, basis, lo, hi, ev) else {
                alpha *= 0.5;
                continue;
            };
            let ft = lay.objective(&zt, &ev, phase);
            if ft <= f0 + set.armijo * alpha * slope {
                return Some(Trial {
                    z: zt,
                    e: ev,
                    alpha,
                });
            }
            // Quadratic interpolation of the backtrack, safeguarded.
            let denom = 2.0 * (ft - f0 - slope * alpha);
            let a_new = if denom > 0.0 {
                -slope * alpha * alpha / denom
            } else {
                0.5 * alpha
            };
            alpha = a_new.clamp(0.1 * alpha, 0.5 * alpha);
        }
        None
    }
}
