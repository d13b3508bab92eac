//! Property tests of the rolling identities over random laws (MODEL.md §1).

use proptest::prelude::*;
use slewgear::gear::{GearPair, Law, Poly};
use slewgear::num::Pchip;

/// Central-difference check of r1 dθ1 = r2 dθ2 and of the analytic radius
/// derivatives. h = 1e-5 makes the O(h²) truncation ≈ 1e-10 relative, well
/// under the 1e-7 tolerance, and round-off (1e-16/h ≈ 1e-11) too.
fn rolling_identities(pair: &GearPair, s: f64) {
    let h = 1e-5;
    let (a, p, b) = (pair.point(s - h), pair.point(s), pair.point(s + h));
    assert!((p.r1 + p.r2 - pair.c).abs() < 1e-12 * pair.c);
    let d1 = (b.theta1 - a.theta1) / (2.0 * h);
    let d2 = (b.theta2 - a.theta2) / (2.0 * h);
    let scale = (p.r1 * d1).abs().max(1e-12);
    assert!(
        (p.r1 * d1 - p.r2 * d2).abs() < 1e-7 * scale,
        "rolling at s = {s}"
    );
    // dr1/dθ1 from samples: (Δr1/Δs)/(Δθ1/Δs).
    let fd1 = (b.r1 - a.r1) / (b.theta1 - a.theta1);
    assert!((fd1 - p.dr1).abs() < 1e-6 * (p.dr1.abs() + p.r1));
    let fd2 = (b.r2 - a.r2) / (b.theta2 - a.theta2);
    assert!((fd2 - p.dr2).abs() < 1e-6 * (p.dr2.abs() + p.r2));
}

/// A fixed seed, so a clean clone's `cargo test` is the same run every
/// time (failures found are kept in `gear_props.proptest-regressions`); a
/// long random search is `PROPTEST_CASES=20000 PROPTEST_RNG_SEED=<n> cargo
/// test --release --test gear_props` (the environment overrides both).
fn config() -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(48);
    let seed = std::env::var("PROPTEST_RNG_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20261215);
    ProptestConfig {
        cases,
        rng_seed: proptest::test_runner::RngSeed::Fixed(seed),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn hyperbolic_laws_roll(c1 in 0.2f64..5.0, c2 in 0.1f64..5.0, c in 0.01f64..10.0, s in 0.0f64..1.5) {
        let pair = GearPair::new(c, Law::Hyperbolic { c1, c2 }, -0.1, 1.7);
        rolling_identities(&pair, s);
        let (a, b) = pair.arc_lengths(-0.1, 1.6);
        prop_assert!(((a - b) / a).abs() < 1e-9, "arc mismatch {}", (a - b) / a);
    }

    #[test]
    fn polynomial_input_ratio_laws_roll(a0 in 0.3f64..3.0, a1 in -0.2f64..0.2, a2 in -0.1f64..0.1, s in 0.0f64..1.0) {
        let pair = GearPair::new(1.0, Law::InputRatio(Poly(vec![a0, a1, a2])), -0.2, 1.2);
        rolling_identities(&pair, s);
        let (a, b) = pair.arc_lengths(0.0, 1.0);
        prop_assert!(((a - b) / a).abs() < 1e-9, "arc mismatch {}", (a - b) / a);
    }

    #[test]
    fn table_laws_roll(n0 in 0.3f64..3.0, n1 in 0.3f64..3.0, n2 in 0.3f64..3.0, s in 0.05f64..1.4) {
        // Knots at 0, 0.75, 1.5 rad; the table law needs a numerical θ1(θ2).
        let t = Pchip::new(vec![0.0, 0.75, 1.5], vec![n0, n1, n2]);
        let pair = GearPair::new(0.1, Law::RatioTable(t), -0.1, 1.6);
        rolling_identities(&pair, s);
        // Arc lengths over a knot too: the angle map is integrated piecewise.
        let (a, b) = pair.arc_lengths(0.0, 1.5);
        prop_assert!(((a - b) / a).abs() < 1e-9, "arc mismatch {}", (a - b) / a);
    }

    /// Just past a knot, where the law is only C¹ (the defect seen on other
    /// seeds: s = 0.7512 with n = [0.3, 0.3, 2.82]).
    #[test]
    fn table_laws_roll_next_to_their_knots(n0 in 0.3f64..3.0, n1 in 0.3f64..3.0, n2 in 0.3f64..3.0, ds in 1.0e-4f64..3.0e-3) {
        let t = Pchip::new(vec![0.0, 0.75, 1.5], vec![n0, n1, n2]);
        let pair = GearPair::new(0.1, Law::RatioTable(t), -0.1, 1.6);
        rolling_identities(&pair, 0.75 + ds);
        rolling_identities(&pair, 0.75 - ds);
    }

    /// A narrow end segment (a table whose first or last two points are
    /// nearly at the same angle): its angle map and arc lengths stay finite
    /// over the whole span the pair is built for, and the arcs agree where
    /// the ratio is continuous across the segment. The ratio was
    /// extrapolated as the end segment's cubic, which grows as ((t − x)/h)³
    /// and was NaN 0.5 rad past a 1e-11 rad segment (a hostile-input
    /// probe's find). A jump across the segment (no gear can be cut from
    /// it) must stay finite too.
    #[test]
    fn table_laws_with_a_narrow_end_segment_stay_finite(
        n0 in 0.3f64..3.0, n1 in 0.3f64..3.0, n2 in 0.3f64..3.0, jump in 0.3f64..3.0,
        w in 1.0e-13f64..1.0e-6, at_end in any::<bool>(), jumps in any::<bool>(),
    ) {
        let edge = if jumps { jump } else { n0 };
        let (x, y) = if at_end {
            (vec![0.0, 0.75, 1.5 - w, 1.5], vec![n1, n2, n0, edge])
        } else {
            (vec![0.0, w, 0.75, 1.5], vec![edge, n0, n1, n2])
        };
        let pair = GearPair::new(0.1, Law::RatioTable(Pchip::new(x, y)), -0.6, 2.1);
        for k in 0..=54 {
            let s = -0.6 + 0.05 * k as f64;
            prop_assert!(pair.other_angle(s).is_finite(), "θ1({s}) not finite");
        }
        let (a, b) = pair.arc_lengths(0.0, 1.5);
        prop_assert!(a.is_finite() && b.is_finite(), "arc lengths {a}, {b}");
        if !jumps {
            prop_assert!(((a - b) / a).abs() < 1e-9, "arc mismatch {}", (a - b) / a);
        }
    }
}
