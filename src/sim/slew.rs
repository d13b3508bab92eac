//! The one-beam slew (MODEL.md §3, §6): the closed-loop equations of motion
//! with saturated output feedback as a fixed-size ODE, augmented with the
//! running integrals, integrated by Dormand–Prince with metrics taken on the
//! dense output. The number of modes is a runtime value; the kernel is
//! instantiated for every count up to [`MAX_MODES`](crate::model::MAX_MODES).

use super::integrator::{Dopri5, IntegrateError, OdeSystem, Step};
use super::metrics::{JointAccumulator, JointMetrics, JointSample};
use crate::gear::SlewGear;
use crate::model::{Motor, OneBeam};
use nalgebra::{DMatrix, SMatrix, SVector};
use serde::Serialize;

/// Number of augmented integrals: tip ISE, quadratic index, electrical
/// energy, motor angle θm, driving-gear angle θ1.
pub const AUG: usize = 5;

/// Integrator settings for a slew.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SimSettings {
    pub rtol: f64,
    /// Absolute tolerance for angles (rad); modal coordinates, rates and the
    /// integrals get it scaled by their natural size (see [`OneBeamOde`]).
    pub atol: f64,
    pub max_steps: usize,
    /// Dense samples per step for maxima (with parabolic refinement).
    pub samples_per_step: usize,
}

impl SimSettings {
    /// The settings a problem file's `simulation` section gives.
    pub fn from_spec(s: &crate::problem::SimulationSpec) -> Self {
        SimSettings {
            rtol: s.rtol,
            atol: s.atol,
            max_steps: s.max_steps,
            ..SimSettings::default()
        }
    }
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings {
            rtol: 1e-7,
            atol: 1e-9,
            max_steps: 200_000,
            samples_per_step: 4,
        }
    }
}

/// A complete slew's result.
#[derive(Clone, Debug, Serialize)]
pub struct SlewResult {
    #[serde(flatten)]
    pub joint: JointMetrics,
    pub quadratic_index: f64,
    pub steps: usize,
    pub rejected_steps: usize,
    pub evaluations: usize,
}

/// One row of a recorded time history.
#[derive(Clone, Debug, Serialize)]
pub struct HistoryRow {
    pub t: f64,
    pub theta: f64,
    pub rate: f64,
    pub q: Vec<f64>,
    pub tip: f64,
    pub ea: f64,
    pub current: f64,
    pub torque: f64,
}

/// Why a slew could not be scored.
#[derive(Clone, Debug, thiserror::Error, PartialEq)]
pub enum SimError {
    #[error(transparent)]
    Integrate(#[from] IntegrateError),
    #[error("the plant has {0} modes; at most {max} are supported", max = crate::model::MAX_MODES)]
    TooManyModes(usize),
    #[error("gain matrix is {0}×{1}, the plant needs 1×{2}")]
    GainShape(usize, usize, usize),
    #[error("gear ratio is not positive and finite at θ = {0:.6} rad")]
    BadRatio(f64),
    #[error("a frozen step sequence of {0} legs cannot replay a slew of {1} legs")]
    PlanMismatch(usize, usize),
}

/// The closed loop as an ODE: y = [ξ (D), ξ̇ (D), integrals (AUG)].
pub struct OneBeamOde<const D: usize> {
    /// M⁻¹ of the structure (rotor term excluded): M̃ = M + (Im/n²) e0e0ᵀ is
    /// inverted by Sherman–Morrison, so no factorisation per evaluation.
    minv: SMatrix<f64, D, D>,
    minv_col0: SVector<f64, D>,
    minv00: f64,
    /// K and the modal damping are diagonal (mode orthogonality; MODEL.md §3).
    k: SVector<f64, D>,
    damp: SVector<f64, D>,
    /// Feedback in state form: ea = sat(−(f_pos·(ξ − ξd) + f_vel·ξ̇)), F = G C_f.
    f_pos: SVector<f64, D>,
    f_vel: SVector<f64, D>,
    q_pos: SVector<f64, D>,
    q_vel: SVector<f64, D>,
    r: f64,
    tip: SVector<f64, D>,
    /// θd, the slew's target (the quadratic index's reference).
    target: f64,
    /// The reference the feedback follows on the current leg (θd for the
    /// plain step; the shaped reference is piecewise constant).
    pub reference: std::cell::Cell<f64>,
    motor: Motor,
    gear: SlewGear,
}

impl<const D: usize> OneBeamOde<D> {
    pub fn new(plant: &OneBeam, g: &DMatrix<f64>, q_diag: &[f64], r: f64) -> Self {
        let m = SMatrix::<f64, D, D>::from_fn(|i, j| plant.m[(i, j)]);
        let minv = m.try_inverse().unwrap_or_else(SMatrix::zeros);
        let f = g * &plant.cf;
        OneBeamOde {
            minv,
            minv_col0: minv.column(0).into_owned(),
            minv00: minv[(0, 0)],
            k: SVector::from_fn(|i, _| plant.k[(i, i)]),
            damp: SVector::from_fn(|i, _| plant.d[(i, i)]),
            f_pos: SVector::from_fn(|i, _| f[(0, i)]),
            f_vel: SVector::from_fn(|i, _| f[(0, D + i)]),
            q_pos: SVector::from_fn(|i, _| q_diag[i]),
            q_vel: SVector::from_fn(|i, _| q_diag[D + i]),
            r,
            tip: SVector::from_fn(|i, _| plant.tip_row()[i]),
            target: plant.target,
            reference: std::cell::Cell::new(plant.shaper.reference(plant.start, plant.target, 0.0)),
            motor: plant.drive.motor,
            gear: plant.drive.gear.clone(),
        }
    }

    /// Applied (saturated) voltage at a state.
    #[inline]
    fn voltage(&self, xi: &SVector<f64, D>, v: &SVector<f64, D>) -> f64 {
        let mut e = *xi;
        e[0] -= self.reference.get();
        self.motor
            .saturate(-(self.f_pos.dot(&e) + self.f_vel.dot(v)))
    }

    /// Accelerations ξ̈ and the applied voltage (MODEL.md §3 closed loop):
    /// M̃ ξ̈ = b ea − C̃ ξ̇ − Kξ, M̃00 = M00 + Im/n²,
    /// C̃00 = (Cv + KtKb/Ra)/n² − Im n′ θ̇/n³, b0 = Kt/(Ra n).
    #[inline]
    pub fn accelerations(
        &self,
        xi: &SVector<f64, D>,
        v: &SVector<f64, D>,
    ) -> (SVector<f64, D>, f64, f64, f64) {
        let (ng, dng) = self.gear.ratio(xi[0]);
        let m = &self.motor;
        let (n, dn) = (m.np * ng, m.np * dng);
        let ea = self.voltage(xi, v);
        let mut f = -(self.k.component_mul(xi) + self.damp.component_mul(v));
        let thd = v[0];
        let c00 = m.damping() / (n * n) - m.im * dn * thd / (n * n * n);
        f[0] += m.kt * ea / (m.ra * n) - c00 * thd;
        let z = self.minv * f;
        let alpha = m.im / (n * n);
        let acc = z - self.minv_col0 * (alpha * z[0] / (1.0 + alpha * self.minv00));
        (acc, ea, n, dn)
    }

    /// Signals of a state, given its accelerations.
    #[inline]
    fn sample(&self, xi: &SVector<f64, D>, v: &SVector<f64, D>, acc0: f64) -> JointSample {
        let (ng, dng) = self.gear.ratio(xi[0]);
        let m = &self.motor;
        let (n, dn) = (m.np * ng, m.np * dng);
        let ea = self.voltage(xi, v);
        JointSample {
            theta: xi[0],
            rate: v[0],
            tip: self.tip.dot(xi),
            ea,
            current: m.current(ea, v[0] / n),
            torque: m.joint_torque(ea, n, dn, v[0], acc0),
        }
    }
}

/// Splits y into (ξ, ξ̇).
#[inline]
fn split<const D: usize, const N: usize>(
    y: &SVector<f64, N>,
) -> (SVector<f64, D>, SVector<f64, D>) {
    (
        y.fixed_rows::<D>(0).into_owned(),
        y.fixed_rows::<D>(D).into_owned(),
    )
}

/// The ODE over the full state; N must be 2D + AUG.
pub struct Augmented<'a, const D: usize>(pub &'a OneBeamOde<D>);

impl<const D: usize, const N: usize> OdeSystem<N> for Augmented<'_, D> {
    #[inline]
    fn rhs(&self, _t: f64, y: &SVector<f64, N>) -> SVector<f64, N> {
        let ode = self.0;
        let (xi, v) = split::<D, N>(y);
        let (acc, ea, n, _) = ode.accelerations(&xi, &v);
        let mut dy = SVector::<f64, N>::zeros();
        dy.fixed_rows_mut::<D>(0).copy_from(&v);
        dy.fixed_rows_mut::<D>(D).copy_from(&acc);
        let w = ode.tip.dot(&xi);
        let mut e = xi;
        e[0] -= ode.target;
        let m = &ode.motor;
        let motor_rate = v[0] / n;
        let i = m.current(ea, motor_rate);
        dy[2 * D] = w * w;
        dy[2 * D + 1] = e.component_mul(&e).dot(&ode.q_pos)
            + v.component_mul(&v).dot(&ode.q_vel)
            + ode.r * ea * ea;
        dy[2 * D + 2] = ea * i;
        dy[2 * D + 3] = motor_rate;
        dy[2 * D + 4] = v[0] * m.np / n;
        dy
    }
}

/// The accepted steps of a run, per leg (see [`super::legs`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepPlan {
    pub legs: Vec<Vec<f64>>,
}

/// Options of one slew run.
#[derive(Clone, Copy, Debug, Default)]
pub struct RunOptions<'a> {
    /// Re-use this step sequence (finite differences); else adaptive.
    pub replay: Option<&'a StepPlan>,
    /// Keep the accepted step sizes.
    pub record_steps: bool,
    /// Keep a time history (dense samples).
    pub history: bool,
    /// Keep [ξ; ξ̇] at every step end (tests against exact solutions).
    pub step_states: bool,
    /// Per joint, the candidate peaks of the run being replayed: the
    /// windowed maxima are then read at those samples (see
    /// [`super::metrics::WindowedPeak`]).
    pub probes: Option<&'a [super::metrics::JointProbes]>,
    /// Per joint, the KS sharpness of the windowed signals: the windows
    /// then report KS values (see [`super::metrics::WindowedPeak::new_ks`]).
    pub ks: Option<&'a [super::metrics::JointKs]>,
}

/// What a run returns besides the metrics.
#[derive(Clone, Debug, Default)]
pub struct RunTrace {
    pub steps: StepPlan,
    pub history: Vec<HistoryRow>,
    /// Final state [ξ; ξ̇] (for tests).
    pub final_state: Vec<f64>,
    /// States at step ends: (t, [ξ; ξ̇]).
    pub step_states: Vec<(f64, Vec<f64>)>,
}

fn run_fixed<const D: usize, const N: usize>(
    plant: &OneBeam,
    g: &DMatrix<f64>,
    q_diag: &[f64],
    r: f64,
    settings: &SimSettings,
    opts: RunOptions<'_>,
) -> Result<(SlewResult, RunTrace), SimError> {
    debug_assert_eq!(N, 2 * D + AUG);
    let ode = OneBeamOde::<D>::new(plant, g, q_diag, r);
    let sys = Augmented(&ode);
    let mut dp = integrator_settings::<D, N>(settings);
    let (t_req, horizon) = (plant.required_time, plant.horizon);
    let mut acc = JointAccumulator::new(
        plant.start,
        plant.target,
        t_req,
        horizon,
        plant.drive.gear.joint_range(),
        opts.probes.and_then(|p| p.first()),
        opts.ks.and_then(|k| k.first()),
    );
    let mut trace = RunTrace::default();
    let ns = settings.samples_per_step.max(1);
    let mut y0 = SVector::<f64, N>::zeros();
    y0[0] = plant.start;
    // The first sample at t = 0.
    {
        let (xi, v) = split::<D, N>(&y0);
        let (a0, ..) = ode.accelerations(&xi, &v);
        let s = ode.sample(&xi, &v, a0[0]);
        acc.push(0.0, &s);
        if opts.history {
            trace.history.push(row(0.0, &xi, &v, &s));
        }
    }
    let mut observe = |st: &Step<'_, N>| {
        for k in 1..=ns {
            let th = k as f64 / ns as f64;
            let xi = st.state_rows::<D>(th, 0);
            let v = st.state_rows::<D>(th, D);
            let s = ode.sample(&xi, &v, st.derivative_at(th, D));
            let t = st.t0 + th * st.h;
            acc.push(t, &s);
            if opts.history {
                trace.history.push(row(t, &xi, &v, &s));
            }
        }
        if opts.step_states {
            trace
                .step_states
                .push((st.t0 + st.h, st.y1.iter().take(2 * D).copied().collect()));
        }
    };
    // Legs end at T_req (the late windows start exactly there) and at every
    // jump of the reference.
    let bounds = super::legs::boundaries(t_req, horizon, &plant.shaper);
    let set_reference = |t0: f64| {
        ode.reference
            .set(plant.shaper.reference(plant.start, plant.target, t0))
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
        return Err(IntegrateError::NonFinite(horizon).into());
    }
    let in_band = acc.in_band();
    let joint = acc.finish(
        horizon,
        yt[2 * D],
        yt[2 * D + 2],
        yt[2 * D + 3],
        yt[2 * D + 4],
        in_band,
    );
    trace.final_state = yt.iter().take(2 * D).copied().collect();
    trace.steps = plan;
    Ok((
        SlewResult {
            joint,
            quadratic_index: yt[2 * D + 1],
            steps: total.accepted,
            rejected_steps: total.rejected,
            evaluations: total.evaluations,
        },
        trace,
    ))
}

/// Dormand–Prince settings of a slew with D degrees of freedom (N ≥ 2D
/// state components). Absolute tolerances per component: the angle
/// tolerance on ξ (angles, and modal coordinates, whose size is a tip
/// deflection over φ(L) = 2); ×10 on the rates; ×0.01 on the integrals.
pub(crate) fn integrator_settings<const D: usize, const N: usize>(
    settings: &SimSettings,
) -> Dopri5<N> {
    let a = settings.atol;
    let atol = SVector::<f64, N>::from_fn(|i, _| match i {
        i if i < D => a,
        i if i < 2 * D => a * 10.0,
        _ => a * 1e-2,
    });
    let mut dp = Dopri5::new(settings.rtol, atol);
    dp.max_steps = settings.max_steps;
    dp
}

fn row<const D: usize>(
    t: f64,
    xi: &SVector<f64, D>,
    v: &SVector<f64, D>,
    s: &JointSample,
) -> HistoryRow {
    HistoryRow {
        t,
        theta: xi[0],
        rate: v[0],
        q: xi.iter().skip(1).copied().collect(),
        tip: s.tip,
        ea: s.ea,
        current: s.current,
        torque: s.torque,
    }
}

macro_rules! dispatch_modes {
    ($modes:expr, $f:ident, $($arg:expr),*) => {
        match $modes {
            1 => $f::<2, { 2 * 2 + AUG }>($($arg),*),
            2 => $f::<3, { 2 * 3 + AUG }>($($arg),*),
            3 => $f::<4, { 2 * 4 + AUG }>($($arg),*),
            4 => $f::<5, { 2 * 5 + AUG }>($($arg),*),
            5 => $f::<6, { 2 * 6 + AUG }>($($arg),*),
            6 => $f::<7, { 2 * 7 + AUG }>($($arg),*),
            7 => $f::<8, { 2 * 8 + AUG }>($($arg),*),
            8 => $f::<9, { 2 * 9 + AUG }>($($arg),*),
            9 => $f::<10, { 2 * 10 + AUG }>($($arg),*),
            10 => $f::<11, { 2 * 11 + AUG }>($($arg),*),
            11 => $f::<12, { 2 * 12 + AUG }>($($arg),*),
            12 => $f::<13, { 2 * 13 + AUG }>($($arg),*),
            m => Err(SimError::TooManyModes(m)),
        }
    };
}

/// Simulates the reference slew of a one-beam plant with output-feedback
/// gains G (1 × outputs); `q_diag`, `r` weight the quadratic index.
pub fn simulate_one_beam(
    plant: &OneBeam,
    g: &DMatrix<f64>,
    q_diag: &[f64],
    r: f64,
    settings: &SimSettings,
    opts: RunOptions<'_>,
) -> Result<(SlewResult, RunTrace), SimError> {
    check_inputs(plant, g)?;
    dispatch_modes!(
        plant.beam.n_modes(),
        run_fixed,
        plant,
        g,
        q_diag,
        r,
        settings,
        opts
    )
}

fn check_inputs(plant: &OneBeam, g: &DMatrix<f64>) -> Result<(), SimError> {
    if g.nrows() != 1 || g.ncols() != plant.cf.nrows() {
        return Err(SimError::GainShape(g.nrows(), g.ncols(), plant.cf.nrows()));
    }
    check_ratio(&plant.drive, plant.start, plant.target)
}

/// The drive's total ratio must be positive and finite over the designed
/// range, the start and the target (else the slew is not evaluated).
pub(crate) fn check_ratio(
    drive: &crate::model::Drive,
    start: f64,
    target: f64,
) -> Result<(), SimError> {
    let (lo, hi) = drive.gear.joint_range();
    for th in [lo, start, target, hi] {
        let (n, _) = drive.ratio(th);
        if !(n.is_finite() && n > 0.0) {
            return Err(SimError::BadRatio(th));
        }
    }
    Ok(())
}
