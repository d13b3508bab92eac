//! The slew engine, one for every structure (MODEL.md §6): the closed loop
//! of a [`Structure`] augmented with the running integrals, integrated leg
//! by leg (see [`super::legs`]), with the first sample, dense sampling of
//! every joint's signals, histories, step states, replay and the metrics.
//!
//! A structure is a compute kernel on fixed-size types: its accelerations,
//! per-joint voltages and ratios, tip rows and the rows of its links' modal
//! coordinates. It knows nothing of metrics, legs or integrators; the
//! engine knows nothing of beams. The one-beam kernel is
//! [`super::slew::OneBeamOde`], the two-beam kernel
//! [`super::two_beam::TwoBeamOde`]. A third structure (a three-link arm,
//! say) needs only its model in `model/`, its kernel implementing
//! [`Structure`] beside those two, a dispatch over its degrees of freedom
//! (as `dispatch_modes!`/`dispatch_dof!` do), its section of the problem
//! file and the plant face [`crate::study::PlantModel`] for its model (with
//! one arm in `Study::new`); the engine and everything above the study are
//! used unchanged.
//!
//! Augmented state layout (N = 2D + 4J + 1): ξ (D), ξ̇ (D), then tip ISE per
//! joint (J), the quadratic index (1), electrical energy (J), motor angles
//! (J), driving-gear angles (J).

use super::integrator::lawson::SplitSystem;
use super::integrator::{Control, IntegrateError, OdeSystem, Step};
use super::metrics::{JointAccumulator, JointMetrics, JointSample};
use super::slew::{HistoryRow, RunOptions, SimError, SimSettings, StepPlan};
use crate::model::{Motor, Shaper};
use nalgebra::SVector;
use std::ops::Range;

/// The compute kernel of a structure with D generalised coordinates and J
/// actuated joints; joint j's angle is `ξ[j]`.
pub trait Structure<const D: usize, const J: usize> {
    /// ξ̈, the applied voltages and the total ratios (n, dn/dθ) per joint
    /// at a state, with the feedback following the current reference.
    fn accelerations(
        &self,
        xi: &SVector<f64, D>,
        v: &SVector<f64, D>,
    ) -> (SVector<f64, D>, [f64; J], [(f64, f64); J]);
    /// The applied (saturated) voltages at a state.
    fn voltages(&self, xi: &SVector<f64, D>, v: &SVector<f64, D>) -> [f64; J];
    /// The total ratios (n, dn/dθ) per joint at a state.
    fn ratios(&self, xi: &SVector<f64, D>) -> [(f64, f64); J];
    /// Per joint, the row giving its link's tip deflection from ξ.
    fn tip_rows(&self) -> &[SVector<f64, D>; J];
    /// The motors of the joints.
    fn motors(&self) -> &[Motor; J];
    /// Sets the references the feedback follows (per leg).
    fn set_reference(&self, reference: [f64; J]);
    /// The rows of ξ holding joint j's link's modal coordinates.
    fn link_modes(&self, j: usize) -> Range<usize>;
}

/// What the engine needs of a slew besides the structure: the motion, the
/// windows' limits and the quadratic index's weights (diagonal of Q over
/// [ξ; ξ̇], R per joint).
pub struct Slew<'a, const D: usize, const J: usize> {
    pub start: [f64; J],
    pub target: [f64; J],
    pub required_time: f64,
    pub horizon: f64,
    pub shaper: &'a Shaper,
    pub joint_ranges: [(f64, f64); J],
    pub q_pos: SVector<f64, D>,
    pub q_vel: SVector<f64, D>,
    pub r: [f64; J],
    /// Per joint, its link's length: a tip deflection beyond it means the
    /// slew blew up (see [`SimError::TipBeyondLength`]).
    pub tip_limits: [f64; J],
}

impl<const D: usize, const J: usize> Slew<'_, D, J> {
    fn reference(&self, t: f64) -> [f64; J] {
        std::array::from_fn(|j| self.shaper.reference(self.start[j], self.target[j], t))
    }
}

/// A slew's metrics, whatever the structure (MODEL.md §6): per joint, the
/// quadratic index and the integrator's counters.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SlewMetrics {
    pub joints: Vec<JointMetrics>,
    pub quadratic_index: f64,
    pub steps: usize,
    pub rejected_steps: usize,
    pub evaluations: usize,
    /// Dense samples the metrics read: a cost `auto` weighs (not written
    /// with the metrics, so results of every integrator the problem names
    /// keep their form).
    #[serde(skip)]
    pub samples: usize,
}

/// What a slew kept besides its metrics.
#[derive(Clone, Debug, Default)]
pub struct SlewTrace {
    pub plan: StepPlan,
    /// Per joint: its signals with its link's modal coordinates (when asked).
    pub histories: Vec<Vec<HistoryRow>>,
    /// Final [ξ; ξ̇].
    pub final_state: Vec<f64>,
    /// (t, [ξ; ξ̇]) at every step end, when asked.
    pub step_states: Vec<(f64, Vec<f64>)>,
}

/// A finished run: per-joint metrics, the quadratic index, the counters
/// and what was asked to be kept.
pub struct EngineRun<const J: usize> {
    pub joints: [JointMetrics; J],
    pub quadratic_index: f64,
    pub steps: usize,
    pub rejected_steps: usize,
    pub evaluations: usize,
    /// Dense samples taken (the metrics' reads), besides the start.
    pub samples: usize,
    pub plan: StepPlan,
    /// Per joint: its signals with its link's modal coordinates.
    pub histories: [Vec<HistoryRow>; J],
    /// Final [ξ; ξ̇].
    pub final_state: Vec<f64>,
    /// (t, [ξ; ξ̇]) at every step end, when asked.
    pub step_states: Vec<(f64, Vec<f64>)>,
}

impl<const J: usize> EngineRun<J> {
    /// The run as the structure-independent metrics and trace.
    pub fn into_parts(self) -> (SlewMetrics, SlewTrace) {
        (
            SlewMetrics {
                joints: self.joints.to_vec(),
                quadratic_index: self.quadratic_index,
                steps: self.steps,
                rejected_steps: self.rejected_steps,
                evaluations: self.evaluations,
                samples: self.samples,
            },
            SlewTrace {
                plan: self.plan,
                histories: self.histories.into(),
                final_state: self.final_state,
                step_states: self.step_states,
            },
        )
    }
}

impl<const D: usize, const J: usize> Slew<'_, D, J> {
    /// The quadratic index's weights on ξ and ξ̇ from Q's diagonal over
    /// [ξ; ξ̇].
    pub fn weights(q_diag: &[f64]) -> (SVector<f64, D>, SVector<f64, D>) {
        (
            SVector::from_fn(|i, _| q_diag[i]),
            SVector::from_fn(|i, _| q_diag[D + i]),
        )
    }
}

/// The closed loop augmented with the integrals, as an ODE over N.
struct Augmented<'a, S, const D: usize, const J: usize> {
    structure: &'a S,
    slew: &'a Slew<'a, D, J>,
}

impl<S: Structure<D, J>, const D: usize, const J: usize, const N: usize> OdeSystem<N>
    for Augmented<'_, S, D, J>
{
    #[inline]
    fn rhs(&self, _t: f64, y: &SVector<f64, N>) -> SVector<f64, N> {
        let (xi, v) = split::<D, N>(y);
        let (acc, ea, rat) = self.structure.accelerations(&xi, &v);
        let mut dy = SVector::<f64, N>::zeros();
        dy.fixed_rows_mut::<D>(0).copy_from(&v);
        dy.fixed_rows_mut::<D>(D).copy_from(&acc);
        let tips = self.structure.tip_rows();
        let motors = self.structure.motors();
        let mut e = xi;
        for j in 0..J {
            let w = tips[j].dot(&xi);
            dy[2 * D + j] = w * w;
            e[j] -= self.slew.target[j];
        }
        let mut qi =
            e.component_mul(&e).dot(&self.slew.q_pos) + v.component_mul(&v).dot(&self.slew.q_vel);
        for (r, ea) in self.slew.r.iter().zip(ea) {
            qi += r * ea * ea;
        }
        dy[2 * D + J] = qi;
        for j in 0..J {
            let (n, _) = rat[j];
            let m = &motors[j];
            let motor_rate = v[j] / n;
            dy[2 * D + J + 1 + j] = ea[j] * m.current(ea[j], motor_rate);
            dy[2 * D + 2 * J + 1 + j] = motor_rate;
            dy[2 * D + 3 * J + 1 + j] = v[j] * m.np / n;
        }
        dy
    }
}

/// The exponential integrator's linear part: the closed loop at rest at
/// the target, over [ξ; ξ̇] (M = 2D).
impl<S: Structure<D, J>, const D: usize, const J: usize, const M: usize, const N: usize>
    SplitSystem<N, M> for Augmented<'_, S, D, J>
{
    fn linearisation_point(&self) -> SVector<f64, N> {
        let mut y = SVector::<f64, N>::zeros();
        for j in 0..J {
            y[j] = self.slew.target[j];
        }
        y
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

/// Every joint's signals at a state, given the joints' accelerations.
#[inline]
fn samples<S: Structure<D, J>, const D: usize, const J: usize>(
    s: &S,
    xi: &SVector<f64, D>,
    v: &SVector<f64, D>,
    acc: [f64; J],
) -> [JointSample; J] {
    let rat = s.ratios(xi);
    let ea = s.voltages(xi, v);
    let tips = s.tip_rows();
    let motors = s.motors();
    std::array::from_fn(|j| {
        let (n, dn) = rat[j];
        let m = &motors[j];
        JointSample {
            theta: xi[j],
            rate: v[j],
            tip: tips[j].dot(xi),
            ea: ea[j],
            current: m.current(ea[j], v[j] / n),
            torque: m.joint_torque(ea[j], n, dn, v[j], acc[j]),
        }
    })
}

/// Every joint's position signals at a state (θ and the tip; the motion
/// signals NaN, see `RunOptions::without_motion`).
#[inline]
fn positions<S: Structure<D, J>, const D: usize, const J: usize>(
    s: &S,
    xi: &SVector<f64, D>,
) -> [JointSample; J] {
    let tips = s.tip_rows();
    std::array::from_fn(|j| JointSample {
        theta: xi[j],
        rate: f64::NAN,
        tip: tips[j].dot(xi),
        ea: f64::NAN,
        current: f64::NAN,
        torque: f64::NAN,
    })
}

/// Integrates one slew of `structure` (M must be 2D and N 2D + 4J + 1)
/// from rest at the start, or from `init` ([ξ; ξ̇]) when given.
pub fn run<S: Structure<D, J>, const D: usize, const J: usize, const M: usize, const N: usize>(
    structure: &S,
    slew: &Slew<'_, D, J>,
    settings: &SimSettings,
    opts: RunOptions<'_>,
    init: Option<&[f64]>,
) -> Result<EngineRun<J>, SimError> {
    debug_assert_eq!(M, 2 * D);
    debug_assert_eq!(N, 2 * D + 4 * J + 1);
    let sys = Augmented { structure, slew };
    let mut dp = integrator_settings::<D, N>(settings);
    let horizon = slew.horizon;
    let t_req = slew.required_time.min(horizon);
    let motion = !opts.without_motion || opts.history;
    let mut accs: [JointAccumulator; J] = std::array::from_fn(|j| {
        let a = JointAccumulator::new(
            slew.start[j],
            slew.target[j],
            t_req,
            horizon,
            slew.joint_ranges[j],
            opts.probes.and_then(|p| p.get(j)),
            opts.ks.and_then(|k| k.get(j)),
        );
        if motion {
            a
        } else {
            a.without_motion()
        }
    });
    let mut y0 = SVector::<f64, N>::zeros();
    match init {
        Some(x) => {
            for (i, v) in x.iter().enumerate().take(2 * D) {
                y0[i] = *v;
            }
        }
        None => {
            for j in 0..J {
                y0[j] = slew.start[j];
            }
        }
    }
    let mut histories: [Vec<HistoryRow>; J] = std::array::from_fn(|_| Vec::new());
    let mut step_states = Vec::new();
    let record =
        |t: f64, xi: &SVector<f64, D>, s: &[JointSample; J], h: &mut [Vec<HistoryRow>; J]| {
            for j in 0..J {
                h[j].push(HistoryRow {
                    t,
                    theta: s[j].theta,
                    rate: s[j].rate,
                    q: structure.link_modes(j).map(|i| xi[i]).collect(),
                    tip: s[j].tip,
                    ea: s[j].ea,
                    current: s[j].current,
                    torque: s[j].torque,
                });
            }
        };
    structure.set_reference(slew.reference(0.0));
    {
        let (xi, v) = split::<D, N>(&y0);
        let s = if motion {
            let (a0, ..) = structure.accelerations(&xi, &v);
            samples(structure, &xi, &v, std::array::from_fn(|j| a0[j]))
        } else {
            positions(structure, &xi)
        };
        for j in 0..J {
            accs[j].push(0.0, &s[j]);
        }
        if opts.history {
            record(0.0, &xi, &s, &mut histories);
        }
    }
    let ns = settings.samples_per_step.max(1);
    let mut sampled = 0usize;
    let mut observe = |st: &Step<'_, N>| {
        let ns = st.samples(ns);
        sampled += ns;
        for k in 1..=ns {
            let th = k as f64 / ns as f64;
            // (An exponential step's rows are the same to the bit whether
            // mapped with its rates or without.)
            let (xi, s) = if !motion {
                let xi = st.state_rows::<D>(th, 0);
                (xi, positions(structure, &xi))
            } else if st.is_exponential() {
                let (y, acc) = st.sample::<M, J>(th, D);
                let (xi, v) = split::<D, M>(&y);
                let acc = std::array::from_fn(|j| acc[j]);
                (xi, samples(structure, &xi, &v, acc))
            } else {
                let xi = st.state_rows::<D>(th, 0);
                let v = st.state_rows::<D>(th, D);
                let acc = std::array::from_fn(|j| st.derivative_at(th, D + j));
                (xi, samples(structure, &xi, &v, acc))
            };
            let t = st.t0 + th * st.h;
            for j in 0..J {
                accs[j].push(t, &s[j]);
            }
            if opts.history {
                record(t, &xi, &s, &mut histories);
            }
        }
        if opts.step_states {
            step_states.push((st.t0 + st.h, st.y1.iter().take(2 * D).copied().collect()));
        }
    };
    let bounds = super::legs::boundaries(t_req, horizon, slew.shaper);
    let enter = |t0: f64| structure.set_reference(slew.reference(t0));
    let (yt, total, plan) = super::legs::integrate_legs::<N, M, _>(
        &sys,
        settings.integrator,
        ns,
        &mut dp,
        &bounds,
        opts.replay,
        opts.record_steps,
        y0,
        enter,
        &mut observe,
    )?;
    if yt.iter().any(|v| !v.is_finite()) {
        return Err(IntegrateError::NonFinite(horizon).into());
    }
    let motors = structure.motors();
    let joints = std::array::from_fn(|j| {
        let settled = accs[j].in_band();
        let mut m = accs[j].finish(
            horizon,
            yt[2 * D + j],
            yt[2 * D + J + 1 + j],
            yt[2 * D + 2 * J + 1 + j],
            yt[2 * D + 3 * J + 1 + j],
            settled,
        );
        // The parabolic refinement of a peak overshoots the amplifier's
        // flat top where the voltage saturates: |ea| ≤ e_max holds exactly.
        if m.peak_voltage > motors[j].e_max {
            m.peak_voltage = motors[j].e_max;
        }
        m
    });
    // A slew that blows up can stay finite to the horizon: a replay of
    // another point's DOPRI5 steps (the tiny problem's first trial) grew
    // to tip deflections of 1e16 m, and the quadrature of their squares
    // (DOPRI5's weights are not all positive) gave a tip ISE of −1e29,
    // which the optimiser took for the best point it had seen. Such
    // numbers are no metrics of the slew.
    for (j, m) in joints.iter().enumerate() {
        if !(m.tip_peak <= slew.tip_limits[j]) {
            return Err(SimError::TipBeyondLength {
                joint: j + 1,
                tip: m.tip_peak,
                length: slew.tip_limits[j],
            });
        }
        if !(m.tip_ise >= 0.0) {
            return Err(SimError::NegativeIntegral {
                integral: "tip ISE",
                value: m.tip_ise,
            });
        }
    }
    if !(yt[2 * D + J] >= 0.0) {
        return Err(SimError::NegativeIntegral {
            integral: "quadratic index",
            value: yt[2 * D + J],
        });
    }
    Ok(EngineRun {
        joints,
        quadratic_index: yt[2 * D + J],
        steps: total.accepted,
        rejected_steps: total.rejected,
        evaluations: total.evaluations,
        samples: sampled,
        plan,
        histories,
        final_state: yt.iter().take(2 * D).copied().collect(),
        step_states,
    })
}

/// Step control of a slew with D degrees of freedom (N ≥ 2D state
/// components), with the method's own controller constants. Absolute tolerances per component: the angle
/// tolerance on ξ (angles, and modal coordinates, whose size is a tip
/// deflection over φ(L) = 2); ×10 on the rates; ×0.01 on the integrals.
pub(crate) fn integrator_settings<const D: usize, const N: usize>(
    settings: &SimSettings,
) -> Control<N> {
    let a = settings.atol;
    let atol = SVector::<f64, N>::from_fn(|i, _| match i {
        i if i < D => a,
        i if i < 2 * D => a * 10.0,
        _ => a * 1e-2,
    });
    let mut dp = Control::for_method(settings.integrator, settings.rtol, atol);
    dp.max_steps = settings.max_steps;
    dp
}
