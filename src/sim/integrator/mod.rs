//! Explicit Runge–Kutta pairs behind one trait ([`Pair`]: tableau, error
//! estimate, dense output), their coefficients as data
//! ([`tableau`]), one driver with Hairer's PI step control ([`integrate`])
//! on fixed-size `SVector`s (no allocation per step): Dormand–Prince 5(4)
//! with 4th-order dense output and DOP853 with 7th-order dense output; plus
//! a classic fixed-step RK4 for reference; and an exponential integrator
//! ([`lawson`]: Lawson–DOPRI5 over a linear part, in its real modal form
//! [`modal`]) driven by the same step logic (`Driver`).
//! A "replay" mode re-runs a recorded step
//! sequence without error control, so that finite differences through a
//! simulation see a smooth function of the parameters (the adaptive step
//! choice is otherwise a source of noise: a fresh step sequence moves the
//! maxima by ~1e-4 of their limits).

pub mod lawson;
pub mod modal;
pub mod tableau;

use nalgebra::SVector;

/// A first-order system ẏ = f(t, y).
pub trait OdeSystem<const N: usize> {
    fn rhs(&self, t: f64, y: &SVector<f64, N>) -> SVector<f64, N>;
}

/// How an exponential step maps its polynomial v(θ) to the state on the
/// first M components, the ones its linear part acts on (see [`lawson`]);
/// the others are v(θ) itself.
pub trait Propagator<const N: usize> {
    /// The dense samples this step asks for (θ = k/s, k = 1..s).
    fn samples(&self) -> usize;
    /// M: the components the linear part acts on.
    fn rows(&self) -> usize;
    /// y(θ) on the first M components from v(θ)'s (both slices of length
    /// M), and, when `dv` (dv/dt(θ) on the first M) is given, components
    /// [at, at + rates.len()) of dy/dt (all below M) into `rates`.
    fn map(
        &self,
        th: f64,
        v: &[f64],
        dv: Option<&[f64]>,
        y: &mut [f64],
        at: usize,
        rates: &mut [f64],
    );
    /// Components [0, y.len()) of y(θ) (y.len() at most the linear part's
    /// M rows) from v(θ)'s first M
    /// (`v`): the same numbers as those rows of [`Propagator::map`], the
    /// others not formed (a scoring slew reads the positions alone).
    fn map_head(&self, th: f64, v: &[f64], y: &mut [f64]);
}

/// Why an integration stopped early.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum IntegrateError {
    #[error("state became non-finite at t = {0:.6} s")]
    NonFinite(f64),
    #[error("step size underflow at t = {0:.6} s")]
    StepUnderflow(f64),
    #[error("more than {0} steps")]
    MaxSteps(usize),
}

/// The integrators available (MODEL.md §6): two explicit Runge–Kutta
/// pairs and an exponential one.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Dormand–Prince 5(4), 4th-order dense output: cheap per step.
    #[default]
    Dopri5,
    /// Dormand–Prince 8(5,3), 7th-order dense output: fewer steps at tight
    /// tolerances.
    Dop853,
    /// Lawson (integrating-factor) DOPRI5 over the closed loop's linear
    /// part at the target ([`lawson`]): the structural modes exactly, so
    /// the steps follow the slew, not the highest mode.
    Lawson5,
}

impl Method {
    /// Dense samples per step for the maxima: DOP853's steps are ~3×
    /// DOPRI5's at the same tolerance, so it samples twice as often per
    /// step to keep the maxima (parabolic refinement) and their smoothness
    /// in the design variables as they were.
    pub fn samples_per_step(self) -> usize {
        match self {
            Method::Dopri5 => 4,
            Method::Dop853 => 8,
            Method::Lawson5 => 4,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Method::Dopri5 => "dopri5",
            Method::Dop853 => "dop853",
            Method::Lawson5 => "lawson5",
        }
    }
}

/// Step control settings. [`Control::new`] gives Hairer's DOPRI5
/// constants, [`Control::for_method`] each method's own.
#[derive(Clone, Debug)]
pub struct Control<const N: usize> {
    pub rtol: f64,
    /// Absolute tolerance per component.
    pub atol: SVector<f64, N>,
    pub max_steps: usize,
    /// Initial step (0: chosen by Hairer's estimate).
    pub h0: f64,
    /// Largest step (s).
    pub h_max: f64,
    /// Safety factor, step-ratio limits [fac_min, fac_max], PI exponent β
    /// (DOPRI5: 0.9, [0.2, 10], 0.04; DOP853: 0.9, [0.333, 6], 0).
    pub safety: f64,
    pub fac_min: f64,
    pub fac_max: f64,
    pub beta: f64,
}

impl<const N: usize> Control<N> {
    pub fn new(rtol: f64, atol: SVector<f64, N>) -> Self {
        Control {
            rtol,
            atol,
            max_steps: 200_000,
            h0: 0.0,
            h_max: f64::INFINITY,
            safety: 0.9,
            fac_min: 0.2,
            fac_max: 10.0,
            beta: 0.04,
        }
    }

    /// The method's published defaults.
    pub fn for_method(method: Method, rtol: f64, atol: SVector<f64, N>) -> Self {
        let c = Control::new(rtol, atol);
        match method {
            Method::Dopri5 | Method::Lawson5 => c,
            Method::Dop853 => Control {
                fac_min: 0.333,
                fac_max: 6.0,
                beta: 0.0,
                ..c
            },
        }
    }

    /// Weighted RMS of `err` (Hairer's norm: atol + rtol·max(|y0|, |y1|)).
    fn norm(&self, err: &SVector<f64, N>, y0: &SVector<f64, N>, y1: &SVector<f64, N>) -> f64 {
        (self.sums([err], y0, y1)[0] / N as f64).sqrt()
    }

    /// Σ (errᵢ/scᵢ)² for several error vectors at once.
    fn sums<const K: usize>(
        &self,
        errs: [&SVector<f64, N>; K],
        y0: &SVector<f64, N>,
        y1: &SVector<f64, N>,
    ) -> [f64; K] {
        let mut acc = [0.0; K];
        for i in 0..N {
            let sc = self.atol[i] + self.rtol * y0[i].abs().max(y1[i].abs());
            for (a, e) in acc.iter_mut().zip(errs) {
                let r = e[i] / sc;
                *a += r * r;
            }
        }
        acc
    }
}

/// How steps are chosen.
#[derive(Clone, Copy, Debug)]
pub enum StepMode<'a> {
    /// Error-controlled steps.
    Adaptive,
    /// Re-use a recorded step sequence (no error control).
    Replay(&'a [f64]),
}

/// Counters of one integration.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct IntegrateStats {
    pub accepted: usize,
    pub rejected: usize,
    pub evaluations: usize,
    /// Step size proposed for a continuation.
    pub h_next: f64,
}

/// An accepted step with its dense output: y(t0 + θh) =
/// r₀ + θ(r₁ + (1−θ)(r₂ + θ(r₃ + (1−θ)(r₄ + …)))), the form of Hairer's
/// contd5 (5 coefficients) and contd8 (8 coefficients).
pub struct Step<'a, const N: usize> {
    pub t0: f64,
    pub h: f64,
    pub y0: &'a SVector<f64, N>,
    pub y1: &'a SVector<f64, N>,
    rc: &'a [SVector<f64, N>],
    /// An exponential step: the polynomial is v(θ), mapped to y(θ) by this.
    pub(crate) exp: Option<&'a dyn Propagator<N>>,
}

impl<const N: usize> Step<'_, N> {
    /// y(t0 + θh), θ ∈ [0, 1].
    #[inline]
    pub fn state(&self, th: f64) -> SVector<f64, N> {
        self.state_rows::<N>(th, 0)
    }

    /// Components [at, at + M) of y(t0 + θh) (cheaper than the whole state).
    #[inline]
    pub fn state_rows<const M: usize>(&self, th: f64, at: usize) -> SVector<f64, M> {
        if let Some(p) = self.exp {
            let m = p.rows();
            if at + M <= m {
                // Rows of the linear part alone: v on its M rows, and only
                // the rows asked for mapped.
                let mut v = [0.0; N];
                self.poly_into(th, &mut v[..m]);
                let mut y = [0.0; N];
                p.map_head(th, &v[..m], &mut y[..at + M]);
                return SVector::<f64, M>::from_column_slice(&y[at..at + M]);
            }
            let mut y = self.poly_rows::<N>(th, 0);
            let v = y;
            let m = p.rows();
            p.map(
                th,
                &v.as_slice()[..m],
                None,
                &mut y.as_mut_slice()[..m],
                0,
                &mut [],
            );
            return y.fixed_rows::<M>(at).into_owned();
        }
        self.poly_rows::<M>(th, at)
    }

    /// Whether this is an exponential step (whose [`Step::sample`] is
    /// cheaper than separate rows and derivatives).
    pub fn is_exponential(&self) -> bool {
        self.exp.is_some()
    }

    /// The dense samples an exponential step asks for (its steps can span
    /// many periods of the fastest mode), else `default`.
    pub fn samples(&self, default: usize) -> usize {
        self.exp.map_or(default, |p| p.samples())
    }

    /// The first K components of y at θ and components [at, at + R) of
    /// dy/dt (at + R ≤ K), in one pass; an exponential step needs K equal
    /// to its linear part's M.
    pub fn sample<const K: usize, const R: usize>(
        &self,
        th: f64,
        at: usize,
    ) -> (SVector<f64, K>, SVector<f64, R>) {
        debug_assert!(at + R <= K);
        let v = self.poly_rows::<K>(th, 0);
        let dv = self.poly_derivative_rows::<K>(th);
        match self.exp {
            Some(p) => {
                debug_assert_eq!(p.rows(), K);
                let (mut y, mut rates) = (SVector::<f64, K>::zeros(), SVector::<f64, R>::zeros());
                p.map(
                    th,
                    v.as_slice(),
                    Some(dv.as_slice()),
                    y.as_mut_slice(),
                    at,
                    rates.as_mut_slice(),
                );
                (y, rates)
            }
            None => (v, dv.fixed_rows::<R>(at).into_owned()),
        }
    }

    /// Components [0, out.len()) of the polynomial at θ: the arithmetic
    /// of [`Step::poly_rows`] at a length known at run time.
    #[inline]
    fn poly_into(&self, th: f64, out: &mut [f64]) {
        let th1 = 1.0 - th;
        let last = self.rc.len() - 1;
        out.copy_from_slice(&self.rc[last].as_slice()[..out.len()]);
        for k in (0..last).rev() {
            let m = if k % 2 == 0 { th } else { th1 };
            for (a, ri) in out.iter_mut().zip(self.rc[k].as_slice()) {
                *a = ri + *a * m;
            }
        }
    }

    #[inline]
    fn poly_rows<const M: usize>(&self, th: f64, at: usize) -> SVector<f64, M> {
        let th1 = 1.0 - th;
        let last = self.rc.len() - 1;
        let mut acc = SVector::<f64, M>::from_column_slice(&self.rc[last].as_slice()[at..at + M]);
        for k in (0..last).rev() {
            let m = if k % 2 == 0 { th } else { th1 };
            let r = &self.rc[k].as_slice()[at..at + M];
            // In place (no temporaries): the same arithmetic as r + acc·m.
            for (a, ri) in acc.iter_mut().zip(r) {
                *a = ri + *a * m;
            }
        }
        acc
    }

    /// Components [0, K) of dy/dt of the polynomial at θ (as
    /// `poly_derivative_at`, row by row).
    #[inline]
    fn poly_derivative_rows<const K: usize>(&self, th: f64) -> SVector<f64, K> {
        let th1 = 1.0 - th;
        let mut out = SVector::<f64, K>::zeros();
        if let [_, b, c, d, e] = self.rc {
            for (i, o) in out.iter_mut().enumerate() {
                let p = c[i] + (d[i] + e[i] * th1) * th;
                let dp = d[i] + e[i] * (th1 - th);
                *o = (b[i] + p * th1 + (dp * th1 - p) * th) / self.h;
            }
            return out;
        }
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.poly_derivative_at(th, i);
        }
        out
    }

    /// Component i of dy/dt of the dense output at θ.
    #[inline]
    pub fn derivative_at(&self, th: f64, i: usize) -> f64 {
        if let Some(p) = self.exp {
            let m = p.rows();
            if i < m {
                let v = self.poly_rows::<N>(th, 0);
                let dv = self.poly_derivative_rows::<N>(th);
                let (mut y, mut rate) = (v, [0.0]);
                p.map(
                    th,
                    &v.as_slice()[..m],
                    Some(&dv.as_slice()[..m]),
                    &mut y.as_mut_slice()[..m],
                    i,
                    &mut rate,
                );
                return rate[0];
            }
        }
        self.poly_derivative_at(th, i)
    }

    #[inline]
    fn poly_derivative_at(&self, th: f64, i: usize) -> f64 {
        let th1 = 1.0 - th;
        if let [_, b, c, d, e] = self.rc {
            // DOPRI5's form, kept as it always was (results stay bit-identical).
            let p = c[i] + (d[i] + e[i] * th1) * th;
            let dp = d[i] + e[i] * (th1 - th);
            return (b[i] + p * th1 + (dp * th1 - p) * th) / self.h;
        }
        // Pₖ = rₖ + mₖPₖ₊₁ with mₖ = θ (k even) or 1 − θ (k odd):
        // Pₖ′ = ±Pₖ₊₁ + mₖPₖ₊₁′, from the innermost coefficient out.
        let last = self.rc.len() - 1;
        let (mut p, mut dp) = (self.rc[last][i], 0.0);
        for k in (0..last).rev() {
            let (m, sign) = if k % 2 == 0 { (th, 1.0) } else { (th1, -1.0) };
            dp = sign * p + m * dp;
            p = self.rc[k][i] + m * p;
        }
        dp / self.h
    }

    /// dy/dt of the dense output at θ (equal to f at both step ends).
    pub fn derivative(&self, th: f64) -> SVector<f64, N> {
        SVector::from_fn(|i, _| self.derivative_at(th, i))
    }
}

/// Σⱼ kⱼ wⱼ over the nonzero weights, accumulated in stage order.
#[inline]
fn combine<const N: usize>(k: &[SVector<f64, N>], w: &[f64]) -> SVector<f64, N> {
    let mut terms = k.iter().zip(w).filter(|(_, &wj)| wj != 0.0);
    let Some((k0, &w0)) = terms.next() else {
        return SVector::zeros();
    };
    let mut acc = k0 * w0;
    for (kj, &wj) in terms {
        acc += kj * wj;
    }
    acc
}

/// The input of a stage: y + h Σⱼ aⱼ kⱼ.
#[inline]
fn stage_input<const N: usize>(
    y: &SVector<f64, N>,
    k: &[SVector<f64, N>],
    row: &[f64],
    h: f64,
) -> SVector<f64, N> {
    if let [a] = row {
        return y + k[0] * (a * h);
    }
    y + combine(k, row) * h
}

/// Stage values of a step (16: DOP853's 12 + end derivative + 3 dense).
type Stages<const N: usize> = [SVector<f64, N>; 16];

/// A Runge–Kutta pair with dense output, driven by [`integrate`]: its
/// tableau, where the solution row and the end derivative sit, and the two
/// things that differ between pairs — the error estimate and the dense
/// output's higher coefficients.
pub trait Pair {
    const TABLEAU: &'static tableau::Tableau;
    /// Order of the propagated solution (sets the step-size exponents).
    const ORDER: i32;
    /// Row `a[STAGES]` is the solution's weights; stage STAGES is
    /// f(t + h, y₁).
    const STAGES: usize;
    /// Whether the error estimate uses f(t + h, y₁) (first same as last),
    /// so the trial evaluates it.
    const END_IN_TRIAL: bool;
    /// Extra stages of the dense output (rows after STAGES).
    const DENSE_STAGES: usize;
    /// Coefficient vectors of the dense output.
    const DENSE: usize;
    /// Exponent of err in the step-size factor: 1/q − β·`BETA_SHARE`.
    const BETA_SHARE: f64;
    /// The scaled error of a trial (≤ 1 accepts).
    fn error<const N: usize>(
        k: &Stages<N>,
        c: &Control<N>,
        y: &SVector<f64, N>,
        y1: &SVector<f64, N>,
        h: f64,
    ) -> f64;
    /// The dense output's coefficients after the first four.
    fn dense_tail<const N: usize>(k: &Stages<N>, h: f64, rc: &mut [SVector<f64, N>]);
}

/// Dormand–Prince 5(4) ([`tableau::DOPRI5`]).
pub struct Dp5;

impl Pair for Dp5 {
    const TABLEAU: &'static tableau::Tableau = &tableau::DOPRI5;
    const ORDER: i32 = 5;
    const STAGES: usize = 6;
    const END_IN_TRIAL: bool = true;
    const DENSE_STAGES: usize = 0;
    const DENSE: usize = 5;
    const BETA_SHARE: f64 = 0.75;
    #[inline]
    fn error<const N: usize>(
        k: &Stages<N>,
        c: &Control<N>,
        y: &SVector<f64, N>,
        y1: &SVector<f64, N>,
        h: f64,
    ) -> f64 {
        let e = combine(&k[..7], tableau::DOPRI5.e) * h;
        c.norm(&e, y, y1)
    }
    #[inline]
    fn dense_tail<const N: usize>(k: &Stages<N>, h: f64, rc: &mut [SVector<f64, N>]) {
        rc[0] = combine(&k[..7], tableau::DOPRI5.d[0]) * h;
    }
}

/// DOP853 ([`tableau::DOP853`]): 12 stages per trial, the end derivative,
/// 3 more stages for the 7th-order dense output; the error blends its
/// 5th- and 3rd-order estimates (Hairer's dop853).
pub struct Dp8;

impl Pair for Dp8 {
    const TABLEAU: &'static tableau::Tableau = &tableau::DOP853;
    const ORDER: i32 = 8;
    const STAGES: usize = 12;
    const END_IN_TRIAL: bool = false;
    const DENSE_STAGES: usize = 3;
    const DENSE: usize = 8;
    const BETA_SHARE: f64 = 0.2;
    #[inline]
    fn error<const N: usize>(
        k: &Stages<N>,
        c: &Control<N>,
        y: &SVector<f64, N>,
        y1: &SVector<f64, N>,
        h: f64,
    ) -> f64 {
        let e = &tableau::DOP853.e;
        let err5 = combine(&k[..12], &e[..12]);
        let err3 =
            combine(&k[..12], tableau::DOP853.b) - (k[0] * e[12] + k[8] * e[13] + k[11] * e[14]);
        let [s5, s3] = c.sums([&err5, &err3], y, y1);
        let deno = s5 + 0.01 * s3;
        let deno = if deno > 0.0 { deno } else { 1.0 };
        h.abs() * s5 * (1.0 / (N as f64 * deno)).sqrt()
    }
    #[inline]
    fn dense_tail<const N: usize>(k: &Stages<N>, h: f64, rc: &mut [SVector<f64, N>]) {
        for (r, d) in rc.iter_mut().zip(tableau::DOP853.d) {
            *r = combine(k, d) * h;
        }
    }
}

/// A trial step of size h from (t, y), k[0] = f(t, y): fills the stages
/// and returns y₁.
#[inline]
fn trial<const N: usize, P: Pair, S: OdeSystem<N>>(
    sys: &S,
    k: &mut Stages<N>,
    t: f64,
    y: &SVector<f64, N>,
    h: f64,
) -> SVector<f64, N> {
    let tb = P::TABLEAU;
    for i in 1..P::STAGES {
        let yi = stage_input(y, &k[..i], tb.a[i], h);
        k[i] = sys.rhs(t + tb.c[i] * h, &yi);
    }
    let y1 = stage_input(y, &k[..P::STAGES], tb.a[P::STAGES], h);
    if P::END_IN_TRIAL {
        k[P::STAGES] = sys.rhs(t + h, &y1);
    }
    y1
}

/// The dense output of an accepted step (the extra stages first).
#[inline]
fn dense<const N: usize, P: Pair, S: OdeSystem<N>>(
    sys: &S,
    k: &mut Stages<N>,
    t: f64,
    h: f64,
    y: &SVector<f64, N>,
    y1: &SVector<f64, N>,
    rc: &mut [SVector<f64, N>],
) {
    let tb = P::TABLEAU;
    for i in P::STAGES + 1..P::STAGES + 1 + P::DENSE_STAGES {
        let yi = stage_input(y, &k[..i], tb.a[i], h);
        k[i] = sys.rhs(t + tb.c[i] * h, &yi);
    }
    dense_head(y, y1, &k[0], &k[P::STAGES], h, rc);
    P::dense_tail(k, h, &mut rc[4..]);
}

/// The first four coefficients of a Dormand–Prince dense output, from the
/// step's ends and their derivatives k₀, k_end (Hermite's part; the pair's
/// own coefficients follow).
#[inline]
pub(crate) fn dense_head<const N: usize>(
    y: &SVector<f64, N>,
    y1: &SVector<f64, N>,
    k0: &SVector<f64, N>,
    k_end: &SVector<f64, N>,
    h: f64,
    rc: &mut [SVector<f64, N>],
) {
    let dy = y1 - y;
    rc[0] = *y;
    rc[1] = dy;
    rc[2] = k0 * h - dy;
    rc[3] = dy - k_end * h - rc[2];
}

/// Hairer's starting step estimate for a method of the given order.
fn initial_step<const N: usize, S: OdeSystem<N>>(
    sys: &S,
    s: &Control<N>,
    order: i32,
    t: f64,
    y: &SVector<f64, N>,
    f: &SVector<f64, N>,
    span: f64,
) -> f64 {
    let sc = SVector::<f64, N>::from_fn(|i, _| s.atol[i] + s.rtol * y[i].abs());
    let d0 = (y.component_div(&sc).norm_squared() / N as f64).sqrt();
    let d1 = (f.component_div(&sc).norm_squared() / N as f64).sqrt();
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    let h0 = h0.min(span);
    let y1 = y + f * h0;
    let f1 = sys.rhs(t + h0, &y1);
    let d2 = ((f1 - f).component_div(&sc).norm_squared() / N as f64).sqrt() / h0;
    let h1 = if d1.max(d2) <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / d1.max(d2)).powf(1.0 / order as f64)
    };
    (100.0 * h0).min(h1).min(span).min(s.h_max)
}

/// Dormand–Prince 5(4) from (t0, y0) to t1 (see [`integrate`]).
#[allow(clippy::too_many_arguments)] // the integrator's natural inputs
pub fn dopri5<const N: usize, S: OdeSystem<N>>(
    sys: &S,
    settings: &Control<N>,
    mode: StepMode<'_>,
    t0: f64,
    t1: f64,
    y0: SVector<f64, N>,
    record: Option<&mut Vec<f64>>,
    observe: impl FnMut(&Step<'_, N>),
) -> Result<(SVector<f64, N>, IntegrateStats), IntegrateError> {
    integrate::<N, Dp5, S>(sys, settings, mode, t0, t1, y0, record, observe)
}

/// The step-size logic every adaptive method shares: the replayed or
/// controlled step of each trial, the last step of the span, and Hairer's
/// PI controller judging a trial's scaled error.
pub(crate) struct Driver<'a> {
    mode: StepMode<'a>,
    replay_idx: usize,
    replay_scale: f64,
    facold: f64,
    expo1: f64,
    /// This trial ends the span.
    pub last: bool,
}

impl<'a> Driver<'a> {
    /// `order` of the propagated solution, `beta_share` of the PI exponent.
    pub fn new<const N: usize>(
        mode: StepMode<'a>,
        span: f64,
        order: i32,
        beta_share: f64,
        settings: &Control<N>,
    ) -> Self {
        // A replayed sequence is stretched to a span that moved (a leg whose
        // end depends on the design, as the shaped reference's switch times
        // do), so every step moves smoothly with it; a span equal to the
        // recorded one to round-off replays the steps as recorded.
        let replay_scale = match mode {
            StepMode::Replay(hs) => {
                let recorded: f64 = hs.iter().sum();
                if recorded > 0.0 && (recorded - span).abs() > 1e-12 * span.abs().max(1.0) {
                    span / recorded
                } else {
                    1.0
                }
            }
            StepMode::Adaptive => 1.0,
        };
        Driver {
            mode,
            replay_idx: 0,
            replay_scale,
            facold: 1e-4,
            expo1: 1.0 / order as f64 - settings.beta * beta_share,
            last: false,
        }
    }

    pub fn adaptive(&self) -> bool {
        matches!(self.mode, StepMode::Adaptive)
    }

    /// Sets this trial's h (the replayed one, or the last to t1); `false`
    /// when the span is done.
    pub fn begin<const N: usize>(
        &mut self,
        st: &IntegrateStats,
        settings: &Control<N>,
        t: f64,
        t1: f64,
        h: &mut f64,
    ) -> Result<bool, IntegrateError> {
        if st.accepted + st.rejected >= settings.max_steps {
            return Err(IntegrateError::MaxSteps(settings.max_steps));
        }
        if let StepMode::Replay(hs) = self.mode {
            *h = hs
                .get(self.replay_idx)
                .map_or(t1 - t, |h| h * self.replay_scale);
            self.replay_idx += 1;
        }
        if t + 1.01 * *h >= t1
            || (matches!(self.mode, StepMode::Replay(hs) if self.replay_idx >= hs.len()))
        {
            *h = t1 - t;
            self.last = true;
        }
        if *h <= 1e-14 * t.abs().max(1.0) {
            if self.last && *h >= 0.0 {
                return Ok(false);
            }
            return Err(IntegrateError::StepUnderflow(t));
        }
        Ok(true)
    }

    /// Judges a trial of size h whose end is `finite`, with scaled error
    /// `err()`: accepted (`st.h_next` set), or rejected with h shrunk.
    pub fn judge<const N: usize>(
        &mut self,
        st: &mut IntegrateStats,
        settings: &Control<N>,
        finite: bool,
        err: impl FnOnce() -> f64,
        t: f64,
        h: &mut f64,
    ) -> Result<bool, IntegrateError> {
        if let StepMode::Replay(_) = self.mode {
            if !finite {
                return Err(IntegrateError::NonFinite(t + *h));
            }
            return Ok(true);
        }
        let err = if finite { err() } else { f64::INFINITY };
        let fac11 = err.powf(self.expo1);
        if err <= 1.0 {
            let fac = (fac11 / self.facold.powf(settings.beta) / settings.safety)
                .clamp(1.0 / settings.fac_max, 1.0 / settings.fac_min);
            self.facold = err.max(1e-4);
            st.h_next = (*h / fac).min(settings.h_max);
            Ok(true)
        } else {
            let shrink = if err.is_finite() {
                (fac11 / settings.safety).min(1.0 / settings.fac_min)
            } else {
                10.0
            };
            *h /= shrink;
            self.last = false;
            st.rejected += 1;
            Ok(false)
        }
    }
}

/// Integrates from (t0, y0) to t1 with the pair M, calling `observe` on
/// every accepted step. `record`, when given, receives the accepted step
/// sizes (for replay). Returns the final state and counters.
#[allow(clippy::too_many_arguments)] // the integrator's natural inputs; a struct would only rename them
pub fn integrate<const N: usize, M: Pair, S: OdeSystem<N>>(
    sys: &S,
    settings: &Control<N>,
    mode: StepMode<'_>,
    t0: f64,
    t1: f64,
    y0: SVector<f64, N>,
    mut record: Option<&mut Vec<f64>>,
    mut observe: impl FnMut(&Step<'_, N>),
) -> Result<(SVector<f64, N>, IntegrateStats), IntegrateError> {
    let mut k: Stages<N> = [SVector::zeros(); 16];
    let mut st = IntegrateStats::default();
    let mut t = t0;
    let mut y = y0;
    let mut k1 = sys.rhs(t, &y);
    st.evaluations += 1;
    let span = t1 - t0;
    let mut h = match mode {
        StepMode::Replay(_) => 0.0,
        StepMode::Adaptive if settings.h0 > 0.0 => settings.h0.min(span),
        StepMode::Adaptive => {
            st.evaluations += 1;
            initial_step(sys, settings, M::ORDER, t, &y, &k1, span)
        }
    };
    let mut drv = Driver::new(mode, span, M::ORDER, M::BETA_SHARE, settings);
    let mut rc = [SVector::<f64, N>::zeros(); 8];
    while !drv.last {
        if !drv.begin(&st, settings, t, t1, &mut h)? {
            break;
        }
        k[0] = k1;
        let y1 = trial::<N, M, S>(sys, &mut k, t, &y, h);
        st.evaluations += M::STAGES - 1 + usize::from(M::END_IN_TRIAL);
        let finite = y1.iter().all(|v| v.is_finite());
        let hh = h;
        let err = || M::error(&k, settings, &y, &y1, hh);
        if !drv.judge(&mut st, settings, finite, err, t, &mut h)? {
            continue;
        }
        if !M::END_IN_TRIAL {
            k[M::STAGES] = sys.rhs(t + h, &y1);
            st.evaluations += 1;
        }
        let k_end = k[M::STAGES];
        dense::<N, M, S>(sys, &mut k, t, h, &y, &y1, &mut rc[..M::DENSE]);
        st.evaluations += M::DENSE_STAGES;
        observe(&Step {
            t0: t,
            h,
            y0: &y,
            y1: &y1,
            rc: &rc[..M::DENSE],
            exp: None,
        });
        if let Some(r) = record.as_deref_mut() {
            r.push(h);
        }
        st.accepted += 1;
        t += h;
        y = y1;
        k1 = k_end;
        if drv.adaptive() {
            h = st.h_next;
        }
    }
    Ok((y, st))
}

/// Classic fixed-step RK4 (reference integrator for tests).
pub fn rk4<const N: usize, S: OdeSystem<N>>(
    sys: &S,
    t0: f64,
    t1: f64,
    y0: SVector<f64, N>,
    steps: usize,
) -> SVector<f64, N> {
    let h = (t1 - t0) / steps as f64;
    let mut y = y0;
    for i in 0..steps {
        let t = t0 + i as f64 * h;
        let k1 = sys.rhs(t, &y);
        let k2 = sys.rhs(t + 0.5 * h, &(y + k1 * (0.5 * h)));
        let k3 = sys.rhs(t + 0.5 * h, &(y + k2 * (0.5 * h)));
        let k4 = sys.rhs(t + h, &(y + k3 * h));
        y += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    /// Harmonic oscillator ẍ = −ω²x.
    struct Osc(f64);
    impl OdeSystem<2> for Osc {
        fn rhs(&self, _t: f64, y: &Vector2<f64>) -> Vector2<f64> {
            Vector2::new(y[1], -self.0 * self.0 * y[0])
        }
    }

    #[test]
    fn dopri5_meets_its_tolerance_and_dense_output_is_accurate() {
        let sys = Osc(3.0);
        let s = Control::new(1e-10, Vector2::repeat(1e-12));
        let mut worst: f64 = 0.0;
        let (y, st) = dopri5(
            &sys,
            &s,
            StepMode::Adaptive,
            0.0,
            10.0,
            Vector2::new(1.0, 0.0),
            None,
            |step| {
                for k in 1..4 {
                    let th = k as f64 / 4.0;
                    let t = step.t0 + th * step.h;
                    let v = step.state(th);
                    worst = worst.max((v[0] - (3.0 * t).cos()).abs());
                    let d = step.derivative(th);
                    worst = worst.max((d[0] - v[1]).abs() / 3.0 * 1e-2);
                }
            },
        )
        .unwrap();
        assert!((y[0] - 30f64.cos()).abs() < 1e-8, "{}", y[0]);
        assert!(worst < 1e-8, "dense output error {worst}");
        assert!(st.accepted > 100);
    }

    #[test]
    fn rk4_is_fourth_order() {
        let sys = Osc(1.0);
        let e = |n| (rk4(&sys, 0.0, 1.0, Vector2::new(1.0, 0.0), n)[0] - 1f64.cos()).abs();
        let ratio = e(50) / e(100);
        assert!((ratio - 16.0).abs() < 0.5, "ratio {ratio}");
    }

    #[test]
    fn replay_reproduces_the_adaptive_run_bit_for_bit() {
        let sys = Osc(2.0);
        let s = Control::new(1e-8, Vector2::repeat(1e-10));
        let mut hs = Vec::new();
        let (ya, _) = dopri5(
            &sys,
            &s,
            StepMode::Adaptive,
            0.0,
            5.0,
            Vector2::new(1.0, 0.0),
            Some(&mut hs),
            |_| {},
        )
        .unwrap();
        let (yr, st) = dopri5(
            &sys,
            &s,
            StepMode::Replay(&hs),
            0.0,
            5.0,
            Vector2::new(1.0, 0.0),
            None,
            |_| {},
        )
        .unwrap();
        assert_eq!(ya, yr);
        assert_eq!(st.accepted, hs.len());
    }

    /// Global error at t = 2 of the oscillator with n uniform steps.
    fn fixed_step_error<M: Pair>(n: usize) -> (f64, f64, f64) {
        let sys = Osc(1.0);
        let s = Control::new(1e-6, Vector2::repeat(1e-6));
        let hs = vec![2.0 / n as f64; n];
        let (mut dense, mut slope): (f64, f64) = (0.0, 0.0);
        let (y, _) = integrate::<2, M, _>(
            &sys,
            &s,
            StepMode::Replay(&hs),
            0.0,
            2.0,
            Vector2::new(1.0, 0.0),
            None,
            |st| {
                let t = st.t0 + 0.37 * st.h;
                dense = dense.max((st.state(0.37)[0] - t.cos()).abs());
                let d = st.derivative_at(0.37, 0);
                slope = slope.max((d + t.sin()).abs());
            },
        )
        .unwrap();
        ((y[0] - 2f64.cos()).abs(), dense, slope)
    }

    /// Halving the step divides the error by 2^order: 32 for DOPRI5's
    /// solution, 256 for DOP853's; their dense outputs (of order 4 and 7:
    /// error per step O(h^5), O(h^8)) as much, and the dense derivative half
    /// of that (O(h^4), O(h^7)). The bands allow for the leading term not
    /// yet dominating (±25 %).
    #[test]
    fn both_pairs_have_their_order() {
        let within = |r: f64, order: i32| (0.75..1.25).contains(&(r / 2f64.powi(order)));
        let (a, da, sa) = fixed_step_error::<Dp5>(20);
        let (b, db, sb) = fixed_step_error::<Dp5>(40);
        assert!(within(a / b, 5), "dopri5 ratio {}", a / b);
        assert!(within(da / db, 5), "dopri5 dense ratio {}", da / db);
        assert!(within(sa / sb, 4), "dopri5 slope ratio {}", sa / sb);
        let (a, da, sa) = fixed_step_error::<Dp8>(4);
        let (b, db, sb) = fixed_step_error::<Dp8>(8);
        assert!(within(a / b, 8), "dop853 ratio {}", a / b);
        assert!(within(da / db, 8), "dop853 dense ratio {}", da / db);
        assert!(within(sa / sb, 7), "dop853 slope ratio {}", sa / sb);
    }

    #[test]
    fn dop853_meets_its_tolerance_in_fewer_steps() {
        let sys = Osc(3.0);
        let run = |adaptive: bool| {
            let s = Control::for_method(
                if adaptive {
                    Method::Dop853
                } else {
                    Method::Dopri5
                },
                1e-10,
                Vector2::repeat(1e-12),
            );
            let mut worst: f64 = 0.0;
            let obs = |step: &Step<'_, 2>| {
                for k in 1..4 {
                    let th = k as f64 / 4.0;
                    let t = step.t0 + th * step.h;
                    worst = worst.max((step.state(th)[0] - (3.0 * t).cos()).abs());
                }
            };
            let (y, st) = if adaptive {
                integrate::<2, Dp8, _>(
                    &sys,
                    &s,
                    StepMode::Adaptive,
                    0.0,
                    10.0,
                    Vector2::new(1.0, 0.0),
                    None,
                    obs,
                )
            } else {
                integrate::<2, Dp5, _>(
                    &sys,
                    &s,
                    StepMode::Adaptive,
                    0.0,
                    10.0,
                    Vector2::new(1.0, 0.0),
                    None,
                    obs,
                )
            }
            .unwrap();
            ((y[0] - 30f64.cos()).abs(), worst, st.accepted)
        };
        let (e5, w5, n5) = run(false);
        let (e8, w8, n8) = run(true);
        assert!(e8 < 1e-8 && w8 < 1e-8, "dop853 {e8} {w8}");
        assert!(e5 < 1e-8 && w5 < 1e-8, "dopri5 {e5} {w5}");
        assert!(3 * n8 < n5, "dop853 {n8} steps, dopri5 {n5}");
    }
}
