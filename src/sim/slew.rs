//! The one-beam slew (MODEL.md §3, §6): the closed-loop equations of motion
//! with saturated output feedback as a fixed-size ODE, augmented with the
//! running integrals, integrated by Dormand–Prince with metrics taken on the
//! dense output. The number of modes is a runtime value; the kernel is
//! instantiated for every count up to [`MAX_MODES`](crate::model::MAX_MODES).

use super::engine::{Slew, SlewMetrics, SlewTrace, Structure};
use super::integrator::{IntegrateError, Method};
use super::metrics::JointMetrics;
use crate::gear::SlewGear;
use crate::model::{Motor, OneBeam};
use nalgebra::{DMatrix, SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Number of augmented integrals: tip ISE, quadratic index, electrical
/// energy, motor angle θm, driving-gear angle θ1.
pub const AUG: usize = 5;

/// Integrator settings for a slew.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SimSettings {
    /// The Runge–Kutta pair.
    pub integrator: Method,
    pub rtol: f64,
    /// Absolute tolerance for angles (rad); modal coordinates, rates and the
    /// integrals get it scaled by their natural size (see [`OneBeamOde`]).
    pub atol: f64,
    pub max_steps: usize,
    /// Dense samples per step for maxima (with parabolic refinement).
    pub samples_per_step: usize,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings {
            integrator: Method::Dopri5,
            rtol: 1e-7,
            atol: 1e-9,
            max_steps: 200_000,
            samples_per_step: 4,
        }
    }
}

impl SimSettings {
    /// These settings with another integrator and its dense sampling.
    pub fn with_method(&self, method: Method) -> SimSettings {
        SimSettings {
            integrator: method,
            samples_per_step: method.samples_per_step(),
            ..self.clone()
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
    /// Dense samples the metrics read (a cost, not a metric: not written).
    #[serde(skip)]
    pub samples: usize,
}

impl From<SlewMetrics> for SlewResult {
    /// The one joint's view of a one-beam slew's metrics.
    fn from(m: SlewMetrics) -> Self {
        SlewResult {
            joint: m
                .joints
                .into_iter()
                .next()
                .expect("a one-beam slew has one joint"),
            quadratic_index: m.quadratic_index,
            steps: m.steps,
            rejected_steps: m.rejected_steps,
            evaluations: m.evaluations,
            samples: m.samples,
        }
    }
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
    #[error("a plant of {0} motor(s) cannot run in a study of {1}")]
    StructureMismatch(usize, usize),
    /// The slew blew up without leaving f64: a tip deflection beyond the
    /// link's length, where the linear beam model no longer holds.
    #[error(
        "the slew blew up: link {joint}'s tip deflected {tip:.3e} m, beyond the link's length of {length} m, where the linear beam model no longer holds"
    )]
    TipBeyondLength { joint: usize, tip: f64, length: f64 },
    /// An integral of squares came out negative: the quadrature of values
    /// that grew without bound.
    #[error(
        "the slew blew up: its {integral} came out {value:.3e}, below 0 (a quadrature of values grown without bound)"
    )]
    NegativeIntegral { integral: &'static str, value: f64 },
}

/// The one-beam closed loop (the kernel of [`super::engine`]): D = 1 + modes
/// coordinates ξ = [θ, q], one joint.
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
    tip: [SVector<f64, D>; 1],
    /// The reference the feedback follows on the current leg (θd for the
    /// plain step; the shaped reference is piecewise constant).
    reference: std::cell::Cell<f64>,
    motor: [Motor; 1],
    gear: SlewGear,
}

impl<const D: usize> OneBeamOde<D> {
    pub fn new(plant: &OneBeam, g: &DMatrix<f64>) -> Self {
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
            tip: [SVector::from_fn(|i, _| plant.tip_row()[i])],
            reference: std::cell::Cell::new(plant.shaper.reference(plant.start, plant.target, 0.0)),
            motor: [plant.drive.motor],
            gear: plant.drive.gear.clone(),
        }
    }

    /// Applied (saturated) voltage at a state.
    #[inline]
    fn voltage(&self, xi: &SVector<f64, D>, v: &SVector<f64, D>) -> f64 {
        let mut e = *xi;
        e[0] -= self.reference.get();
        self.motor[0].saturate(-(self.f_pos.dot(&e) + self.f_vel.dot(v)))
    }

    #[inline]
    fn ratio(&self, th: f64) -> (f64, f64) {
        let (ng, dng) = self.gear.ratio(th);
        let np = self.motor[0].np;
        (np * ng, np * dng)
    }
}

impl<const D: usize> Structure<D, 1> for OneBeamOde<D> {
    /// Accelerations ξ̈ (MODEL.md §3 closed loop):
    /// M̃ ξ̈ = b ea − C̃ ξ̇ − Kξ, M̃00 = M00 + Im/n²,
    /// C̃00 = (Cv + KtKb/Ra)/n² − Im n′ θ̇/n³, b0 = Kt/(Ra n).
    #[inline]
    fn accelerations(
        &self,
        xi: &SVector<f64, D>,
        v: &SVector<f64, D>,
    ) -> (SVector<f64, D>, [f64; 1], [(f64, f64); 1]) {
        let (n, dn) = self.ratio(xi[0]);
        let m = &self.motor[0];
        let ea = self.voltage(xi, v);
        let mut f = -(self.k.component_mul(xi) + self.damp.component_mul(v));
        let thd = v[0];
        let c00 = m.damping() / (n * n) - m.im * dn * thd / (n * n * n);
        f[0] += m.kt * ea / (m.ra * n) - c00 * thd;
        let z = self.minv * f;
        let alpha = m.im / (n * n);
        let acc = z - self.minv_col0 * (alpha * z[0] / (1.0 + alpha * self.minv00));
        (acc, [ea], [(n, dn)])
    }
    #[inline]
    fn voltages(&self, xi: &SVector<f64, D>, v: &SVector<f64, D>) -> [f64; 1] {
        [self.voltage(xi, v)]
    }
    #[inline]
    fn ratios(&self, xi: &SVector<f64, D>) -> [(f64, f64); 1] {
        [self.ratio(xi[0])]
    }
    fn tip_rows(&self) -> &[SVector<f64, D>; 1] {
        &self.tip
    }
    fn motors(&self) -> &[Motor; 1] {
        &self.motor
    }
    fn set_reference(&self, reference: [f64; 1]) {
        self.reference.set(reference[0]);
    }
    fn link_modes(&self, _j: usize) -> std::ops::Range<usize> {
        1..D
    }
}

/// The accepted steps of a run, per leg (see [`super::legs`]), and per
/// leg the dense samples the exponential integrator took on each step
/// (empty for the Runge–Kutta pairs, whose samples per step are fixed): a
/// replay takes the same samples, so the maxima are read at the same
/// points (and candidate peaks keep their sample numbers).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepPlan {
    pub legs: Vec<Vec<f64>>,
    pub samples: Vec<Vec<u32>>,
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
    /// Sample only what the positions give — θ and the tip, which every
    /// windowed maximum, the settling and the tip's peaks read — and leave
    /// out the motion signals (rate, voltage, current, torque: a rate row,
    /// an acceleration, a ratio and a voltage per sample): their peaks come
    /// out NaN. For scoring slews whose objective weighs none of them
    /// (`Metric::needs_motion`); a run that keeps a history samples
    /// everything. The other metrics are the same to the bit.
    pub without_motion: bool,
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

impl From<SlewTrace> for RunTrace {
    /// The one joint's view of a one-beam slew's trace.
    fn from(t: SlewTrace) -> Self {
        RunTrace {
            steps: t.plan,
            history: t.histories.into_iter().next().unwrap_or_default(),
            final_state: t.final_state,
            step_states: t.step_states,
        }
    }
}

fn run_fixed<const D: usize, const M: usize, const N: usize>(
    plant: &OneBeam,
    g: &DMatrix<f64>,
    q_diag: &[f64],
    r: f64,
    settings: &SimSettings,
    opts: RunOptions<'_>,
) -> Result<(SlewMetrics, SlewTrace), SimError> {
    let ode = OneBeamOde::<D>::new(plant, g);
    let (q_pos, q_vel) = Slew::<D, 1>::weights(q_diag);
    let slew = Slew {
        start: [plant.start],
        target: [plant.target],
        required_time: plant.required_time,
        horizon: plant.horizon,
        shaper: &plant.shaper,
        joint_ranges: [plant.drive.gear.joint_range()],
        q_pos,
        q_vel,
        r: [r],
        tip_limits: [plant.beam.length],
    };
    Ok(super::engine::run::<_, D, 1, M, N>(&ode, &slew, settings, opts, None)?.into_parts())
}

macro_rules! dispatch_modes {
    ($modes:expr, $f:ident, $($arg:expr),*) => {
        match $modes {
            1 => $f::<2, { 2 * 2 }, { 2 * 2 + AUG }>($($arg),*),
            2 => $f::<3, { 2 * 3 }, { 2 * 3 + AUG }>($($arg),*),
            3 => $f::<4, { 2 * 4 }, { 2 * 4 + AUG }>($($arg),*),
            4 => $f::<5, { 2 * 5 }, { 2 * 5 + AUG }>($($arg),*),
            5 => $f::<6, { 2 * 6 }, { 2 * 6 + AUG }>($($arg),*),
            6 => $f::<7, { 2 * 7 }, { 2 * 7 + AUG }>($($arg),*),
            7 => $f::<8, { 2 * 8 }, { 2 * 8 + AUG }>($($arg),*),
            8 => $f::<9, { 2 * 9 }, { 2 * 9 + AUG }>($($arg),*),
            9 => $f::<10, { 2 * 10 }, { 2 * 10 + AUG }>($($arg),*),
            10 => $f::<11, { 2 * 11 }, { 2 * 11 + AUG }>($($arg),*),
            11 => $f::<12, { 2 * 12 }, { 2 * 12 + AUG }>($($arg),*),
            12 => $f::<13, { 2 * 13 }, { 2 * 13 + AUG }>($($arg),*),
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
    simulate_one_beam_traced(plant, g, q_diag, r, settings, opts).map(|(m, t)| (m.into(), t.into()))
}

/// As [`simulate_one_beam`], in the structure-independent form.
pub fn simulate_one_beam_traced(
    plant: &OneBeam,
    g: &DMatrix<f64>,
    q_diag: &[f64],
    r: f64,
    settings: &SimSettings,
    opts: RunOptions<'_>,
) -> Result<(SlewMetrics, SlewTrace), SimError> {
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
