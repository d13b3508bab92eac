//! The two-beam slew (MODEL.md §4, §6): the exact Lagrange equations of
//! [`TwoBeam`] on fixed-size types (M assembled from its four constant
//! coefficient matrices, Cholesky per evaluation, no allocation), with
//! saturated two-input output feedback and per-joint metrics.

use super::integrator::{OdeSystem, Step};
use super::metrics::{JointAccumulator, JointMetrics, JointSample};
use super::slew::{HistoryRow, RunOptions, SimError, SimSettings, StepPlan};
use crate::gear::SlewGear;
use crate::model::{Motor, TwoBeam};
use nalgebra::{DMatrix, SMatrix, SVector};
use serde::Serialize;

/// Augmented integrals: tip ISE ×2, quadratic index, electrical energy ×2,
/// motor angles ×2, driving-gear angles ×2.
pub const AUG2: usize = 9;

/// A two-beam slew's result.
#[derive(Clone, Debug, Serialize)]
pub struct TwoBeamResult {
    /// Joint 1 (with link 1's tip) and joint 2 (with link 2's tip).
    pub joints: Vec<JointMetrics>,
    pub quadratic_index: f64,
    pub steps: usize,
    pub rejected_steps: usize,
    pub evaluations: usize,
}

/// The closed loop on fixed-size types.
pub struct TwoBeamOde<const D: usize> {
    m0: SMatrix<f64, D, D>,
    mc: SMatrix<f64, D, D>,
    msw: SMatrix<f64, D, D>,
    msb: SMatrix<f64, D, D>,
    /// e1 and b̄ placed at the q1 and q2 positions of ξ.
    e1: SVector<f64, D>,
    bb: SVector<f64, D>,
    /// Tip rows of link 1 and link 2 over ξ.
    tip1: SVector<f64, D>,
    tip2: SVector<f64, D>,
    k: SVector<f64, D>,
    damp: SVector<f64, D>,
    f_pos: SMatrix<f64, 2, D>,
    f_vel: SMatrix<f64, 2, D>,
    q_pos: SVector<f64, D>,
    q_vel: SVector<f64, D>,
    r: [f64; 2],
    /// θd of both joints (the quadratic index's reference).
    target: [f64; 2],
    /// The references the feedback follows on the current leg.
    pub reference: std::cell::Cell<[f64; 2]>,
    motors: [Motor; 2],
    gears: [SlewGear; 2],
}

impl<const D: usize> TwoBeamOde<D> {
    pub fn new(p: &TwoBeam, g: &DMatrix<f64>, q_diag: &[f64], r: [f64; 2]) -> Self {
        let (n1, n2) = (p.n1(), p.n2());
        let f = g * &p.cf;
        let mut e1 = SVector::zeros();
        let mut bb = SVector::zeros();
        let mut tip1 = SVector::zeros();
        let mut tip2 = SVector::zeros();
        for i in 0..n1 {
            e1[2 + i] = p.e1[i];
            tip1[2 + i] = p.e1[i];
        }
        for i in 0..n2 {
            bb[2 + n1 + i] = p.bbar[i];
            tip2[2 + n1 + i] = p.e2[i];
        }
        TwoBeamOde {
            m0: SMatrix::from_fn(|i, j| p.m0[(i, j)]),
            mc: SMatrix::from_fn(|i, j| p.mc[(i, j)]),
            msw: SMatrix::from_fn(|i, j| p.msw[(i, j)]),
            msb: SMatrix::from_fn(|i, j| p.msb[(i, j)]),
            e1,
            bb,
            tip1,
            tip2,
            k: SVector::from_fn(|i, _| p.k[(i, i)]),
            damp: SVector::from_fn(|i, _| p.d[(i, i)]),
            f_pos: SMatrix::from_fn(|r, i| f[(r, i)]),
            f_vel: SMatrix::from_fn(|r, i| f[(r, D + i)]),
            q_pos: SVector::from_fn(|i, _| q_diag[i]),
            q_vel: SVector::from_fn(|i, _| q_diag[D + i]),
            r,
            target: p.target,
            reference: std::cell::Cell::new(
                [0, 1].map(|j| p.shaper.reference(p.start[j], p.target[j], 0.0)),
            ),
            motors: [p.drives[0].motor, p.drives[1].motor],
            gears: [p.drives[0].gear.clone(), p.drives[1].gear.clone()],
        }
    }

    #[inline]
    fn ratios(&self, xi: &SVector<f64, D>) -> [(f64, f64); 2] {
        let mut out = [(0.0, 0.0); 2];
        for j in 0..2 {
            let (ng, dng) = self.gears[j].ratio(xi[j]);
            out[j] = (self.motors[j].np * ng, self.motors[j].np * dng);
        }
        out
    }

    #[inline]
    fn voltages(&self, xi: &SVector<f64, D>, v: &SVector<f64, D>) -> [f64; 2] {
        let mut e = *xi;
        let r = self.reference.get();
        e[0] -= r[0];
        e[1] -= r[1];
        let u = -(self.f_pos * e + self.f_vel * v);
        [self.motors[0].saturate(u[0]), self.motors[1].saturate(u[1])]
    }

    /// ξ̈, voltages and ratios at a state (MODEL.md §4 equations).
    #[inline]
    pub fn accelerations(
        &self,
        xi: &SVector<f64, D>,
        v: &SVector<f64, D>,
    ) -> (SVector<f64, D>, [f64; 2], [(f64, f64); 2]) {
        let (s, c) = xi[1].sin_cos();
        let w1 = self.e1.dot(xi);
        let b2 = self.bb.dot(xi);
        let rat = self.ratios(xi);
        let ea = self.voltages(xi, v);
        let mut m = self.m0 + self.mc * c + self.msw * (s * w1) - self.msb * (s * b2);
        let mcv = self.mc * v;
        let mswv = self.msw * v;
        let msbv = self.msb * v;
        // (∂M/∂θ2) ξ̇, (∂M/∂W1) ξ̇, (∂M/∂B2) ξ̇.
        let p_th2 = mcv * (-s) + mswv * (c * w1) - msbv * (c * b2);
        let p_w1 = mswv * s;
        let p_b2 = msbv * (-s);
        let (w1dot, b2dot) = (self.e1.dot(v), self.bb.dot(v));
        let mut cv = p_th2 * v[1] + p_w1 * w1dot + p_b2 * b2dot;
        cv -= (self.e1 * v.dot(&p_w1) + self.bb * v.dot(&p_b2)) * 0.5;
        cv[1] -= 0.5 * v.dot(&p_th2);
        let mut f = -(cv + self.k.component_mul(xi) + self.damp.component_mul(v));
        for j in 0..2 {
            let (n, dn) = rat[j];
            let mo = &self.motors[j];
            m[(j, j)] += mo.im / (n * n);
            // Rotor: Ṁ term −2Im n′θ̇²/n³ minus ½ of the same ⇒ −Im n′θ̇²/n³.
            f[j] += mo.im * dn * v[j] * v[j] / (n * n * n);
            f[j] += mo.kt * ea[j] / (mo.ra * n) - mo.damping() * v[j] / (n * n);
        }
        let acc = match m.cholesky() {
            Some(ch) => ch.solve(&f),
            None => SVector::from_element(f64::NAN),
        };
        (acc, ea, rat)
    }

    fn samples(
        &self,
        xi: &SVector<f64, D>,
        v: &SVector<f64, D>,
        acc: [f64; 2],
    ) -> [JointSample; 2] {
        let rat = self.ratios(xi);
        let ea = self.voltages(xi, v);
        let tips = [self.tip1.dot(xi), self.tip2.dot(xi)];
        let mut out = [JointSample::default(); 2];
        for j in 0..2 {
            let (n, dn) = rat[j];
            let mo = &self.motors[j];
            out[j] = JointSample {
                theta: xi[j],
                rate: v[j],
                tip: tips[j],
                ea: ea[j],
                current: mo.current(ea[j], v[j] / n),
                torque: mo.joint_torque(ea[j], n, dn, v[j], acc[j]),
            };
        }
        out
    }
}

struct Aug2<'a, const D: usize>(&'a TwoBeamOde<D>);

impl<const D: usize, const N: usize> OdeSystem<N> for Aug2<'_, D> {
    #[inline]
    fn rhs(&self, _t: f64, y: &SVector<f64, N>) -> SVector<f64, N> {
        let ode = self.0;
        let xi: SVector<f64, D> = y.fixed_rows::<D>(0).into_owned();
        let v: SVector<f64, D> = y.fixed_rows::<D>(D).into_owned();
        let (acc, ea, rat) = ode.accelerations(&xi, &v);
        let mut dy = SVector::<f64, N>::zeros();
        dy.fixed_rows_mut::<D>(0).copy_from(&v);
        dy.fixed_rows_mut::<D>(D).copy_from(&acc);
        let (w1, w2) = (ode.tip1.dot(&xi), ode.tip2.dot(&xi));
        let mut e = xi;
        e[0] -= ode.target[0];
        e[1] -= ode.target[1];
        dy[2 * D] = w1 * w1;
        dy[2 * D + 1] = w2 * w2;
        dy[2 * D + 2] = e.component_mul(&e).dot(&ode.q_pos)
            + v.component_mul(&v).dot(&ode.q_vel)
            + ode.r[0] * ea[0] * ea[0]
            + ode.r[1] * ea[1] * ea[1];
        for j in 0..2 {
            let (n, _) = rat[j];
            let mo = &ode.motors[j];
            let rate_m = v[j] / n;
            dy[2 * D + 3 + j] = ea[j] * mo.current(ea[j], rate_m);
            dy[2 * D + 5 + j] = rate_m;
            dy[2 * D + 7 + j] = v[j] * mo.np / n;
        }
        dy
    }
}

/// What a run returns besides the metrics.
#[derive(Clone, Debug, Default)]
pub struct TwoBeamTrace {
    pub steps: StepPlan,
    /// Per joint: the joint's signals with its link's tip and modal
    /// coordinates (the one-beam row format).
    pub histories: [Vec<HistoryRow>; 2],
    pub final_state: Vec<f64>,
}

/// One run from the rest start (or `init`, a given [ξ; ξ̇]) over the
/// horizon (or `horizon`).
#[allow(clippy::too_many_arguments)] // the run's inputs
fn run_fixed<const D: usize, const N: usize>(
    p: &TwoBeam,
    g: &DMatrix<f64>,
    q_diag: &[f64],
    r: [f64; 2],
    settings: &SimSettings,
    opts: RunOptions<'_>,
    init: Option<&[f64]>,
    horizon: Option<f64>,
) -> Result<(TwoBeamResult, TwoBeamTrace), SimError> {
    debug_assert_eq!(N, 2 * D + AUG2);
    let ode = TwoBeamOde::<D>::new(p, g, q_diag, r);
    let sys = Aug2(&ode);
    let mut dp = super::slew::integrator_settings::<D, N>(settings);
    let horizon = horizon.unwrap_or(p.horizon);
    let t_req = p.required_time.min(horizon);
    let mut accs = [
        JointAccumulator::new(
            p.start[0],
            p.target[0],
            t_req,
            horizon,
            p.drives[0].gear.joint_range(),
            opts.probes.and_then(|q| q.first()),
            opts.ks.and_then(|k| k.first()),
        ),
        JointAccumulator::new(
            p.start[1],
            p.target[1],
            t_req,
            horizon,
            p.drives[1].gear.joint_range(),
            opts.probes.and_then(|q| q.get(1)),
            opts.ks.and_then(|k| k.get(1)),
        ),
    ];
    let mut y0 = SVector::<f64, N>::zeros();
    match init {
        Some(x) => {
            for (i, v) in x.iter().enumerate().take(2 * D) {
                y0[i] = *v;
            }
        }
        None => {
            y0[0] = p.start[0];
            y0[1] = p.start[1];
        }
    }
    let ns = settings.samples_per_step.max(1);
    let mut trace = TwoBeamTrace::default();
    let (n1, n2) = (p.n1(), p.n2());
    let record =
        |t: f64, xi: &SVector<f64, D>, s: &[JointSample; 2], hist: &mut [Vec<HistoryRow>; 2]| {
            for (j, (off, n)) in [(2, n1), (2 + n1, n2)].into_iter().enumerate() {
                hist[j].push(HistoryRow {
                    t,
                    theta: s[j].theta,
                    rate: s[j].rate,
                    q: (0..n).map(|i| xi[off + i]).collect(),
                    tip: s[j].tip,
                    ea: s[j].ea,
                    current: s[j].current,
                    torque: s[j].torque,
                });
            }
        };
    {
        let xi: SVector<f64, D> = y0.fixed_rows::<D>(0).into_owned();
        let v: SVector<f64, D> = y0.fixed_rows::<D>(D).into_owned();
        let (a0, ..) = ode.accelerations(&xi, &v);
        let s = ode.samples(&xi, &v, [a0[0], a0[1]]);
        accs[0].push(0.0, &s[0]);
        accs[1].push(0.0, &s[1]);
        if opts.history {
            record(0.0, &xi, &s, &mut trace.histories);
        }
    }
    let mut histories = std::mem::take(&mut trace.histories);
    let mut observe = |st: &Step<'_, N>| {
        for k in 1..=ns {
            let th = k as f64 / ns as f64;
            let xi = st.state_rows::<D>(th, 0);
            let v = st.state_rows::<D>(th, D);
            let s = ode.samples(
                &xi,
                &v,
                [st.derivative_at(th, D), st.derivative_at(th, D + 1)],
            );
            let t = st.t0 + th * st.h;
            accs[0].push(t, &s[0]);
            accs[1].push(t, &s[1]);
            if opts.history {
                record(t, &xi, &s, &mut histories);
            }
        }
    };
    let bounds = super::legs::boundaries(t_req, horizon, &p.shaper);
    let set_reference = |t0: f64| {
        ode.reference
            .set([0, 1].map(|j| p.shaper.reference(p.start[j], p.target[j], t0)))
    };
    let (yt, total, plan) = super::legs::integrate_legs(
        &sys,
        &mut dp,
        &bounds,
        opts.replay,
        opts.record_steps,
        y0,
        set_reference,
        &mut observe,
    )?;
    if yt.iter().any(|v| !v.is_finite()) {
        return Err(super::integrator::IntegrateError::NonFinite(horizon).into());
    }
    trace.histories = histories;
    trace.steps = plan;
    trace.final_state = yt.iter().take(2 * D).copied().collect();
    let joints = (0..2)
        .map(|j| {
            let settled = accs[j].in_band();
            accs[j].finish(
                horizon,
                yt[2 * D + j],
                yt[2 * D + 3 + j],
                yt[2 * D + 5 + j],
                yt[2 * D + 7 + j],
                settled,
            )
        })
        .collect();
    Ok((
        TwoBeamResult {
            joints,
            quadratic_index: yt[2 * D + 2],
            steps: total.accepted,
            rejected_steps: total.rejected,
            evaluations: total.evaluations,
        },
        trace,
    ))
}

macro_rules! dispatch_dof {
    ($dof:expr, $f:ident, $($arg:expr),*) => {
        match $dof {
            4 => $f::<4, { 2 * 4 + AUG2 }>($($arg),*),
            5 => $f::<5, { 2 * 5 + AUG2 }>($($arg),*),
            6 => $f::<6, { 2 * 6 + AUG2 }>($($arg),*),
            7 => $f::<7, { 2 * 7 + AUG2 }>($($arg),*),
            8 => $f::<8, { 2 * 8 + AUG2 }>($($arg),*),
            9 => $f::<9, { 2 * 9 + AUG2 }>($($arg),*),
            10 => $f::<10, { 2 * 10 + AUG2 }>($($arg),*),
            11 => $f::<11, { 2 * 11 + AUG2 }>($($arg),*),
            12 => $f::<12, { 2 * 12 + AUG2 }>($($arg),*),
            13 => $f::<13, { 2 * 13 + AUG2 }>($($arg),*),
            14 => $f::<14, { 2 * 14 + AUG2 }>($($arg),*),
            d => Err(SimError::TooManyModes(d - 2)),
        }
    };
}

/// The reference slew of a two-beam plant with gains G (2 × outputs).
pub fn simulate_two_beam(
    p: &TwoBeam,
    g: &DMatrix<f64>,
    q_diag: &[f64],
    r: [f64; 2],
    settings: &SimSettings,
) -> Result<TwoBeamResult, SimError> {
    simulate_two_beam_with(p, g, q_diag, r, settings, RunOptions::default()).map(|(r, _)| r)
}

/// As [`simulate_two_beam`], with replay, step recording and histories.
pub fn simulate_two_beam_with(
    p: &TwoBeam,
    g: &DMatrix<f64>,
    q_diag: &[f64],
    r: [f64; 2],
    settings: &SimSettings,
    opts: RunOptions<'_>,
) -> Result<(TwoBeamResult, TwoBeamTrace), SimError> {
    if g.nrows() != 2 || g.ncols() != p.cf.nrows() {
        return Err(SimError::GainShape(g.nrows(), g.ncols(), p.cf.nrows()));
    }
    for j in 0..2 {
        super::slew::check_ratio(&p.drives[j], p.start[j], p.target[j])?;
    }
    dispatch_dof!(
        p.dof(),
        run_fixed,
        p,
        g,
        q_diag,
        r,
        settings,
        opts,
        None,
        None
    )
}

/// Integrates from a given [ξ; ξ̇] over `horizon` (for energy tests);
/// returns the final [ξ; ξ̇].
pub fn integrate_two_beam_from(
    p: &TwoBeam,
    g: &DMatrix<f64>,
    init: &[f64],
    horizon: f64,
    settings: &SimSettings,
) -> Result<Vec<f64>, SimError> {
    let q = vec![0.0; 2 * p.dof()];
    dispatch_dof!(
        p.dof(),
        run_fixed,
        p,
        g,
        &q,
        [0.0, 0.0],
        settings,
        RunOptions::default(),
        Some(init),
        Some(horizon)
    )
    .map(|(_, t)| t.final_state)
}
