//! An exponential integrator: Lawson's integrating-factor form of
//! Dormand–Prince 5(4) ([`lawson5`]).
//!
//! The first M components of the state (a structure's [ξ; ξ̇]) have a
//! linear part A — the Jacobian of their right-hand side at a fixed point
//! (for a slew: the closed loop at rest at the target, [`LinearPart`]).
//! Each step writes y = yₙ + τφ₁(τA)f(yₙ) + exp(τA) w — the exact solution
//! of the step's affine model f(yₙ) + A(y − yₙ) plus a deviation w(0) = 0
//! — and integrates w with DOPRI5's tableau:
//! w' = exp(−τA)·(f(y) − f(yₙ) − A(y − yₙ)). The undamped structural modes
//! are then propagated exactly, and the step size follows only what A
//! leaves out (the gear ratio's change along the slew, saturation, the
//! quadratic integrands of the running integrals), not the highest mode's
//! period. The other components (the integrals) have no linear part and
//! are integrated as DOPRI5 would.
//!
//! The work is done in A's real modal coordinates ([`super::modal`]):
//! there exp(τA) is a set of 2×2 scaled rotations, so a stage costs two
//! products with P and P⁻¹ besides its evaluation. The rotations of
//! DOPRI5's nodes and of the dense samples are formed once per step size
//! ([`Rungs`]); steps are kept on a ladder of sizes 2^(k/4) s, so a slew
//! forms a few dozen sets instead of one per step. Dense output is
//! DOPRI5's on w, mapped through the affine solution and exp(θhA); a long
//! step takes 16 samples per period of A's fastest mode, since the maxima
//! are read at the samples, and a replay takes the samples the recorded
//! run took ([`Sampling`]). Steps are capped where exp(−τA) of a
//! fast-decaying mode would grow past 1e4 (see `LinearPart::h_cap`).

use super::modal::{Blocks, Modal};
use super::{
    combine, dense_head, initial_step, tableau, Control, Driver, IntegrateError, IntegrateStats,
    OdeSystem, Propagator, Step, StepMode,
};
use nalgebra::{SMatrix, SVector};

/// A system whose first M components have a linear part taken at a point.
pub trait SplitSystem<const N: usize, const M: usize>: OdeSystem<N> {
    /// The state where the linear part is taken.
    fn linearisation_point(&self) -> SVector<f64, N>;
}

/// The linear part A of the first M rows (over the first M components),
/// in modal form.
pub struct LinearPart<const M: usize> {
    modal: Modal<M>,
    /// The largest oscillation frequency of A (rad/s): sets the dense
    /// sampling of long steps.
    omega_max: f64,
    /// The longest step: exp(−τB) of a fast-decaying mode grows as
    /// e^{|α|τ}, and Lawson's stage values and dense output carry it (then
    /// multiplied back by e^{−|α|τ}); at most [`MAX_GROWTH`] keeps the
    /// rounding that leaves below 1e-12 of the state.
    h_cap: f64,
}

/// The largest growth e^{|α|h} a step may carry (see `LinearPart::h_cap`).
const MAX_GROWTH: f64 = 1e4;

/// Central-difference step of the Jacobian: for a linear part it is exact
/// to rounding, ε·|f|/δ ≈ 1e-10 relative; a nonlinear one is only
/// secant-approximated, which costs step size, not accuracy.
const JACOBIAN_STEP: f64 = 1e-6;

impl<const M: usize> LinearPart<M> {
    /// A at `point` by central differences (2M evaluations), or `None`
    /// when it is not finite or not diagonalisable to working precision.
    pub fn at<const N: usize, S: OdeSystem<N>>(sys: &S, point: &SVector<f64, N>) -> Option<Self> {
        let mut a = SMatrix::<f64, M, M>::zeros();
        for c in 0..M {
            let d = JACOBIAN_STEP * point[c].abs().max(1.0);
            let (mut yp, mut ym) = (*point, *point);
            yp[c] += d;
            ym[c] -= d;
            let (fp, fm) = (sys.rhs(0.0, &yp), sys.rhs(0.0, &ym));
            for r in 0..M {
                a[(r, c)] = (fp[r] - fm[r]) / (2.0 * d);
            }
        }
        let modal = Modal::of(&a)?;
        let omega_max = modal.max_frequency();
        let decay = modal.max_decay();
        let h_cap = if decay > 0.0 {
            MAX_GROWTH.ln() / decay
        } else {
            f64::INFINITY
        };
        Some(LinearPart {
            modal,
            omega_max,
            h_cap,
        })
    }

    /// Right-hand-side evaluations [`LinearPart::at`] costs.
    pub const EVALUATIONS: usize = 2 * M;
}

/// Stage i of DOPRI5 uses the propagator of node `NODE_OF[i]` of its
/// distinct nonzero nodes 1/5, 3/10, 4/5, 8/9, 1.
const NODE_OF: [usize; 7] = [usize::MAX, 0, 1, 2, 3, 4, 4];

/// The propagators of one step size at DOPRI5's nodes cᵢ and the dense
/// samples θₖ = k/s: exp(±τB) and τφ₁(τB) = (exp(τB) − I)B⁻¹.
struct Rung<const M: usize> {
    h: u64,
    fwd: [Blocks<M>; 5],
    back: [Blocks<M>; 5],
    phi: [Blocks<M>; 5],
    /// Per number of dense samples s this step size has taken (its own,
    /// [`Rungs::samples_for`], or a replayed run's): exp(θₖhB) and
    /// θₖhφ₁(θₖhB) for k = 1..s−1.
    dense: Vec<(usize, Vec<(Blocks<M>, Blocks<M>)>)>,
}

/// DOPRI5's distinct nonzero nodes.
const NODES: [f64; 5] = [1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0];

/// The propagators of the step sizes a run has used, for one A. Formed
/// on first use; a run that wanders over more than `Rungs::CAPACITY`
/// sizes starts afresh (the ladder makes that rare).
pub struct Rungs<const M: usize> {
    rungs: Vec<Rung<M>>,
    min_samples: usize,
}

/// Dense samples per period of A's fastest mode on long steps: the
/// maxima and the KS integrals are read at the samples, so a step longer
/// than the fastest mode's period must still resolve it (with 4 samples a
/// step, one_beam's circular case 3 took 20× the iterations).
const SAMPLES_PER_PERIOD: f64 = 16.0;

impl<const M: usize> Rungs<M> {
    const CAPACITY: usize = 48;

    /// For dense output at least at `samples` points per step
    /// (θ = k/s, k = 1..s).
    pub fn new(samples: usize) -> Self {
        Rungs {
            rungs: Vec::new(),
            min_samples: samples.max(1),
        }
    }

    /// Samples of a step h: the minimum, or [`SAMPLES_PER_PERIOD`] per
    /// period of the fastest mode when that is more (at most 4096).
    fn samples_for(&self, lin: &LinearPart<M>, h: f64) -> usize {
        let per_period = h * lin.omega_max / (2.0 * std::f64::consts::PI) * SAMPLES_PER_PERIOD;
        let s = if per_period.is_finite() {
            per_period.ceil().min(4096.0) as usize
        } else {
            0
        };
        s.max(self.min_samples)
    }

    /// The dense propagators of rung `ri` for s samples, formed when new.
    fn dense(&mut self, lin: &LinearPart<M>, ri: usize, s: usize) -> usize {
        let rung = &mut self.rungs[ri];
        if let Some(i) = rung.dense.iter().position(|d| d.0 == s) {
            return i;
        }
        let h = f64::from_bits(rung.h);
        let m = &lin.modal;
        rung.dense.push((
            s,
            (1..s)
                .map(|k| {
                    let tau = k as f64 * h / s as f64;
                    (m.exp(tau), m.phi1(tau))
                })
                .collect(),
        ));
        rung.dense.len() - 1
    }

    /// The rung of step h, formed when new.
    fn get(&mut self, lin: &LinearPart<M>, h: f64) -> usize {
        let bits = h.to_bits();
        if let Some(i) = self.rungs.iter().position(|r| r.h == bits) {
            return i;
        }
        if self.rungs.len() >= Self::CAPACITY {
            self.rungs.clear();
        }
        let m = &lin.modal;
        self.rungs.push(Rung {
            h: bits,
            fwd: NODES.map(|c| m.exp(c * h)),
            back: NODES.map(|c| m.exp(-c * h)),
            phi: NODES.map(|c| m.phi1(c * h)),
            dense: Vec::new(),
        });
        self.rungs.len() - 1
    }
}

/// Step sizes on the ladder 2^(k/4) s, rounded down (so the controller's
/// choice is never exceeded); sizes below 1e-12 s are left as they are.
fn on_ladder(h: f64) -> f64 {
    if !(h > 1e-12) || !h.is_finite() {
        return h;
    }
    let q = 4.0;
    let k = (q * h.log2()).floor();
    let r = (k / q).exp2();
    // log2 may round up across a rung: never return more than h.
    if r > h {
        ((k - 1.0) / q).exp2()
    } else {
        r
    }
}

/// y = yₙ + P(θhφ₁(θhB)g + exp(θhB)w) on the first M rows (w in modal
/// coordinates, g = P⁻¹f(yₙ)), w elsewhere.
struct LawsonDense<'a, const N: usize, const M: usize> {
    lin: &'a LinearPart<M>,
    rung: &'a Rung<M>,
    /// The step's dense samples and their propagators (k = 1..s−1).
    samples: usize,
    dense: &'a [(Blocks<M>, Blocks<M>)],
    h: f64,
    start: SVector<f64, M>,
    g: SVector<f64, M>,
}

impl<const N: usize, const M: usize> LawsonDense<'_, N, M> {
    /// exp(θhB) and θhφ₁(θhB): cached at the dense samples and the step's
    /// end. θ = k/s as the caller forms it need not give back k exactly
    /// (k/s·s rounds off for some k, s ≥ 22), so the sample is matched to
    /// within rounding.
    fn propagators(&self, th: f64) -> (Blocks<M>, Blocks<M>) {
        match self.cached(th) {
            Some((e, phi)) => (*e, *phi),
            None => {
                let m = &self.lin.modal;
                (m.exp(th * self.h), m.phi1(th * self.h))
            }
        }
    }

    /// [`LawsonDense::propagators`] where they are cached (by reference:
    /// a copy of the pair is 4M numbers a sample).
    #[inline]
    fn cached(&self, th: f64) -> Option<(&Blocks<M>, &Blocks<M>)> {
        let s = self.samples;
        let x = th * s as f64;
        let k = x.round();
        if (x - k).abs() <= 1e-9 && k >= 1.0 && (k as usize) < s {
            let (e, phi) = &self.dense[k as usize - 1];
            return Some((e, phi));
        }
        if th == 1.0 {
            return Some((&self.rung.fwd[4], &self.rung.phi[4]));
        }
        None
    }
}

impl<const N: usize, const M: usize> Propagator<N> for LawsonDense<'_, N, M> {
    fn samples(&self) -> usize {
        self.samples
    }

    fn rows(&self) -> usize {
        M
    }

    fn map(
        &self,
        th: f64,
        v: &[f64],
        dv: Option<&[f64]>,
        y: &mut [f64],
        at: usize,
        rates: &mut [f64],
    ) {
        let m = &self.lin.modal;
        let (e, phi) = self.propagators(th);
        let w = SVector::<f64, M>::from_column_slice(v);
        let ew = m.apply(&e, &w);
        let u = m.apply(&phi, &self.g) + ew;
        y.copy_from_slice((self.start + m.p * u).as_slice());
        if let Some(dv) = dv {
            // d/dt (τφ₁(τB)g + E w) = E g + B E w + E w'.
            let q = m.apply(&e, &(self.g + SVector::<f64, M>::from_column_slice(dv)))
                + m.apply(&m.b, &ew);
            for (r, out) in rates.iter_mut().enumerate() {
                *out = m.p.row(at + r).dot(&q.transpose());
            }
        }
    }

    fn map_head(&self, th: f64, v: &[f64], y: &mut [f64]) {
        let m = &self.lin.modal;
        let owned;
        let (e, phi) = match self.cached(th) {
            Some(c) => c,
            None => {
                owned = self.propagators(th);
                (&owned.0, &owned.1)
            }
        };
        let w = SVector::<f64, M>::from_column_slice(v);
        let u = m.apply(phi, &self.g) + m.apply(e, &w);
        // Row i of start + P u, its terms summed in column order as
        // nalgebra's product sums them (the same bits as `map`).
        for (i, out) in y.iter_mut().enumerate() {
            let mut acc = u[0] * m.p[(i, 0)];
            for j in 1..M {
                acc += u[j] * m.p[(i, j)];
            }
            *out = self.start[i] + acc;
        }
    }
}

/// P⁻¹ times the first M rows of x.
#[inline]
fn modal_rows<const N: usize, const M: usize>(
    p_inv: &SMatrix<f64, M, M>,
    x: &SVector<f64, N>,
) -> SVector<f64, M> {
    p_inv * x.fixed_rows::<M>(0)
}

/// The dense samples of each accepted step: its own (appended to the
/// record when one is given), or those a recorded run took, so that a
/// replay reads its maxima at the same points and its candidate peaks keep
/// their sample numbers (A, and with it the samples a step size would
/// take, moves with the design; a step beyond the record takes its own).
pub enum Sampling<'a> {
    Choose(Option<&'a mut Vec<u32>>),
    Replay(&'a [u32]),
}

/// Integrates from (t0, y0) to t1 with Lawson–DOPRI5 over the linear part
/// `lin` (propagators cached in `rungs`), calling `observe` on every
/// accepted step; as [`super::integrate`] otherwise (replay, recording,
/// counters). Adaptive steps lie on the ladder 2^(k/4) s except the last
/// of the span.
#[allow(clippy::too_many_arguments)] // the integrator's natural inputs
pub fn lawson5<const N: usize, const M: usize, S: OdeSystem<N>>(
    sys: &S,
    lin: &LinearPart<M>,
    rungs: &mut Rungs<M>,
    settings: &Control<N>,
    mode: StepMode<'_>,
    mut sampling: Sampling<'_>,
    t0: f64,
    t1: f64,
    y0: SVector<f64, N>,
    mut record: Option<&mut Vec<f64>>,
    mut observe: impl FnMut(&Step<'_, N>),
) -> Result<(SVector<f64, N>, IntegrateStats), IntegrateError> {
    let tb = &tableau::DOPRI5;
    let mut st = IntegrateStats::default();
    let mut t = t0;
    let mut y = y0;
    let mut f = sys.rhs(t, &y);
    st.evaluations += 1;
    let span = t1 - t0;
    let mut h = match mode {
        StepMode::Replay(_) => 0.0,
        StepMode::Adaptive if settings.h0 > 0.0 => on_ladder(settings.h0.min(span).min(lin.h_cap)),
        StepMode::Adaptive => {
            st.evaluations += 1;
            on_ladder(initial_step(sys, settings, 5, t, &y, &f, span).min(lin.h_cap))
        }
    };
    let mut drv = Driver::new(mode, span, 5, 0.75, settings);
    let mut k = [SVector::<f64, N>::zeros(); 7];
    let mut rc = [SVector::<f64, N>::zeros(); 5];
    // P⁻¹f(yₙ), carried from the last stage of the step before (FSAL).
    let mut g_start: Option<SVector<f64, M>> = None;
    while !drv.last {
        if !drv.begin(&st, settings, t, t1, &mut h)? {
            break;
        }
        let ri = rungs.get(lin, h);
        let rung = &rungs.rungs[ri];
        let m = &lin.modal;
        // In modal coordinates, g = P⁻¹f(yₙ); stage i sits at
        // uᵢ = cᵢhφ₁(cᵢhB)g + exp(cᵢhB)wᵢ, yᵢ = yₙ + P uᵢ, and its value is
        // K = exp(−cᵢhB)(P⁻¹f(yᵢ) − g − B uᵢ) (zero for an affine loop).
        let g = *g_start.get_or_insert_with(|| modal_rows(&m.p_inv, &f));
        let start = y.fixed_rows::<M>(0).into_owned();
        let mut w0 = y;
        w0.fixed_rows_mut::<M>(0).fill(0.0);
        k[0] = f;
        k[0].fixed_rows_mut::<M>(0).fill(0.0);
        let mut f_end = f;
        let mut g_end = g;
        let mut y1 = y;
        for i in 1..7 {
            let wi = w0 + combine(&k[..i], tb.a[i]) * h;
            let node = NODE_OF[i];
            let ui = m.apply(&rung.phi[node], &g)
                + m.apply(&rung.fwd[node], &wi.fixed_rows::<M>(0).into_owned());
            let mut yi = wi;
            yi.fixed_rows_mut::<M>(0).copy_from(&(start + m.p * ui));
            let fi = sys.rhs(t + tb.c[i] * h, &yi);
            let gi = modal_rows(&m.p_inv, &fi);
            let n = gi - g - m.apply(&m.b, &ui);
            k[i] = fi;
            k[i].fixed_rows_mut::<M>(0)
                .copy_from(&m.apply(&rung.back[node], &n));
            if i == 6 {
                f_end = fi;
                g_end = gi;
                y1 = yi;
            }
        }
        st.evaluations += 6;
        let finite = y1.iter().all(|v| v.is_finite());
        let hh = h;
        let err = || {
            let mut e = combine(&k, tb.e) * hh;
            let ez = m.apply(&rung.fwd[4], &e.fixed_rows::<M>(0).into_owned());
            e.fixed_rows_mut::<M>(0).copy_from(&(m.p * ez));
            settings.norm(&e, &y, &y1)
        };
        if !drv.judge(&mut st, settings, finite, err, t, &mut h)? {
            if drv.adaptive() {
                h = on_ladder(h);
            }
            continue;
        }
        // DOPRI5's dense output of w (w₁ = stage 6's input).
        let w1 = w0 + combine(&k[..6], tb.b) * h;
        dense_head(&w0, &w1, &k[0], &k[6], h, &mut rc);
        rc[4] = combine(&k, tb.d[0]) * h;
        let samples = match &mut sampling {
            Sampling::Replay(r) if st.accepted < r.len() => r[st.accepted] as usize,
            _ => rungs.samples_for(lin, h),
        };
        if let Sampling::Choose(Some(r)) = &mut sampling {
            r.push(samples as u32);
        }
        let di = rungs.dense(lin, ri, samples);
        let rung = &rungs.rungs[ri];
        let dense = LawsonDense::<N, M> {
            lin,
            rung,
            samples,
            dense: &rung.dense[di].1,
            h,
            start,
            g,
        };
        observe(&Step {
            t0: t,
            h,
            y0: &y,
            y1: &y1,
            rc: &rc,
            exp: Some(&dense),
        });
        if let Some(r) = record.as_deref_mut() {
            r.push(h);
        }
        st.accepted += 1;
        t += h;
        y = y1;
        f = f_end;
        g_start = Some(g_end);
        if drv.adaptive() {
            h = on_ladder(st.h_next.min(lin.h_cap));
        }
    }
    Ok((y, st))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector2, Vector3};

    #[test]
    fn the_ladder_rounds_down_onto_quarter_octaves() {
        for h in [1e-3, 3.7e-3, 0.02, 0.5, 1.0, 7.0] {
            let r = on_ladder(h);
            assert!(
                r <= h && r > h / 2f64.powf(0.25) * (1.0 - 1e-15),
                "{h} → {r}"
            );
            let k = 4.0 * r.log2();
            assert!((k - k.round()).abs() < 1e-9, "{h} → {r}");
            assert_eq!(on_ladder(r), r);
        }
    }

    /// A forced oscillator ẍ = −ω²x + a (ω = 300 rad/s) with its energy
    /// integral as a third state: affine, so the structural part is
    /// propagated exactly whatever the step; DOPRI5 would need steps of
    /// ~1/ω.
    struct Forced;
    const W: f64 = 300.0;
    impl OdeSystem<3> for Forced {
        fn rhs(&self, _t: f64, y: &Vector3<f64>) -> Vector3<f64> {
            Vector3::new(y[1], -W * W * y[0] + 5.0, y[0] * y[0])
        }
    }
    impl SplitSystem<3, 2> for Forced {
        fn linearisation_point(&self) -> Vector3<f64> {
            Vector3::zeros()
        }
    }

    #[test]
    fn an_affine_oscillator_is_propagated_exactly_in_few_steps() {
        let lin = LinearPart::<2>::at(&Forced, &Forced.linearisation_point()).unwrap();
        let mut rungs = Rungs::new(4);
        let c = Control::new(1e-10, Vector3::new(1e-12, 1e-10, 1e-14));
        let x0 = 1e-3;
        let exact = |t: f64| {
            let xs = 5.0 / (W * W);
            xs + (x0 - xs) * (W * t).cos()
        };
        let mut worst: f64 = 0.0;
        let (y, st) = lawson5(
            &Forced,
            &lin,
            &mut rungs,
            &c,
            StepMode::Adaptive,
            Sampling::Choose(None),
            0.0,
            2.0,
            Vector3::new(x0, 0.0, 0.0),
            None,
            |s| {
                for j in 1..=4 {
                    let th = j as f64 / 4.0;
                    worst = worst.max((s.state(th)[0] - exact(s.t0 + th * s.h)).abs());
                }
            },
        )
        .unwrap();
        assert!((y[0] - exact(2.0)).abs() < 1e-12, "{}", y[0] - exact(2.0));
        assert!(worst < 1e-12, "dense output error {worst:e}");
        // ∫x² over 2 s, in closed form.
        let xs = 5.0 / (W * W);
        let a = x0 - xs;
        let t = 2.0;
        let integral = xs * xs * t
            + 2.0 * xs * a * (W * t).sin() / W
            + a * a * (t / 2.0 + (2.0 * W * t).sin() / (4.0 * W));
        // The integral's global error: rtol 1e-10 per step over the run.
        assert!(
            ((y[2] - integral) / integral).abs() < 1e-7,
            "{} vs {integral}",
            y[2]
        );
        // The integrand oscillates at 2ω, so the integral still sets the
        // steps; the structural rows alone would take one.
        assert!(st.accepted < 2000, "{} steps", st.accepted);
    }

    /// Every dense sample θ = k/s the engine forms finds its cached
    /// propagators, also where k/s·s rounds off k (first at k = 15,
    /// s = 22): a miss would recompute exp(θhB) and φ₁ per sample.
    #[test]
    fn dense_samples_find_their_cached_propagators() {
        let lin = LinearPart::<2>::at(&Forced, &Forced.linearisation_point()).unwrap();
        let mut misses = 0;
        for s in 1..=64 {
            let mut rungs = Rungs::new(s);
            let h = 1e-3; // short: the minimum sets the samples
            let i = rungs.get(&lin, h);
            assert_eq!(rungs.samples_for(&lin, h), s);
            let di = rungs.dense(&lin, i, s);
            let rung = &rungs.rungs[i];
            let dense = LawsonDense::<3, 2> {
                lin: &lin,
                rung,
                samples: s,
                dense: &rung.dense[di].1,
                h,
                start: SVector::zeros(),
                g: SVector::zeros(),
            };
            for k in 1..s {
                let th = k as f64 / s as f64;
                if dense.propagators(th) != rung.dense[di].1[k - 1] {
                    misses += 1;
                }
            }
        }
        assert_eq!(misses, 0);
    }

    /// A free body under drag and a constant force, ẋ = v, v̇ = −cv + a:
    /// the linear part is singular (eigenvalue 0, no equilibrium), which
    /// the affine step τφ₁(τA)f takes without an inverse. Exact to 1e-12
    /// in one step of 3 s.
    struct Drag;
    impl OdeSystem<2> for Drag {
        fn rhs(&self, _t: f64, y: &Vector2<f64>) -> Vector2<f64> {
            Vector2::new(y[1], -0.5 * y[1] + 2.0)
        }
    }

    #[test]
    fn a_singular_linear_part_is_propagated_exactly() {
        let lin = LinearPart::<2>::at(&Drag, &Vector2::zeros()).unwrap();
        let mut rungs = Rungs::new(4);
        let c = Control::new(1e-10, Vector2::repeat(1e-12));
        let (y, st) = lawson5(
            &Drag,
            &lin,
            &mut rungs,
            &c,
            StepMode::Replay(&[3.0]),
            Sampling::Choose(None),
            0.0,
            3.0,
            Vector2::new(0.0, 1.0),
            None,
            |_| {},
        )
        .unwrap();
        // v = 4 + (1 − 4)e^{−t/2}, x = 4t − 6(1 − e^{−t/2}).
        let e = (-1.5f64).exp();
        assert_eq!(st.accepted, 1);
        assert!((y[1] - (4.0 - 3.0 * e)).abs() < 1e-12, "{}", y[1]);
        assert!((y[0] - (12.0 - 6.0 * (1.0 - e))).abs() < 1e-12, "{}", y[0]);
    }

    /// Halving the step on a nonlinear problem (Van der Pol, μ = 1, with
    /// the linear part taken away from the path) divides the error by
    /// 2⁵ = 32 (±25 %).
    struct Vdp;
    impl OdeSystem<2> for Vdp {
        fn rhs(&self, _t: f64, y: &Vector2<f64>) -> Vector2<f64> {
            Vector2::new(y[1], (1.0 - y[0] * y[0]) * y[1] - y[0])
        }
    }

    #[test]
    fn it_is_fifth_order_on_a_nonlinear_problem() {
        let lin = LinearPart::<2>::at(&Vdp, &Vector2::new(0.3, 0.0)).unwrap();
        let reference = super::super::integrate::<2, super::super::Dp8, _>(
            &Vdp,
            &Control::new(1e-14, Vector2::repeat(1e-16)),
            StepMode::Adaptive,
            0.0,
            1.0,
            Vector2::new(2.0, 0.0),
            None,
            |_| {},
        )
        .unwrap()
        .0;
        let err = |n: usize| {
            let mut rungs = Rungs::new(1);
            let hs = vec![1.0 / n as f64; n];
            let c = Control::new(1e-6, Vector2::repeat(1e-6));
            let (y, _) = lawson5(
                &Vdp,
                &lin,
                &mut rungs,
                &c,
                StepMode::Replay(&hs),
                Sampling::Choose(None),
                0.0,
                1.0,
                Vector2::new(2.0, 0.0),
                None,
                |_| {},
            )
            .unwrap();
            (y - reference).norm()
        };
        // 40 → 80 steps: past the pre-asymptotic range (10 → 20 gives 69)
        // and before rounding (errors 1.5e-10 → 4.4e-12).
        let ratio = err(40) / err(80);
        assert!((ratio / 32.0 - 1.0).abs() < 0.25, "ratio {ratio}");
    }
}

#[cfg(test)]
mod sampling_tests {
    use super::*;
    use nalgebra::Vector2;

    /// An undamped oscillator at ω: linear, so steps grow long and the
    /// samples per step follow ω.
    struct Osc(f64);
    impl OdeSystem<2> for Osc {
        fn rhs(&self, _t: f64, y: &Vector2<f64>) -> Vector2<f64> {
            Vector2::new(y[1], -self.0 * self.0 * y[0])
        }
    }

    /// (steps, recorded samples, samples the observer saw per step).
    fn run(w: f64, replay: Option<(&[f64], &[u32])>) -> (Vec<f64>, Vec<u32>, Vec<u32>) {
        let sys = Osc(w);
        let lin = LinearPart::<2>::at(&sys, &Vector2::zeros()).unwrap();
        let mut rungs = Rungs::new(4);
        let c = Control::new(1e-7, Vector2::repeat(1e-9));
        let (mut steps, mut samples, mut seen) = (Vec::new(), Vec::new(), Vec::new());
        let (mode, sampling) = match replay {
            Some((h, s)) => (StepMode::Replay(h), Sampling::Replay(s)),
            None => (StepMode::Adaptive, Sampling::Choose(Some(&mut samples))),
        };
        lawson5(
            &sys,
            &lin,
            &mut rungs,
            &c,
            mode,
            sampling,
            0.0,
            2.0,
            Vector2::new(1.0, 0.0),
            Some(&mut steps),
            |s| seen.push(s.samples(0) as u32),
        )
        .unwrap();
        (steps, samples, seen)
    }

    /// A replay on another A (a perturbed design) reads its maxima at the
    /// recorded run's samples, not at those its own A would take.
    #[test]
    fn a_replay_takes_the_recorded_samples() {
        let (steps, samples, seen) = run(300.0, None);
        assert_eq!(seen, samples);
        let (_, none, replayed) = run(330.0, Some((&steps, &samples)));
        assert!(none.is_empty(), "a replay records nothing");
        assert_eq!(replayed, samples);
        let (_, _, own) = run(330.0, Some((&steps, &[])));
        assert_ne!(own, samples, "the test needs A's own samples to differ");
    }
}
