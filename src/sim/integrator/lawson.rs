//! An exponential integrator: Lawson's integrating-factor form of
//! Dormand–Prince 5(4) ([`lawson5`]).
//!
//! The first M components of the state (a structure's [ξ; ξ̇]) have a
//! linear part A — the Jacobian of their right-hand side at a fixed point
//! (for a slew: the closed loop at rest at the target, [`LinearPart`]).
//! Each step writes y = y* + exp(τA) v, where y* is the equilibrium of the
//! step's affine model f(yₙ) + A(y − yₙ), and integrates v with DOPRI5's
//! tableau: v' = exp(−τA)·(f(y) − A(y − y*)). The undamped structural modes
//! are then propagated exactly, and the step size follows only what A
//! leaves out (the gear ratio's change along the slew, saturation, the
//! quadratic integrands of the running integrals), not the highest mode's
//! period. The other components (the integrals) have no linear part and
//! are integrated as DOPRI5 would.
//!
//! The propagators exp(±cᵢhA) of DOPRI5's nodes and exp(θₖhA) of the dense
//! samples are built once per step size ([`Rungs`]); steps are kept on a
//! ladder of sizes 2^(k/4) s, so a slew builds a dozen sets instead of one
//! per step. Dense output is DOPRI5's on v, mapped through exp(θhA).

use super::expm::{expm, solve};
use super::{
    initial_step, tableau, Control, Driver, IntegrateError, IntegrateStats, OdeSystem, Propagator,
    Step, StepMode,
};
use nalgebra::{SMatrix, SVector};

/// A system whose first M components have a linear part taken at a point.
pub trait SplitSystem<const N: usize, const M: usize>: OdeSystem<N> {
    /// The state where the linear part is taken.
    fn linearisation_point(&self) -> SVector<f64, N>;
}

/// The linear part A of the first M rows (over the first M components) and
/// its inverse.
pub struct LinearPart<const M: usize> {
    pub a: SMatrix<f64, M, M>,
    a_inv: SMatrix<f64, M, M>,
}

/// Central-difference step of the Jacobian: for a linear part it is exact
/// to rounding, ε·|f|/δ ≈ 1e-10 relative; a nonlinear one is only
/// secant-approximated, which costs step size, not accuracy.
const JACOBIAN_STEP: f64 = 1e-6;

impl<const M: usize> LinearPart<M> {
    /// A at `point` by central differences (2M evaluations), or `None`
    /// when it is not finite or singular.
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
        if !a.iter().all(|v| v.is_finite()) {
            return None;
        }
        let a_inv = solve(a, SMatrix::identity())?;
        // An ill-conditioned A (a loop barely holding its position) would
        // put y* far out and the step's arithmetic into cancellation.
        if a.amax() * a_inv.amax() * (M * M) as f64 > 1e12 {
            return None;
        }
        Some(LinearPart { a, a_inv })
    }

    /// Right-hand-side evaluations [`LinearPart::at`] costs.
    pub const EVALUATIONS: usize = 2 * M;
}

/// Stage i of DOPRI5 uses the propagator of node `NODE_OF[i]` of its
/// distinct nonzero nodes 1/5, 3/10, 4/5, 8/9, 1.
const NODE_OF: [usize; 7] = [usize::MAX, 0, 1, 2, 3, 4, 4];

/// The propagators of one step size.
struct Rung<const M: usize> {
    h: u64,
    fwd: [SMatrix<f64, M, M>; 5],
    back: [SMatrix<f64, M, M>; 5],
    /// exp(k h A / s) for k = 1..s−1 (s samples per step), and A times
    /// each (the rates at the samples).
    dense: Vec<SMatrix<f64, M, M>>,
    dense_rate: Vec<SMatrix<f64, M, M>>,
    /// A exp(hA).
    end_rate: SMatrix<f64, M, M>,
}

/// The propagators of the step sizes a run has used, for one A. Built on
/// first use; a run that wanders over more than [`Rungs::CAPACITY`] sizes
/// starts afresh (the ladder makes that rare).
pub struct Rungs<const M: usize> {
    rungs: Vec<Rung<M>>,
    samples: usize,
}

impl<const M: usize> Rungs<M> {
    const CAPACITY: usize = 48;

    /// For dense output at `samples` points per step (θ = k/samples).
    pub fn new(samples: usize) -> Self {
        Rungs {
            rungs: Vec::new(),
            samples: samples.max(1),
        }
    }

    /// The rung of step h, built when new; `None` when an exponential
    /// cannot be formed (A·h not finite).
    fn get(&mut self, lin: &LinearPart<M>, h: f64) -> Option<usize> {
        let bits = h.to_bits();
        if let Some(i) = self.rungs.iter().position(|r| r.h == bits) {
            return Some(i);
        }
        if self.rungs.len() >= Self::CAPACITY {
            self.rungs.clear();
        }
        let e = |c: f64| expm(&(lin.a * (c * h)));
        // DOPRI5's nodes from two exponentials per direction: 1/5, 3/10,
        // 4/5 and 1 are multiples of 1/10 (products; ~1e-15 relative each),
        // 8/9 is not.
        let nodes = |sign: f64| -> Option<[SMatrix<f64, M, M>; 5]> {
            let tenth = e(sign / 10.0)?;
            let fifth = tenth * tenth;
            let two_fifths = fifth * fifth;
            let four_fifths = two_fifths * two_fifths;
            Some([
                fifth,
                fifth * tenth,
                four_fifths,
                e(sign * 8.0 / 9.0)?,
                four_fifths * fifth,
            ])
        };
        let fwd = nodes(1.0)?;
        let back = nodes(-1.0)?;
        let s = self.samples;
        let mut dense = Vec::with_capacity(s.saturating_sub(1));
        if s > 1 {
            let first = e(1.0 / s as f64)?;
            dense.push(first);
            for k in 1..s - 1 {
                dense.push(dense[k - 1] * first);
            }
        }
        let dense_rate = dense.iter().map(|e| lin.a * e).collect();
        self.rungs.push(Rung {
            h: bits,
            end_rate: lin.a * fwd[4],
            fwd,
            back,
            dense,
            dense_rate,
        });
        Some(self.rungs.len() - 1)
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

/// y = y* + exp(θhA) v on the first M rows, v elsewhere.
struct LawsonDense<'a, const N: usize, const M: usize> {
    lin: &'a LinearPart<M>,
    rung: &'a Rung<M>,
    h: f64,
    samples: usize,
    shift: SVector<f64, M>,
}

impl<const N: usize, const M: usize> LawsonDense<'_, N, M> {
    /// exp(θhA) and A exp(θhA): cached at the dense samples and the
    /// step's end, formed otherwise (into `scratch`).
    fn propagators<'s>(
        &'s self,
        th: f64,
        scratch: &'s mut [SMatrix<f64, M, M>; 2],
    ) -> (&'s SMatrix<f64, M, M>, &'s SMatrix<f64, M, M>) {
        let k = th * self.samples as f64;
        if k == k.round() && k >= 1.0 && (k as usize) < self.samples {
            let k = k as usize - 1;
            return (&self.rung.dense[k], &self.rung.dense_rate[k]);
        }
        if th == 1.0 {
            return (&self.rung.fwd[4], &self.rung.end_rate);
        }
        let e = if th == 0.0 {
            SMatrix::identity()
        } else {
            expm(&(self.lin.a * (th * self.h))).unwrap_or_else(|| SMatrix::repeat(f64::NAN))
        };
        *scratch = [e, self.lin.a * e];
        let [e, ae] = scratch;
        (e, ae)
    }
}

impl<const N: usize, const M: usize> Propagator<N> for LawsonDense<'_, N, M> {
    fn state(&self, th: f64, v: &SVector<f64, N>) -> SVector<f64, N> {
        let mut scratch = [SMatrix::zeros(); 2];
        let (e, _) = self.propagators(th, &mut scratch);
        let mut y = *v;
        y.fixed_rows_mut::<M>(0)
            .copy_from(&(e * v.fixed_rows::<M>(0) + self.shift));
        y
    }

    fn rate(&self, th: f64, i: usize, v: &SVector<f64, N>, dv: &SVector<f64, N>) -> f64 {
        if i >= M {
            return dv[i];
        }
        let mut scratch = [SMatrix::zeros(); 2];
        let (e, ae) = self.propagators(th, &mut scratch);
        // d/dt (y* + E v) = A E v + E v'.
        ae.row(i).dot(&v.fixed_rows::<M>(0).transpose())
            + e.row(i).dot(&dv.fixed_rows::<M>(0).transpose())
    }
}

/// The first M rows of x multiplied by P, the rest kept.
#[inline]
fn apply<const N: usize, const M: usize>(
    p: &SMatrix<f64, M, M>,
    x: &SVector<f64, N>,
) -> SVector<f64, N> {
    let mut out = *x;
    out.fixed_rows_mut::<M>(0)
        .copy_from(&(p * x.fixed_rows::<M>(0)));
    out
}

/// Σⱼ kⱼ wⱼ over the nonzero weights, in stage order.
#[inline]
fn combine<const N: usize>(k: &[SVector<f64, N>], w: &[f64]) -> SVector<f64, N> {
    let mut acc = SVector::<f64, N>::zeros();
    for (kj, &wj) in k.iter().zip(w) {
        if wj != 0.0 {
            acc += kj * wj;
        }
    }
    acc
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
        StepMode::Adaptive if settings.h0 > 0.0 => on_ladder(settings.h0.min(span)),
        StepMode::Adaptive => {
            st.evaluations += 1;
            on_ladder(initial_step(sys, settings, 5, t, &y, &f, span))
        }
    };
    let mut drv = Driver::new(mode, span, 5, 0.75, settings);
    let mut k = [SVector::<f64, N>::zeros(); 7];
    let mut rc = [SVector::<f64, N>::zeros(); 5];
    while !drv.last {
        if !drv.begin(&st, settings, t, t1, &mut h)? {
            break;
        }
        let Some(ri) = rungs.get(lin, h) else {
            return Err(IntegrateError::NonFinite(t));
        };
        let rung = &rungs.rungs[ri];
        // The equilibrium of this step's affine model: y* = yₙ − A⁻¹f(yₙ).
        let shift = y.fixed_rows::<M>(0) - lin.a_inv * f.fixed_rows::<M>(0);
        let remainder = |fy: &SVector<f64, N>, yi: &SVector<f64, N>| {
            let mut n = *fy;
            let lin_part = lin.a * (yi.fixed_rows::<M>(0) - shift);
            n.fixed_rows_mut::<M>(0)
                .copy_from(&(fy.fixed_rows::<M>(0) - lin_part));
            n
        };
        let mut u = y;
        u.fixed_rows_mut::<M>(0)
            .copy_from(&(y.fixed_rows::<M>(0) - shift));
        k[0] = remainder(&f, &y);
        let mut f_end = f;
        let mut y1 = y;
        for i in 1..7 {
            let vi = u + combine(&k[..i], tb.a[i]) * h;
            let node = NODE_OF[i];
            let mut yi = apply(&rung.fwd[node], &vi);
            let mut top = yi.fixed_rows_mut::<M>(0);
            top += shift;
            let fi = sys.rhs(t + tb.c[i] * h, &yi);
            k[i] = apply(&rung.back[node], &remainder(&fi, &yi));
            if i == 6 {
                f_end = fi;
                y1 = yi;
            }
        }
        st.evaluations += 6;
        let finite = y1.iter().all(|v| v.is_finite());
        let hh = h;
        let err = || {
            let e = apply(&rung.fwd[4], &(combine(&k, tb.e) * hh));
            settings.norm(&e, &y, &y1)
        };
        if !drv.judge(&mut st, settings, finite, err, t, &mut h)? {
            if drv.adaptive() {
                h = on_ladder(h);
            }
            continue;
        }
        // DOPRI5's dense output of v (v₁ = stage 6's input).
        let v1 = u + combine(&k[..6], tb.b) * h;
        let dv = v1 - u;
        rc[0] = u;
        rc[1] = dv;
        rc[2] = k[0] * h - dv;
        rc[3] = dv - k[6] * h - rc[2];
        rc[4] = combine(&k, tb.d[0]) * h;
        let dense = LawsonDense::<N, M> {
            lin,
            rung,
            h,
            samples: rungs.samples,
            shift,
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
        if drv.adaptive() {
            h = on_ladder(st.h_next);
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
