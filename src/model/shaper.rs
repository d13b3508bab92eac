//! The reference a slew follows (MODEL.md §6, §7a): a step from the start to
//! the target, or that step convolved with an input shaper — a short train
//! of impulses whose amplitudes sum to one, so the reference still ends at
//! the target.

use serde::{Deserialize, Serialize};

/// One impulse of a shaper: at time `t` (s) the reference moves by
/// `amplitude` of the whole slew.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Impulse {
    pub t: f64,
    pub amplitude: f64,
}

/// The mode a ZVD shaper was designed for.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapedMode {
    /// Undamped natural frequency |λ| (rad/s).
    pub omega: f64,
    /// Damping ratio −Re λ / |λ|.
    pub zeta: f64,
}

/// An input shaper: impulses in time order, amplitudes summing to one. The
/// plain step is the single impulse (0, 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shaper {
    pub impulses: Vec<Impulse>,
    /// The mode it was designed for (none for the plain step).
    pub mode: Option<ShapedMode>,
}

impl Default for Shaper {
    fn default() -> Self {
        Shaper::step()
    }
}

impl Shaper {
    /// The unshaped step.
    pub fn step() -> Self {
        Shaper {
            impulses: vec![Impulse {
                t: 0.0,
                amplitude: 1.0,
            }],
            mode: None,
        }
    }

    /// The zero-vibration-derivative shaper of a mode with natural frequency
    /// ω and damping ratio ζ ∈ [0, 1) (MODEL.md §7a): with
    /// K = exp(−ζπ/√(1−ζ²)) and Δ = π/(ω√(1−ζ²)), impulses [1, 2K, K²]/(1+K)²
    /// at 0, Δ, 2Δ. `None` for a mode that does not oscillate.
    pub fn zvd(omega: f64, zeta: f64) -> Option<Self> {
        if !(omega.is_finite() && omega > 0.0 && (0.0..1.0).contains(&zeta)) {
            return None;
        }
        let root = (1.0 - zeta * zeta).sqrt();
        let k = (-zeta * std::f64::consts::PI / root).exp();
        let delta = std::f64::consts::PI / (omega * root);
        let d = (1.0 + k) * (1.0 + k);
        let amp = [1.0 / d, 2.0 * k / d, k * k / d];
        Some(Shaper {
            impulses: (0..3)
                .map(|i| Impulse {
                    t: i as f64 * delta,
                    amplitude: amp[i],
                })
                .collect(),
            mode: Some(ShapedMode { omega, zeta }),
        })
    }

    /// Whether the shaper is what its mode makes, to the last bit: the step
    /// without a mode, else ZVD(ω, ζ) — how a shaper read back from a
    /// result file is judged (one edited there would shape the slews it
    /// is evaluated with).
    pub fn check(&self) -> Result<(), String> {
        let want = match &self.mode {
            None => Some(Shaper::step()),
            Some(m) => Shaper::zvd(m.omega, m.zeta),
        };
        match want {
            Some(w) if w == *self => Ok(()),
            Some(_) if self.mode.is_none() => {
                Err("impulses without a mode: only the plain step (0, 1) has none".into())
            }
            Some(_) => Err("the impulses are not the ZVD shaper of its mode".into()),
            None => Err(format!(
                "mode: ω = {} and ζ = {} make no ZVD shaper (ω > 0, 0 ≤ ζ < 1)",
                self.mode.map_or(f64::NAN, |m| m.omega),
                self.mode.map_or(f64::NAN, |m| m.zeta)
            )),
        }
    }

    /// True for the plain step.
    pub fn is_step(&self) -> bool {
        self.impulses.len() == 1 && self.impulses[0].t == 0.0 && self.impulses[0].amplitude == 1.0
    }

    /// The fraction of the slew the reference has reached at time t
    /// (impulses at or before t).
    pub fn fraction_at(&self, t: f64) -> f64 {
        if self.is_step() {
            return 1.0;
        }
        self.impulses
            .iter()
            .filter(|i| i.t <= t)
            .map(|i| i.amplitude)
            .sum()
    }

    /// The reference angle at time t of a slew from `start` to `target`
    /// (exactly `target` once every impulse has arrived).
    pub fn reference(&self, start: f64, target: f64, t: f64) -> f64 {
        let f = self.fraction_at(t);
        if self.impulses.iter().all(|i| i.t <= t) {
            target
        } else {
            start + f * (target - start)
        }
    }

    /// Times in (0, horizon) where the reference jumps.
    pub fn switch_times(&self, horizon: f64) -> impl Iterator<Item = f64> + '_ {
        self.impulses
            .iter()
            .map(|i| i.t)
            .filter(move |&t| t > 0.0 && t < horizon)
    }

    /// The time of the last impulse (the shaper's delay).
    pub fn duration(&self) -> f64 {
        self.impulses.iter().map(|i| i.t).fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The residual oscillation of the shaped step response of a linear
    /// second-order mode: the sum of the impulses' phasors. ZVD makes it
    /// and its derivative in ω zero at the design point (exact to 1e-12,
    /// round-off of a few complex products).
    fn residual(s: &Shaper, omega: f64, zeta: f64) -> f64 {
        let wd = omega * (1.0 - zeta * zeta).sqrt();
        let (mut re, mut im) = (0.0, 0.0);
        for i in &s.impulses {
            let a = i.amplitude * (zeta * omega * i.t).exp();
            re += a * (wd * i.t).cos();
            im += a * (wd * i.t).sin();
        }
        (re * re + im * im).sqrt()
    }

    #[test]
    fn zvd_cancels_its_mode_and_is_robust_to_frequency_error() {
        for (w, z) in [(10.0, 0.0), (6.3, 0.05), (30.0, 0.3)] {
            let s = Shaper::zvd(w, z).unwrap();
            let sum: f64 = s.impulses.iter().map(|i| i.amplitude).sum();
            assert!((sum - 1.0).abs() < 1e-15);
            assert!(residual(&s, w, z) < 1e-12);
            // Zero derivative: a 1 % frequency error leaves below 1e-3 of
            // the unshaped amplitude, a zero-vibration (two-impulse)
            // shaper would leave ~π·0.01/2 ≈ 1.6e-2.
            let r = residual(&s, 1.01 * w, z);
            assert!(r < 1e-3, "{r}");
        }
        assert!(Shaper::zvd(10.0, 1.0).is_none());
        assert!(Shaper::zvd(0.0, 0.1).is_none());
    }

    #[test]
    fn reference_reaches_the_target_exactly() {
        let s = Shaper::zvd(5.0, 0.1).unwrap();
        let d = s.duration();
        assert_eq!(s.reference(0.2, 1.5, d), 1.5);
        assert_eq!(s.reference(0.2, 1.5, d + 1.0), 1.5);
        assert!(s.reference(0.2, 1.5, 0.0) < 1.5);
        assert_eq!(Shaper::step().reference(0.2, 1.5, 0.0), 1.5);
        assert_eq!(s.switch_times(10.0).count(), 2);
    }
}
