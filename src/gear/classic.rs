//! The classic gear types of MODEL.md §1: closed curves (focal and
//! second-order ellipses, the eccentric circle) whose mating curve comes from
//! case 1 and whose centre distance is solved for closure, and the open types
//! (logarithmic spirals, the sine-function gear).

use super::law::{DrivingCurve, Law, Transmission};
use super::pair::{CheckRange, GearLimits, GearPair, GearReport};
use crate::num::{find_root, Gl8};
use std::f64::consts::TAU;

/// Turn of the driven gear for one revolution of the driving curve f at
/// centre distance C: θ2(2π) = ∫₀^{2π} f/(C − f) dθ1 (MODEL.md §1, case 1).
pub fn driven_turn(curve: &DrivingCurve, c: f64) -> f64 {
    Gl8::new().integrate(
        |t| {
            let f = curve.eval(t).0;
            f / (c - f)
        },
        0.0,
        TAU,
        400,
    )
}

/// The centre distance at which a closed driving curve closes: one driving
/// revolution maps 2π of θ1 to 2π·`turns` of θ2. θ2(2π) falls monotonically
/// in C, so the root is
/// bracketed between just above max f and a distance where it is tiny.
pub fn closing_distance(curve: &DrivingCurve, turns: f64) -> Option<f64> {
    let fmax = (0..=3600)
        .map(|i| curve.eval(i as f64 * TAU / 3600.0).0)
        .fold(0.0, f64::max);
    let target = TAU * turns;
    let mut hi = 2.0 * fmax;
    while driven_turn(curve, hi) > target {
        hi *= 2.0;
        if hi > 1e6 * fmax {
            return None;
        }
    }
    let lo = fmax * (1.0 + 1e-9);
    find_root(|c| driven_turn(curve, c) - target, lo, hi, 1e-14 * fmax)
}

/// A closed pair from a driving curve with C solved for closure; its report
/// covers one full revolution of the driving gear.
pub fn closed_pair(curve: DrivingCurve, turns: f64) -> Option<(GearPair, GearReport)> {
    let c = closing_distance(&curve, turns)?;
    let pair = GearPair::new(c, Law::Driving(curve), 0.0, TAU);
    let report = pair.check(
        &CheckRange {
            lo: 0.0,
            hi: TAU,
            slew_from: 0.0,
            slew_to: TAU,
            closure_turns: Some(turns),
        },
        &GearLimits {
            band_limit: TAU,
            ..GearLimits::default()
        },
    );
    Some((pair, report))
}

/// A logarithmic-spiral pair r1 = a e^{kθ1} at centre distance C; its mate
/// is again a logarithmic spiral, r2 = r2(0) e^{−kθ2}.
pub fn log_spiral_pair(a: f64, k: f64, c: f64, span: f64) -> GearPair {
    GearPair::new(c, Law::Driving(DrivingCurve::LogSpiral { a, k }), 0.0, span)
}

/// The sine-function gear θ2 = k sin θ1 (|θ1| < π/2) at centre distance C.
pub fn sine_pair(k: f64, c: f64) -> GearPair {
    GearPair::new(c, Law::Transmission(Transmission::Sine { k }), -1.5, 1.5)
}
