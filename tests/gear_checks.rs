//! Gear geometry against independent results (MODEL.md §1).

use slewgear::gear::classic::{closed_pair, closing_distance, log_spiral_pair, sine_pair};
use slewgear::gear::{convexity_crossing_c1, DrivingCurve, GearLimits, Law, SlewGear};
use slewgear::problem;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};
use std::path::Path;

fn one_beam_gear(c1: f64, c2: f64) -> SlewGear {
    SlewGear::new(
        Law::Hyperbolic { c1, c2 },
        0.1,
        0.0,
        FRAC_PI_2,
        5f64.to_radians(),
        GearLimits::default(),
    )
}

#[test]
fn gear_example_is_reported_infeasible_with_every_failed_check() {
    let p = problem::load(Path::new("problems/gear_example.json")).unwrap();
    let g = SlewGear::from_spec(&p.pairs[0], &p.slew.joints[0], false);
    let r = g.check();
    // θ1(π/2) = (c1 π/2 + π²/8)/c2 with c1 = 75°, c2 = 3°: exactly 3600°.
    assert!((r.driver_travel.to_degrees() - 3600.0).abs() < 1e-9);
    assert!(!r.feasible);
    let names: Vec<&str> = r
        .violations
        .iter()
        .map(|v| v.split(':').next().unwrap())
        .collect();
    assert!(names.contains(&"cam_extent"), "{names:?}");
    assert!(names.contains(&"full_revolution"), "{names:?}");
    assert!(names.contains(&"min_radius.driving"), "{names:?}");
    // Both curves convex; the driving radius falls to 1.8 % of C.
    assert!(r.convexity_margin.driving > 0.0 && r.convexity_margin.driven > 0.0);
    assert!((r.min_radius_fraction.driving - 0.0179).abs() < 1e-3);
}

#[test]
fn driver_travel_is_ninety_degrees_on_the_line_c2_equals_c1_plus_quarter_pi() {
    for c1 in [0.3, 0.8, 1.2, 2.5, 7.0] {
        let r = one_beam_gear(c1, c1 + FRAC_PI_4).check();
        assert!((r.driver_travel - FRAC_PI_2).abs() < 1e-13, "c1 = {c1}");
    }
}

/// Independent convexity test for the hyperbolic driving curve: with
/// ρ = 1/r1, a polar curve is convex iff ρ + ρ″ ≥ 0. Here
/// ρ(θ1) = (u + c2)/(C c2) with u = √(c1² + 2c2θ1), so ρ + ρ″ ∝
/// u + c2 − c2²/u³, increasing in u: the worst point is u = c1 − m.
fn convex_by_reciprocal(c1: f64, c2: f64, m: f64) -> f64 {
    let u = c1 - m;
    u + c2 - c2 * c2 / u.powi(3)
}

#[test]
fn driving_convexity_fails_for_small_c1_and_holds_for_large_c1() {
    let m = 5f64.to_radians();
    assert!(
        one_beam_gear(0.5, 0.5 + FRAC_PI_4)
            .check()
            .convexity_margin
            .driving
            < 0.0
    );
    assert!(
        one_beam_gear(3.0, 3.0 + FRAC_PI_4)
            .check()
            .convexity_margin
            .driving
            > 0.0
    );
    let template = one_beam_gear(1.0, 1.0 + FRAC_PI_4);
    let c1 = convexity_crossing_c1(&template, FRAC_PI_4, 0.2, 5.0, 0.0).unwrap();
    // The independent root: bisection on the reciprocal-radius criterion.
    let (mut lo, mut hi) = (0.2, 5.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if convex_by_reciprocal(mid, mid + FRAC_PI_4, m) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    // Tolerance: the margin is found by a 2001-point scan refined by golden
    // section; at the crossing the minimum sits at the range end, so the
    // root agrees to the bisection tolerance (1e-10) times a slope factor.
    assert!((c1 - lo).abs() < 1e-8, "engine {c1}, independent {lo}");
    // The driven curve is convex for every c1 (ρ2″ = 2c2/(C u³) > 0).
    assert!(
        one_beam_gear(0.3, 0.3 + FRAC_PI_4)
            .check()
            .convexity_margin
            .driven
            > 0.0
    );
}

#[test]
fn focal_ellipses_close_at_twice_the_semi_major_axis_and_mate_identically() {
    for (a, e) in [(1.0, 0.3), (2.0, 0.6), (0.05, 0.1)] {
        let curve = DrivingCurve::FocalEllipse { a, e };
        let c = closing_distance(&curve, 1.0).unwrap();
        assert!((c - 2.0 * a).abs() < 1e-10 * a, "C = {c}, 2a = {}", 2.0 * a);
        let (pair, rep) = closed_pair(curve, 1.0).unwrap();
        assert!(rep.closure_error.unwrap() < 1e-10);
        assert!(rep.arc_length_mismatch < 1e-10);
        // The mate is the same ellipse turned by π: r2(θ2) = p/(1 + e cos θ2).
        let p = a * (1.0 - e * e);
        for i in 0..50 {
            let pt = pair.point(i as f64 * TAU / 50.0);
            let expect = p / (1.0 + e * pt.theta2.cos());
            assert!((pt.r2 - expect).abs() < 1e-10 * a);
        }
    }
}

#[test]
fn second_order_ellipse_and_eccentric_circle_close() {
    let (_, rep) = closed_pair(DrivingCurve::SecondOrderEllipse { a: 1.0, e: 0.2 }, 1.0).unwrap();
    assert!(rep.closure_error.unwrap() < 1e-10);
    let c = closing_distance(&DrivingCurve::SecondOrderEllipse { a: 1.0, e: 0.2 }, 1.0).unwrap();
    // By the substitution ψ = 2θ the closure integral is the focal ellipse's.
    assert!((c - 2.0).abs() < 1e-10);
    let (pair, rep) = closed_pair(DrivingCurve::EccentricCircle { r: 1.0, e: 0.25 }, 1.0).unwrap();
    assert!(rep.closure_error.unwrap() < 1e-10);
    assert!(rep.arc_length_mismatch < 1e-9);
    // The eccentric circle's own radius: at θ1 = 0 it is r − e, at π, r + e.
    assert!((pair.point(0.0).r1 - 0.75).abs() < 1e-14);
    assert!((pair.point(PI).r1 - 1.25).abs() < 1e-14);
}

#[test]
fn log_spirals_mate_with_log_spirals() {
    let (a, k, c) = (0.2, 0.3, 1.0);
    let pair = log_spiral_pair(a, k, c, 1.5);
    let p0 = pair.point(0.0);
    for i in 1..=30 {
        let p = pair.point(1.5 * i as f64 / 30.0);
        // r2 = r2(0) e^{−kθ2}: dr2/dθ2 = −dr1/dθ1 · r2/r1 = −k r2.
        let expect = p0.r2 * (-k * p.theta2).exp();
        assert!((p.r2 - expect).abs() < 1e-12, "{} vs {expect}", p.r2);
        // Constant transmission angle atan(k) on both curves.
        assert!(((p.dr1 / p.r1) - k).abs() < 1e-13 && ((p.dr2 / p.r2) + k).abs() < 1e-12);
    }
}

#[test]
fn sine_gear_ratio_is_k_cos_theta() {
    let k = 0.8;
    let pair = sine_pair(k, 1.0);
    for i in -10..=10 {
        let t = 1.4 * i as f64 / 10.0;
        let p = pair.point(t);
        assert!((p.n - k * t.cos()).abs() < 1e-15);
        assert!((p.theta2 - k * t.sin()).abs() < 1e-15);
        assert!((p.r1 + p.r2 - 1.0).abs() < 1e-15);
    }
}

/// The driven cam is band-wrapped too: it turns the design range (the slew
/// and both margins) whatever the law, and a pair whose range exceeds the
/// band limit is no pair to build even where the driving cam's turn is
/// small (c2 ≫ c1 makes the driving cam turn less than the driven one).
#[test]
fn a_driven_cam_beyond_the_band_limit_is_reported() {
    let gear = |slew_deg: f64| {
        SlewGear::new(
            Law::Hyperbolic { c1: 2.0, c2: 8.0 },
            0.1,
            0.0,
            slew_deg.to_radians(),
            5f64.to_radians(),
            GearLimits::default(),
        )
        .check()
    };
    let names = |r: &slewgear::gear::GearReport| -> Vec<String> {
        r.violations
            .iter()
            .map(|v| v.split(':').next().unwrap().to_string())
            .collect()
    };
    let ok = gear(290.0);
    assert!((ok.driven_extent.to_degrees() - 300.0).abs() < 1e-9);
    assert!(ok.cam_extent < ok.driven_extent);
    assert!(
        !names(&ok).contains(&"driven_extent".to_string()),
        "{:?}",
        ok.violations
    );
    let wide = gear(330.0);
    assert!((wide.driven_extent.to_degrees() - 340.0).abs() < 1e-9);
    assert!(!wide.feasible);
    assert!(
        names(&wide).contains(&"driven_extent".to_string()),
        "{:?}",
        wide.violations
    );
    assert!(!names(&wide).contains(&"full_revolution.driven".to_string()));
    let twice = gear(720.0);
    assert!(
        names(&twice).contains(&"full_revolution.driven".to_string()),
        "{:?}",
        twice.violations
    );
}
