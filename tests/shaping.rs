//! The shaped reference (MODEL.md §7a) through both slew kernels: time
//! invariance of a delayed step, the replayed (frozen) discretisation
//! stretched smoothly when the shaper's switch times move, and what a ZVD
//! shaper does to the vibration of the mode it was designed for.

mod common;

use slewgear::model::shaper::Impulse;
use slewgear::model::Shaper;
use slewgear::sim::{RunOptions, SimError, SimSettings};
use slewgear::study::{Plant, Study};

fn tight() -> SimSettings {
    SimSettings {
        rtol: 1e-10,
        atol: 1e-12,
        ..SimSettings::default()
    }
}

fn delayed(tau: f64) -> Shaper {
    Shaper {
        impulses: vec![Impulse {
            t: tau,
            amplitude: 1.0,
        }],
        mode: None,
    }
}

/// A step delayed by τ is the undelayed slew shifted by τ: the plant rests
/// at the start until the reference moves (no force acts there), so every
/// integral and every maximum is the same when horizon and T_req move with
/// it. Tolerance 1e-7 relative: two runs at rtol 1e-10 with different step
/// sequences.
#[test]
fn a_delayed_step_is_the_same_slew_later() {
    let p = common::one_beam_problem();
    let study = Study::new(&p).unwrap();
    let g = study.lqr().g0.clone();
    let base = study.circular();
    let tau = 0.37;
    let mut later = common::one_beam_study().circular;
    later.shaper = delayed(tau);
    later.horizon += tau;
    later.required_time += tau;
    let set = tight();
    let a = study
        .run(&base, &g, RunOptions::default(), Some(&set))
        .unwrap();
    let b = study
        .run(&Plant::from(later), &g, RunOptions::default(), Some(&set))
        .unwrap();
    let (ja, jb) = (&a.metrics.joints[0], &b.metrics.joints[0]);
    let close = |x: f64, y: f64, what: &str| {
        assert!(
            (x - y).abs() <= 1e-7 * x.abs().max(y.abs()) + 1e-15,
            "{what}: {x} vs {y}"
        )
    };
    close(ja.tip_ise, jb.tip_ise, "tip_ise");
    close(ja.electrical_energy, jb.electrical_energy, "energy");
    close(ja.overshoot, jb.overshoot, "overshoot");
    close(ja.residual_tip, jb.residual_tip, "residual_tip");
    close(ja.tip_peak, jb.tip_peak, "tip_peak");
    close(
        ja.settling_time.unwrap() + tau,
        jb.settling_time.unwrap(),
        "settling time",
    );
}

/// Replaying a shaped slew's step sequence at a shaper whose switch times
/// moved stretches each leg: the replayed objective is then a smooth
/// function of ω (second differences at round-off level), and its slope
/// agrees with the slope of tight adaptive slews to 1e-3 (those carry
/// integration error ~1e-9 over a difference of 2e-3 relative).
#[test]
fn a_replayed_shaped_slew_is_smooth_in_the_switch_times() {
    let p = common::one_beam_problem();
    let study = Study::new(&p).unwrap();
    let g = study.lqr().g0.clone();
    let base = study.circular();
    let s0 = study.zvd_shaper(&base, &g, None);
    let m = s0
        .mode
        .expect("the circular LQR loop has a lightly damped mode");
    let at = |scale: f64| base.with_shaper(Shaper::zvd(m.omega * scale, m.zeta).unwrap());
    let rec = study
        .run(
            &at(1.0),
            &g,
            RunOptions {
                record_steps: true,
                ..RunOptions::default()
            },
            None,
        )
        .unwrap();
    assert_eq!(rec.plan.legs.len(), 4, "0, Δ, 2Δ, T_req, T");
    let replayed = |scale: f64| {
        study
            .run(
                &at(scale),
                &g,
                RunOptions {
                    replay: Some(&rec.plan),
                    ..RunOptions::default()
                },
                None,
            )
            .unwrap()
            .metrics
            .joints[0]
            .tip_ise
    };
    let h = 1e-4;
    let (fm, f0, fp) = (replayed(1.0 - h), replayed(1.0), replayed(1.0 + h));
    assert_eq!(
        f0, rec.metrics.joints[0].tip_ise,
        "replay at the base point"
    );
    let slope = (fp - fm) / (2.0 * h);
    let curvature = (fp - 2.0 * f0 + fm) / (h * h);
    assert!(
        curvature.abs() * h < 1e-2 * slope.abs(),
        "not smooth: slope {slope:e}, curvature {curvature:e}"
    );
    let set = tight();
    let adaptive = |scale: f64| {
        study
            .run(&at(scale), &g, RunOptions::default(), Some(&set))
            .unwrap()
            .metrics
            .joints[0]
            .tip_ise
    };
    let big = 1e-3;
    let exact = (adaptive(1.0 + big) - adaptive(1.0 - big)) / (2.0 * big);
    assert!(
        (slope - exact).abs() < 1e-3 * exact.abs(),
        "{slope:e} vs {exact:e}"
    );
}

/// A frozen sequence of another leg structure is refused, not misread.
#[test]
fn a_plan_of_other_legs_is_refused() {
    let p = common::one_beam_problem();
    let study = Study::new(&p).unwrap();
    let g = study.lqr().g0.clone();
    let base = study.circular();
    let rec = study
        .run(
            &base,
            &g,
            RunOptions {
                record_steps: true,
                ..RunOptions::default()
            },
            None,
        )
        .unwrap();
    let shaped = base.with_shaper(study.zvd_shaper(&base, &g, None));
    let err = study
        .run(
            &shaped,
            &g,
            RunOptions {
                replay: Some(&rec.plan),
                ..RunOptions::default()
            },
            None,
        )
        .unwrap_err();
    assert!(matches!(err, SimError::PlanMismatch(2, 4)), "{err}");
}

/// The ZVD shaper of the mode with the largest residue in the tip
/// deflection lowers the tip's integrated square deflection at the same
/// gains, on both structures (the loop is nonlinear — saturation, the gear
/// law — so this is the physical expectation, not an identity). It need
/// not lower `residual_tip`: after T_req the vibration left is that of
/// the lightly damped higher modes, the shaped mode (ζ ≈ 0.3 on one_beam)
/// has decayed by then.
#[test]
fn the_zvd_shaper_lowers_the_tip_deflection() {
    for p in [common::one_beam_problem(), common::two_beam_problem()] {
        let study = Study::new(&p).unwrap();
        let g = study.lqr().g0.clone();
        let base = study.circular();
        let sh = study.zvd_shaper(&base, &g, None);
        let m = sh.mode.expect("a lightly damped mode");
        assert!(m.zeta > 0.0 && m.zeta < std::f64::consts::FRAC_1_SQRT_2);
        let run = |pl: &Plant| {
            study
                .run(pl, &g, RunOptions::default(), None)
                .unwrap()
                .metrics
                .joints
                .iter()
                .map(|j| j.tip_ise)
                .sum::<f64>()
        };
        let (plain, shaped) = (run(&base), run(&base.with_shaper(sh)));
        // one_beam shapes its 29 rad/s first mode, which carries most of
        // the deflection (−21 % measured); two_beam a 97 rad/s mode whose
        // ringing is a small part of a deflection that is mostly the
        // quasi-static response to the slew's acceleration (−3 %).
        let bar = if p.name == "one_beam" { 0.9 } else { 1.0 };
        assert!(shaped < bar * plain, "{}: {shaped:e} vs {plain:e}", p.name);
    }
}
