//! Dormand–Prince 5(4) with PI step control and Hairer's 4th-order dense
//! output, on fixed-size `SVector`s (no allocation per step), plus a classic
//! fixed-step RK4 for reference. A "replay" mode re-runs a recorded step
//! sequence without error control, so that finite differences through a
//! simulation see a smooth function of the parameters (the adaptive step
//! choice is otherwise a source of noise: a fresh step sequence moves the
//! maxima by ~1e-4 of their limits).

use nalgebra::SVector;

/// A first-order system ẏ = f(t, y).
pub trait OdeSystem<const N: usize> {
    fn rhs(&self, t: f64, y: &SVector<f64, N>) -> SVector<f64, N>;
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

/// Step control settings (defaults: Hairer's DOPRI5 constants).
#[derive(Clone, Debug)]
pub struct Dopri5<const N: usize> {
    pub rtol: f64,
    /// Absolute tolerance per component.
    pub atol: SVector<f64, N>,
    pub max_steps: usize,
    /// Initial step (0: chosen by Hairer's estimate).
    pub h0: f64,
    /// Largest step (s).
    pub h_max: f64,
    /// Safety factor 0.9, step-ratio limits [0.2, 10], PI exponent β 0.04.
    pub safety: f64,
    pub fac_min: f64,
    pub fac_max: f64,
    pub beta: f64,
}

impl<const N: usize> Dopri5<N> {
    pub fn new(rtol: f64, atol: SVector<f64, N>) -> Self {
        Dopri5 {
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

/// An accepted step with its dense output.
pub struct Step<'a, const N: usize> {
    pub t0: f64,
    pub h: f64,
    pub y0: &'a SVector<f64, N>,
    pub y1: &'a SVector<f64, N>,
    rc: &'a [SVector<f64, N>; 5],
}

impl<const N: usize> Step<'_, N> {
    /// y(t0 + θh), θ ∈ [0, 1].
    #[inline]
    pub fn state(&self, th: f64) -> SVector<f64, N> {
        let [a, b, c, d, e] = self.rc;
        let th1 = 1.0 - th;
        a + (b + (c + (d + e * th1) * th) * th1) * th
    }

    /// Components [at, at + M) of y(t0 + θh) (cheaper than the whole state).
    #[inline]
    pub fn state_rows<const M: usize>(&self, th: f64, at: usize) -> SVector<f64, M> {
        let th1 = 1.0 - th;
        let r = |k: usize| self.rc[k].fixed_rows::<M>(at);
        r(0) + (r(1) + (r(2) + (r(3) + r(4) * th1) * th) * th1) * th
    }

    /// Component i of dy/dt of the dense output at θ.
    #[inline]
    pub fn derivative_at(&self, th: f64, i: usize) -> f64 {
        let [_, b, c, d, e] = self.rc;
        let th1 = 1.0 - th;
        let p = c[i] + (d[i] + e[i] * th1) * th;
        let dp = d[i] + e[i] * (th1 - th);
        (b[i] + p * th1 + (dp * th1 - p) * th) / self.h
    }

    /// dy/dt of the dense output at θ (equal to f at both step ends).
    #[inline]
    pub fn derivative(&self, th: f64) -> SVector<f64, N> {
        let [_, b, c, d, e] = self.rc;
        let th1 = 1.0 - th;
        // y = a + θ(b + Q), Q = (1−θ)P, P = c + θ(d + (1−θ)e).
        let p = c + (d + e * th1) * th;
        let dp = d + e * (th1 - th);
        let q = p * th1;
        let dq = dp * th1 - p;
        (b + q + dq * th) / self.h
    }
}

// Dormand–Prince 5(4) tableau.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Dense output (Hairer, contd5).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

fn error_norm<const N: usize>(
    s: &Dopri5<N>,
    err: &SVector<f64, N>,
    y0: &SVector<f64, N>,
    y1: &SVector<f64, N>,
) -> f64 {
    let mut acc = 0.0;
    for i in 0..N {
        let sc = s.atol[i] + s.rtol * y0[i].abs().max(y1[i].abs());
        let r = err[i] / sc;
        acc += r * r;
    }
    (acc / N as f64).sqrt()
}

/// Hairer's starting step estimate.
fn initial_step<const N: usize, S: OdeSystem<N>>(
    sys: &S,
    s: &Dopri5<N>,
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
        (0.01 / d1.max(d2)).powf(0.2)
    };
    (100.0 * h0).min(h1).min(span).min(s.h_max)
}

/// Integrates from (t0, y0) to t1, calling `observe` on every accepted step.
/// `record`, when given, receives the accepted step sizes (for replay).
/// Returns the final state and counters.
#[allow(clippy::too_many_arguments)] // the integrator's natural inputs; a struct would only rename them
pub fn dopri5<const N: usize, S: OdeSystem<N>>(
    sys: &S,
    settings: &Dopri5<N>,
    mode: StepMode<'_>,
    t0: f64,
    t1: f64,
    y0: SVector<f64, N>,
    mut record: Option<&mut Vec<f64>>,
    mut observe: impl FnMut(&Step<'_, N>),
) -> Result<(SVector<f64, N>, IntegrateStats), IntegrateError> {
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
            initial_step(sys, settings, t, &y, &k1, span)
        }
    };
    let mut facold: f64 = 1e-4;
    let mut replay_idx = 0;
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
    let expo1 = 0.2 - settings.beta * 0.75;
    let mut rc = [SVector::<f64, N>::zeros(); 5];
    let mut last = false;
    while !last {
        if st.accepted + st.rejected >= settings.max_steps {
            return Err(IntegrateError::MaxSteps(settings.max_steps));
        }
        if let StepMode::Replay(hs) = mode {
            h = hs.get(replay_idx).map_or(t1 - t, |h| h * replay_scale);
            replay_idx += 1;
        }
        if t + 1.01 * h >= t1 || (matches!(mode, StepMode::Replay(hs) if replay_idx >= hs.len())) {
            h = t1 - t;
            last = true;
        }
        if h <= 1e-14 * t.abs().max(1.0) {
            if last && h >= 0.0 {
                break;
            }
            return Err(IntegrateError::StepUnderflow(t));
        }
        let k2 = sys.rhs(t + C2 * h, &(y + k1 * (A21 * h)));
        let k3 = sys.rhs(t + C3 * h, &(y + (k1 * A31 + k2 * A32) * h));
        let k4 = sys.rhs(t + C4 * h, &(y + (k1 * A41 + k2 * A42 + k3 * A43) * h));
        let k5 = sys.rhs(
            t + C5 * h,
            &(y + (k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54) * h),
        );
        let k6 = sys.rhs(
            t + h,
            &(y + (k1 * A61 + k2 * A62 + k3 * A63 + k4 * A64 + k5 * A65) * h),
        );
        let y1 = y + (k1 * A71 + k3 * A73 + k4 * A74 + k5 * A75 + k6 * A76) * h;
        let k7 = sys.rhs(t + h, &y1);
        st.evaluations += 6;
        let finite = y1.iter().all(|v| v.is_finite());
        let accept = match mode {
            StepMode::Replay(_) => {
                if !finite {
                    return Err(IntegrateError::NonFinite(t + h));
                }
                true
            }
            StepMode::Adaptive => {
                let e = (k1 * E1 + k3 * E3 + k4 * E4 + k5 * E5 + k6 * E6 + k7 * E7) * h;
                let err = if finite {
                    error_norm(settings, &e, &y, &y1)
                } else {
                    f64::INFINITY
                };
                let fac11 = err.powf(expo1);
                if err <= 1.0 {
                    let fac = (fac11 / facold.powf(settings.beta) / settings.safety)
                        .clamp(1.0 / settings.fac_max, 1.0 / settings.fac_min);
                    facold = err.max(1e-4);
                    st.h_next = (h / fac).min(settings.h_max);
                    true
                } else {
                    let shrink = if err.is_finite() {
                        (fac11 / settings.safety).min(1.0 / settings.fac_min)
                    } else {
                        10.0
                    };
                    h /= shrink;
                    last = false;
                    st.rejected += 1;
                    false
                }
            }
        };
        if !accept {
            continue;
        }
        // Dense output coefficients.
        let dy = y1 - y;
        rc[0] = y;
        rc[1] = dy;
        rc[2] = k1 * h - dy;
        rc[3] = dy - k7 * h - rc[2];
        rc[4] = (k1 * D1 + k3 * D3 + k4 * D4 + k5 * D5 + k6 * D6 + k7 * D7) * h;
        observe(&Step {
            t0: t,
            h,
            y0: &y,
            y1: &y1,
            rc: &rc,
        });
        if let Some(r) = record.as_deref_mut() {
            r.push(h);
        }
        st.accepted += 1;
        t += h;
        y = y1;
        k1 = k7;
        if let StepMode::Adaptive = mode {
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
        let s = Dopri5::new(1e-10, Vector2::repeat(1e-12));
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
        let s = Dopri5::new(1e-8, Vector2::repeat(1e-10));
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
}
