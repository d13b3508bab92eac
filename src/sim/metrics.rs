//! The slew metrics of MODEL.md §6, accumulated on the integrator's dense
//! output. Maxima use a parabolic refinement through the three samples
//! around each sampled local maximum, so a peak between samples is not
//! under-read; integrals come from the integrator's augmented state.

use serde::{Deserialize, Serialize};

/// Streaming maximum of a sampled signal with parabolic peak refinement.
#[derive(Clone, Copy, Debug)]
pub struct PeakTracker {
    prev: [(f64, f64); 2],
    count: usize,
    pub max: f64,
}

impl Default for PeakTracker {
    fn default() -> Self {
        PeakTracker {
            prev: [(0.0, 0.0); 2],
            count: 0,
            max: f64::NEG_INFINITY,
        }
    }
}

impl PeakTracker {
    #[inline]
    pub fn push(&mut self, t: f64, v: f64) {
        if v > self.max {
            self.max = v;
        }
        if self.count >= 2 {
            let (t0, v0) = self.prev[0];
            let (t1, v1) = self.prev[1];
            if v1 >= v0 && v1 >= v && (v1 > v0 || v1 > v) {
                // Vertex of the parabola through the three samples.
                let (a, b) = (t1 - t0, t - t1);
                let (d0, d1) = ((v1 - v0) / a, (v - v1) / b);
                let curv = (d1 - d0) / (a + b);
                if curv < 0.0 {
                    let slope = d0 + curv * a;
                    let peak = v1 - slope * slope / (4.0 * curv);
                    if peak.is_finite() && peak > self.max && peak < v1 + (v1 - v0.min(v)) {
                        self.max = peak;
                    }
                }
            }
        }
        self.prev[0] = self.prev[1];
        self.prev[1] = (t, v);
        self.count += 1;
    }
}

/// The largest value on [t0, t2] of the parabola through three samples:
/// its vertex where that lies between them (a peak between samples), else
/// the larger sample. Continuous in the samples (the vertex reaches the
/// interval's end exactly where it leaves it), smooth while the vertex is
/// inside — what a replay needs when a peak moves along its sample.
fn parabola_max((t0, v0): (f64, f64), (t1, v1): (f64, f64), (t2, v2): (f64, f64)) -> f64 {
    let (a, b) = (t1 - t0, t2 - t1);
    let ends = v0.max(v1).max(v2);
    if !(a > 0.0 && b > 0.0) {
        return ends;
    }
    let (d0, d1) = ((v1 - v0) / a, (v2 - v1) / b);
    let curv = (d1 - d0) / (a + b);
    if !(curv < 0.0) {
        return ends;
    }
    // The slope at t1 and the vertex's offset from it.
    let slope = d0 + curv * a;
    let offset = -slope / (2.0 * curv);
    if offset < -a || offset > b {
        return ends;
    }
    let peak = v1 - slope * slope / (4.0 * curv);
    if peak.is_finite() {
        peak.max(ends)
    } else {
        ends
    }
}

/// Fixed time windows over [start, end): window k is
/// [start + k·width, start + (k+1)·width), the last one closed at `end`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Windows {
    pub start: f64,
    pub width: f64,
    pub count: usize,
}

impl Windows {
    /// Windows of at most `width` covering [start, end] (at least one).
    pub fn covering(start: f64, end: f64, width: f64) -> Self {
        let span = (end - start).max(0.0);
        let count = ((span / width).ceil() as usize).max(1);
        Windows {
            start,
            width: if span > 0.0 {
                span / count as f64
            } else {
                width
            },
            count,
        }
    }
    /// Times from `from` to the returned bound lie in window `w`, the
    /// window of `from`: `index` is monotone in t (a rounded subtraction
    /// and division by a positive width are), so a time between two of
    /// the window's is in it. The bound is the window's end stepped back
    /// until `index` agrees, so a caller can skip the division for every
    /// sample up to it (it was 37 % of `WindowedPeak::push`).
    fn last_time_in(&self, from: f64, w: usize) -> f64 {
        if w + 1 >= self.count {
            return f64::INFINITY;
        }
        let mut c = self.start + (w + 1) as f64 * self.width;
        for _ in 0..4 {
            if c < from {
                break;
            }
            if self.index(c) == w {
                return c;
            }
            c -= (c.abs() + self.width) * 4.0 * f64::EPSILON;
        }
        from
    }

    #[inline]
    fn index(&self, t: f64) -> usize {
        // `as` truncates toward zero, which is floor on the clamped,
        // non-negative quotient (libm's floor was a call per sample).
        (((t - self.start) / self.width).max(0.0) as usize).min(self.count - 1)
    }
}

/// Window widths of the smooth form of the max-over-time constraints:
/// 0.5 s for the slowly varying ones (undershoot after T_req, the gear
/// range), 0.25 s for the overshoot and 0.1 s for the residual tip
/// deflection |w| (a sixth of the one-beam first mode's period, 0.61 s).
pub const WINDOW_S: f64 = 0.5;
pub const OVERSHOOT_WINDOW_S: f64 = 0.25;
pub const RESIDUAL_WINDOW_S: f64 = 0.1;

/// Candidate peaks kept per window.
pub const CANDIDATES: usize = 3;

/// The sample number of an empty candidate slot.
const NO_SAMPLE: u64 = u64::MAX;

/// The candidate peaks of one windowed signal: per window, the sample
/// numbers (counted from the slew's first sample) of its largest local
/// maxima, best first ([`u64::MAX`] in a slot no candidate filled).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PeakProbes {
    pub samples: Vec<[u64; CANDIDATES]>,
}

/// Sharpness ρ of the Kreisselmeier–Steinhauser form of each windowed
/// signal of a joint, per unit of the signal (the design gives ρ/scale,
/// its constraint's scale): with it set, each window reports
/// KS = (1/ρ) ln((1/T_w) ∫_w exp(ρ v) dt) instead of candidate peaks.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointKs {
    pub overshoot: f64,
    pub undershoot: f64,
    pub residual_tip: f64,
    pub theta_max: f64,
    pub theta_min: f64,
}

/// One window's KS integral: Σ dt·exp(ρ(v − shift)) over its samples, the
/// time it covers and the shift (its largest sample so far, for range;
/// the value does not depend on it).
#[derive(Clone, Copy, Debug)]
struct KsWindow {
    shift: f64,
    sum: f64,
    time: f64,
}

/// The probes of one joint's windowed signals (see [`JointWindows`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointProbes {
    pub overshoot: PeakProbes,
    pub undershoot: PeakProbes,
    pub residual_tip: PeakProbes,
    pub theta_max: PeakProbes,
    pub theta_min: PeakProbes,
}

/// The smooth form of a max over time (MODEL.md §7), as an exchange method
/// for a semi-infinite constraint: fixed windows, and in each the values
/// of its largest local maxima *at fixed sample numbers* (each read as the
/// parabola's peak through its sample and their neighbours, see
/// `parabola_max`). A run without
/// probes finds the candidates (and their values); a run that replays the
/// same step sequence with those probes reports the values at the same
/// samples — smooth functions of the design, where the maximum itself
/// kinks whenever two peaks trade places. The exact maximum is reported
/// separately.
#[derive(Clone, Debug)]
pub struct WindowedPeak {
    windows: Windows,
    /// Find mode: per window, the best candidates so far (value, sample).
    best: Vec<[(f64, u64); CANDIDATES]>,
    /// The last two samples in the current window (time, value, sample
    /// number).
    prev: [Option<(f64, f64, u64)>; 2],
    window: usize,
    /// Probe mode: per window the sample numbers, and their values.
    probes: Option<PeakProbes>,
    values: Vec<[f64; CANDIDATES]>,
    /// KS mode: ρ, the per-window integrals and the previous sample time
    /// (each sample weighs the time since the previous one).
    ks: Option<(f64, Vec<KsWindow>, Option<f64>)>,
    /// The window of every time in [from, until] (see
    /// [`Windows::last_time_in`]).
    known: (f64, f64, usize),
}

impl WindowedPeak {
    pub fn new(windows: Windows, probes: Option<&PeakProbes>) -> Self {
        let probes = probes.filter(|p| p.samples.len() == windows.count).cloned();
        WindowedPeak {
            ks: None,
            windows,
            best: vec![[(f64::NEG_INFINITY, 0); CANDIDATES]; windows.count],
            prev: [None, None],
            window: 0,
            values: vec![[f64::NEG_INFINITY; CANDIDATES]; windows.count],
            probes,
            known: (f64::INFINITY, f64::NEG_INFINITY, 0),
        }
    }

    /// The KS form with sharpness ρ (per unit of the signal) instead of
    /// candidate peaks: one smooth value per window, below its maximum by
    /// at most ln(T_w/δ)/ρ for a peak of effective width δ.
    pub fn new_ks(windows: Windows, rho: f64) -> Self {
        let mut w = WindowedPeak::new(windows, None);
        let empty = KsWindow {
            shift: f64::NEG_INFINITY,
            sum: 0.0,
            time: 0.0,
        };
        w.ks = Some((rho, vec![empty; windows.count], None));
        w
    }

    /// `Windows::index(t)`, without its division while t stays in the
    /// window of the last one computed.
    #[inline]
    fn window_of(&mut self, t: f64) -> usize {
        let (from, until, w) = self.known;
        if t >= from && t <= until {
            return w;
        }
        let w = self.windows.index(t);
        self.known = (t, self.windows.last_time_in(t, w), w);
        w
    }

    fn offer(&mut self, w: usize, v: f64, k: u64) {
        let best = &mut self.best[w];
        if let Some(pos) = best.iter().position(|(b, _)| v > *b) {
            for i in (pos + 1..CANDIDATES).rev() {
                best[i] = best[i - 1];
            }
            best[pos] = (v, k);
        }
    }

    /// Sample number `k` at time t with value v (samples in time order).
    #[inline]
    pub fn push(&mut self, t: f64, v: f64, k: u64) {
        let w = self.window_of(t);
        if let Some((rho, acc, prev)) = &mut self.ks {
            let dt = prev.map_or(0.0, |p| t - p);
            *prev = Some(t);
            let a = &mut acc[w];
            if v > a.shift {
                a.sum *= (*rho * (a.shift - v)).exp();
                a.shift = v;
            }
            a.sum += dt * (*rho * (v - a.shift)).exp();
            a.time += dt;
            return;
        }
        if let Some(p) = &self.probes {
            if w != self.window {
                self.prev = [None, None];
                self.window = w;
            }
            // A probe inside its window is read as find mode found it: the
            // parabola's peak through it and its neighbours (once the next
            // sample is in); at the window's edge, the sample itself.
            // The parabola only where a probe is: computed unconditionally
            // (the compiler hoisted it out of the loop) its three divisions
            // were a third of this function's time.
            if let [Some((t0, v0, _)), Some((t1, v1, k1))] = self.prev {
                if p.samples[w].contains(&k1) {
                    let peak = parabola_max((t0, v0), (t1, v1), (t, v));
                    for (c, &s) in p.samples[w].iter().enumerate() {
                        if s == k1 {
                            self.values[w][c] = peak;
                        }
                    }
                }
            }
            for (c, &s) in p.samples[w].iter().enumerate() {
                if s == k {
                    self.values[w][c] = v;
                }
            }
            self.prev = [self.prev[1], Some((t, v, k))];
            return;
        }
        if w != self.window {
            self.close_window();
            self.window = w;
        }
        // A local maximum within the window (its first sample counts when
        // it is not below the next one); inside the window its value is the
        // parabola's peak through it and its neighbours — the sample alone
        // misses a peak between samples by ~(ωδ)²/8 of its amplitude, 1e-4
        // of a 28 Hz mode at the optimiser's sample spacing, which moved
        // the constraints at every renewal of the discretisation.
        match self.prev {
            [None, None] => {}
            [None, Some((_, v1, k1))] if v1 >= v => self.offer(w, v1, k1),
            [Some((t0, v0, _)), Some((t1, v1, k1))] if v1 >= v0 && v1 >= v => {
                self.offer(w, parabola_max((t0, v0), (t1, v1), (t, v)), k1)
            }
            _ => {}
        }
        self.prev = [self.prev[1], Some((t, v, k))];
    }

    /// The last sample of a window counts when it is not below the one
    /// before.
    fn close_window(&mut self) {
        match self.prev {
            [Some((_, v0, _)), Some((_, v1, k1))] if v1 >= v0 => self.offer(self.window, v1, k1),
            [None, Some((_, v1, k1))] => self.offer(self.window, v1, k1),
            _ => {}
        }
        self.prev = [None, None];
    }

    /// Per window, the candidates' values (best first; −∞ where a window
    /// had no sample) and their sample numbers.
    pub fn finish(&self) -> (Vec<f64>, PeakProbes) {
        if let Some((rho, acc, _)) = &self.ks {
            let values = acc
                .iter()
                .map(|a| {
                    if a.time > 0.0 && a.sum > 0.0 {
                        a.shift + (a.sum / a.time).ln() / rho
                    } else {
                        a.shift
                    }
                })
                .collect();
            return (values, PeakProbes::default());
        }
        if let Some(p) = &self.probes {
            return (self.values.concat(), p.clone());
        }
        let mut me = self.clone();
        me.close_window();
        let me = me;
        let mut values = Vec::with_capacity(me.windows.count * CANDIDATES);
        let mut samples = Vec::with_capacity(me.windows.count);
        for b in &me.best {
            // A slot without a candidate stays empty (−∞, no sample): a
            // repeated candidate would be a duplicate constraint.
            let row: [(f64, u64); CANDIDATES] = std::array::from_fn(|c| {
                if b[c].0.is_finite() {
                    b[c]
                } else {
                    (f64::NEG_INFINITY, NO_SAMPLE)
                }
            });
            values.extend(row.iter().map(|r| r.0));
            samples.push(row.map(|r| r.1));
        }
        (values, PeakProbes { samples })
    }
}

/// The windowed candidate values of one joint's constrained signals (same
/// sign conventions as the metrics they refine), window by window, and the
/// probes that reproduce them in a replay.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointWindows {
    pub overshoot: Vec<f64>,
    pub undershoot: Vec<f64>,
    pub residual_tip: Vec<f64>,
    pub theta_max: Vec<f64>,
    /// Window minima of θ.
    pub theta_min: Vec<f64>,
    pub probes: JointProbes,
}

/// The metrics of one joint and its link (MODEL.md §6 names).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct JointMetrics {
    pub final_error: f64,
    pub settle_band_error: f64,
    pub undershoot: f64,
    pub settling_time: Option<f64>,
    pub overshoot: f64,
    pub peak_rate: f64,
    pub tip_peak: f64,
    pub tip_rms: f64,
    pub tip_ise: f64,
    pub residual_tip: f64,
    pub peak_voltage: f64,
    pub peak_current: f64,
    pub electrical_energy: f64,
    pub peak_torque: f64,
    pub motor_angle_final: f64,
    pub driver_angle_final: f64,
    pub gear_range_exit: Option<f64>,
    /// max and min of θ over the horizon (for the gear-range constraints).
    pub theta_max: f64,
    pub theta_min: f64,
    /// Windowed maxima for the optimiser (not written to result files).
    #[serde(skip)]
    pub windows: JointWindows,
}

/// One sample of a joint's signals.
#[derive(Clone, Copy, Debug, Default)]
pub struct JointSample {
    pub theta: f64,
    pub rate: f64,
    pub tip: f64,
    pub ea: f64,
    pub current: f64,
    pub torque: f64,
}

/// A windowed signal in KS form when a sharpness is given, else with
/// candidate peaks (found, or read at `probes`).
fn windowed(windows: Windows, probes: Option<&PeakProbes>, ks: Option<f64>) -> WindowedPeak {
    match ks {
        Some(rho) => WindowedPeak::new_ks(windows, rho),
        None => WindowedPeak::new(windows, probes),
    }
}

/// Accumulates one joint's metrics from samples in time order.
#[derive(Clone, Debug)]
pub struct JointAccumulator {
    start: f64,
    target: f64,
    span: f64,
    dir: f64,
    t_req: f64,
    range: (f64, f64),
    band: f64,
    over: PeakTracker,
    under_late: PeakTracker,
    band_late: PeakTracker,
    rate: PeakTracker,
    tip: PeakTracker,
    tip_late: PeakTracker,
    volt: PeakTracker,
    current: PeakTracker,
    torque: PeakTracker,
    theta_hi: PeakTracker,
    theta_lo: PeakTracker,
    w_over: WindowedPeak,
    w_under: WindowedPeak,
    w_tip: WindowedPeak,
    w_theta_hi: WindowedPeak,
    w_theta_lo: WindowedPeak,
    /// Samples pushed so far (the windows' sample numbers).
    samples: u64,
    /// Whether the motion signals (rate, voltage, current, torque) are
    /// sampled; their peaks are NaN where not.
    motion: bool,
    last_out_of_band: Option<f64>,
    prev: Option<(f64, f64)>,
    exit: Option<f64>,
    final_theta: f64,
}

impl JointAccumulator {
    /// `range` is the designed gear range of θ; `horizon` the end of the
    /// slew (it sets the windows); `probes` the candidate peaks of a run
    /// this one replays (see [`WindowedPeak`]).
    pub fn new(
        start: f64,
        target: f64,
        t_req: f64,
        horizon: f64,
        range: (f64, f64),
        probes: Option<&JointProbes>,
        ks: Option<&JointKs>,
    ) -> Self {
        let span = (target - start).abs();
        let whole = Windows::covering(0.0, horizon, WINDOW_S);
        let over = Windows::covering(0.0, horizon, OVERSHOOT_WINDOW_S);
        let late = Windows::covering(t_req, horizon, WINDOW_S);
        let residual = Windows::covering(t_req, horizon, RESIDUAL_WINDOW_S);
        JointAccumulator {
            start,
            target,
            span,
            dir: if target >= start { 1.0 } else { -1.0 },
            t_req,
            range,
            band: 0.02 * span,
            over: PeakTracker::default(),
            under_late: PeakTracker::default(),
            band_late: PeakTracker::default(),
            rate: PeakTracker::default(),
            tip: PeakTracker::default(),
            tip_late: PeakTracker::default(),
            volt: PeakTracker::default(),
            current: PeakTracker::default(),
            torque: PeakTracker::default(),
            theta_hi: PeakTracker::default(),
            theta_lo: PeakTracker::default(),
            w_over: windowed(over, probes.map(|p| &p.overshoot), ks.map(|k| k.overshoot)),
            w_under: windowed(
                late,
                probes.map(|p| &p.undershoot),
                ks.map(|k| k.undershoot),
            ),
            w_tip: windowed(
                residual,
                probes.map(|p| &p.residual_tip),
                ks.map(|k| k.residual_tip),
            ),
            w_theta_hi: windowed(whole, probes.map(|p| &p.theta_max), ks.map(|k| k.theta_max)),
            w_theta_lo: windowed(whole, probes.map(|p| &p.theta_min), ks.map(|k| k.theta_min)),
            samples: 0,
            motion: true,
            last_out_of_band: None,
            prev: None,
            exit: None,
            final_theta: start,
        }
    }

    /// This accumulator with the motion signals left out (see
    /// `RunOptions::without_motion`).
    pub fn without_motion(mut self) -> Self {
        self.motion = false;
        self
    }

    #[inline]
    pub fn push(&mut self, t: f64, s: &JointSample) {
        let err = s.theta - self.target;
        let over = self.dir * err / self.span;
        let k = self.samples;
        self.samples += 1;
        self.over.push(t, over);
        self.w_over.push(t, over, k);
        self.w_theta_hi.push(t, s.theta, k);
        self.w_theta_lo.push(t, -s.theta, k);
        if self.motion {
            self.rate.push(t, s.rate.abs());
            self.volt.push(t, s.ea.abs());
            self.current.push(t, s.current.abs());
            self.torque.push(t, s.torque.abs());
        }
        self.tip.push(t, s.tip.abs());
        self.theta_hi.push(t, s.theta);
        self.theta_lo.push(t, -s.theta);
        if t >= self.t_req {
            self.under_late.push(t, -over);
            self.band_late.push(t, err.abs() / self.span);
            self.tip_late.push(t, s.tip.abs());
            self.w_under.push(t, -over, k);
            self.w_tip.push(t, s.tip.abs(), k);
        }
        let out = err.abs() > self.band;
        if out {
            // Crossing time by linear interpolation from the previous sample.
            self.last_out_of_band = Some(t);
        } else if let (Some(_), Some((tp, ep))) = (self.last_out_of_band, self.prev) {
            if ep.abs() > self.band && (ep.abs() - err.abs()).abs() > 0.0 {
                let f = (ep.abs() - self.band) / (ep.abs() - err.abs());
                self.last_out_of_band = Some(tp + f * (t - tp));
            }
        }
        if self.exit.is_none() && (s.theta < self.range.0 || s.theta > self.range.1) {
            self.exit = Some(match self.prev {
                Some((tp, ep)) => {
                    let tp_theta = ep + self.target;
                    let edge = if s.theta > self.range.1 {
                        self.range.1
                    } else {
                        self.range.0
                    };
                    let d = s.theta - tp_theta;
                    if d.abs() > 0.0 {
                        tp + ((edge - tp_theta) / d).clamp(0.0, 1.0) * (t - tp)
                    } else {
                        t
                    }
                }
                None => t,
            });
        }
        self.prev = Some((t, err));
        self.final_theta = s.theta;
    }

    /// Final metrics; integrals (tip ISE, electrical energy) and the motor
    /// and driver angles come from the integrator's augmented state.
    pub fn finish(
        &self,
        horizon: f64,
        tip_ise: f64,
        energy: f64,
        motor: f64,
        driver: f64,
        settled_at_end: bool,
    ) -> JointMetrics {
        let _ = self.start;
        let motion = |p: &PeakTracker| if self.motion { p.max } else { f64::NAN };
        JointMetrics {
            final_error: (self.final_theta - self.target).abs(),
            settle_band_error: self.band_late.max,
            undershoot: self.under_late.max,
            settling_time: if settled_at_end {
                Some(self.last_out_of_band.unwrap_or(0.0))
            } else {
                None
            },
            overshoot: self.over.max.max(0.0),
            peak_rate: motion(&self.rate),
            tip_peak: self.tip.max,
            tip_rms: (tip_ise / horizon).sqrt(),
            tip_ise,
            residual_tip: self.tip_late.max,
            peak_voltage: motion(&self.volt),
            peak_current: motion(&self.current),
            electrical_energy: energy,
            peak_torque: motion(&self.torque),
            motor_angle_final: motor,
            driver_angle_final: driver,
            gear_range_exit: self.exit,
            theta_max: self.theta_hi.max,
            theta_min: -self.theta_lo.max,
            windows: {
                let (overshoot, p_over) = self.w_over.finish();
                let (undershoot, p_under) = self.w_under.finish();
                let (residual_tip, p_tip) = self.w_tip.finish();
                let (theta_max, p_hi) = self.w_theta_hi.finish();
                let (theta_lo, p_lo) = self.w_theta_lo.finish();
                JointWindows {
                    overshoot,
                    undershoot,
                    residual_tip,
                    theta_max,
                    theta_min: theta_lo.iter().map(|v| -v).collect(),
                    probes: JointProbes {
                        overshoot: p_over,
                        undershoot: p_under,
                        residual_tip: p_tip,
                        theta_max: p_hi,
                        theta_min: p_lo,
                    },
                }
            },
        }
    }

    /// Whether the last sample is inside the 2 % band.
    pub fn in_band(&self) -> bool {
        (self.final_theta - self.target).abs() <= self.band
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_remembered_window_is_the_computed_one() {
        // Windows whose edges are not representable (0.1 s from 6 s), times
        // on a grid that lands on and beside them, and times past the end:
        // the cached window is always `index`'s.
        let windows = Windows::covering(6.0, 10.0, RESIDUAL_WINDOW_S);
        let mut w = WindowedPeak::new(windows, None);
        let mut t = 5.9;
        while t < 10.2 {
            for dt in [0.0, 1e-15, 1e-12] {
                let tt = t + dt;
                assert_eq!(w.window_of(tt), windows.index(tt), "t = {tt:e}");
            }
            t += 0.1 / 7.0;
        }
        for k in 0..=40 {
            let edge = 6.0 + k as f64 * windows.width;
            for tt in [edge.next_down(), edge, edge.next_up()] {
                assert_eq!(w.window_of(tt), windows.index(tt), "edge {k}: t = {tt:e}");
            }
        }
    }

    #[test]
    fn parabolic_refinement_finds_a_peak_between_samples() {
        // Phase spacing 0.15 rad (as at ~4 samples a step on mode 3).
        let mut p = PeakTracker::default();
        let mut raw: f64 = 0.0;
        // Peak at t = 0.875, midway between two samples.
        let phase = 3.0 * 0.875 - std::f64::consts::FRAC_PI_2;
        for i in 0..=40 {
            let t = i as f64 * 0.05;
            let v = (3.0 * t - phase).sin();
            raw = raw.max(v);
            p.push(t, v);
        }
        // True max 1; the samples alone miss it by 1 − cos(0.075) = 2.8e-3,
        // the parabola through the three best by O(spacing⁴) ≈ 1e-5.
        assert!(1.0 - raw > 1e-3);
        assert!((p.max - 1.0).abs() < 2e-5, "{}", p.max);
    }

    /// Windowed candidates are read as the parabola's peak through each
    /// and its neighbours: within O(δ⁴) of the true maximum where the
    /// sample alone misses by (ωδ)²/8; a replay with the probes gives the
    /// found values bit for bit, and as the peak drifts past its sample the
    /// replayed value stays continuous and smooth (second differences at
    /// the level of the curvature, not of a jump).
    #[test]
    fn windowed_candidates_are_refined_between_samples() {
        let w = Windows::covering(0.0, 2.0, 1.0);
        // Uneven spacing (as the integrator's steps give), ~0.05 apart;
        // crests of sin(3t + φ) fall between samples.
        let times: Vec<f64> = (0..=40)
            .map(|i| i as f64 * 0.05 + 0.01 * (i as f64 * 1.7).sin())
            .collect();
        let run = |phase: f64, probes: Option<&PeakProbes>| {
            let mut p = WindowedPeak::new(w, probes);
            for (k, &t) in times.iter().enumerate() {
                p.push(t, (3.0 * t + phase).sin(), k as u64);
            }
            p.finish()
        };
        let phase = -3.0 * 0.875 + std::f64::consts::FRAC_PI_2;
        let (found, probes) = run(phase, None);
        // Window 0 holds the crest at t = 0.875: the best candidate is
        // within 1e-4 of 1 (the best sample alone is ~1e-3 below).
        let raw = times
            .iter()
            .filter(|t| **t < 1.0)
            .map(|t| (3.0 * t + phase).sin())
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(1.0 - raw > 5e-4, "{raw}");
        assert!((found[0] - 1.0).abs() < 1e-4, "{}", found[0]);
        let (replayed, _) = run(phase, Some(&probes));
        assert_eq!(
            found.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            replayed.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        // Drift the crest across about 1.3 sample spacings on the base's
        // probes.
        let h = 2e-3;
        let vals: Vec<f64> = (-50..=50)
            .map(|i| run(phase + i as f64 * h, Some(&probes)).0[0])
            .collect();
        for k in 1..vals.len() - 1 {
            let jump = (vals[k + 1] - vals[k]).abs();
            assert!(jump < 10.0 * h, "step {k}: jump {jump}");
            let second = (vals[k + 1] - 2.0 * vals[k] + vals[k - 1]) / (h * h);
            assert!(second.abs() < 20.0, "step {k}: second difference {second}");
        }
    }

    /// The KS form of a window: below its maximum, within ln(T_w/δ)/ρ of
    /// it (δ the peak's effective width), approaching it as ρ grows; a
    /// smooth function of the samples (here: of a shift of the signal,
    /// checked by a second difference at round-off level).
    #[test]
    fn ks_windows_approach_the_maximum_from_below_and_are_smooth() {
        let w = Windows::covering(0.0, 1.0, 0.5);
        let ks = |rho: f64, phase: f64| {
            let mut p = WindowedPeak::new_ks(w, rho);
            for k in 0..=2000u64 {
                let t = k as f64 * 5e-4;
                p.push(t, (20.0 * t + phase).sin(), k);
            }
            p.finish().0
        };
        let exact = 1.0; // both windows hold a crest of sin(20t)
        let mut last = f64::NEG_INFINITY;
        for rho in [10.0, 100.0, 1000.0] {
            let v = ks(rho, 0.3);
            assert_eq!(v.len(), 2);
            for x in &v {
                assert!(*x < exact, "{rho}: {x}");
            }
            // A crest of width δ ≈ √(2π/ρ)/20 in a 0.5 s window.
            let delta = (2.0 * std::f64::consts::PI / rho).sqrt() / 20.0;
            let bound = (0.5 / delta).ln() / rho + 1e-3;
            assert!(
                exact - v[0] < bound,
                "{rho}: gap {} > {bound}",
                exact - v[0]
            );
            assert!(v[0] > last);
            last = v[0];
        }
        let h = 1e-4;
        let (a, b, c) = (
            ks(100.0, 0.3 - h)[0],
            ks(100.0, 0.3)[0],
            ks(100.0, 0.3 + h)[0],
        );
        assert!(((a - 2.0 * b + c) / (h * h)).abs() < 10.0, "{a} {b} {c}");
    }
}
