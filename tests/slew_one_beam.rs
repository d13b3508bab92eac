//! One-beam slews against independent results.

mod common;

use slewgear::sim::integrator::Method;
use slewgear::sim::{RunOptions, SimSettings};

/// Circular gears, no saturation: the closed loop is LTI, so the state at
/// every step end must equal expm(A_cl t)·x0 (nalgebra's Padé matrix
/// exponential) to 1e-8 (absolute, on states of size ≤ π/2), run at
/// rtol 1e-12 so the integrator's error is well below that — for every
/// integrator. The exponential one propagates this loop exactly, so only
/// its running integrals (quadratic in the state) set its steps: far fewer
/// than DOPRI5's.
#[test]
fn circular_slew_matches_the_matrix_exponential() {
    let (steps_rk, _) = circular_against_expm(Method::Dopri5);
    let (steps_exp, _) = circular_against_expm(Method::Lawson5);
    circular_against_expm(Method::Dop853);
    assert!(
        3 * steps_exp < steps_rk,
        "lawson5 {steps_exp} steps, dopri5 {steps_rk}"
    );
}

fn circular_against_expm(method: Method) -> (usize, f64) {
    let s = common::one_beam_study();
    let plant = &s.circular;
    let g = s.lqr.g0.clone();
    let (a, b) = plant.linearise();
    let acl = &a - &b * &g * &plant.cf;
    let settings = SimSettings {
        integrator: method,
        rtol: 1e-12,
        atol: 1e-14,
        ..SimSettings::default()
    };
    let opts = RunOptions {
        step_states: true,
        ..RunOptions::default()
    };
    let (res, trace) =
        slewgear::sim::simulate_one_beam(plant, &g, &s.q_diag, s.r, &settings, opts).unwrap();
    assert!(
        res.joint.peak_voltage < 24.0,
        "the test needs an unsaturated slew"
    );
    let dof = plant.dof();
    let mut x0 = nalgebra::DVector::zeros(2 * dof);
    x0[0] = plant.start - plant.target;
    let mut worst: f64 = 0.0;
    for (t, y) in trace.step_states.iter().step_by(37) {
        let x = (&acl * *t).exp() * &x0;
        for i in 0..2 * dof {
            let yi = if i == 0 { y[0] - plant.target } else { y[i] };
            worst = worst.max((yi - x[i]).abs());
        }
    }
    assert!(worst < 1e-8, "{method:?}: max deviation {worst:e}");
    (res.steps, worst)
}

/// Tightening rtol tenfold (1e-7 → 1e-8) changes each metric by less than
/// the quoted tolerance, relative to the metric's scale (angles: the slew;
/// deflections: tip_peak; voltages: e_max; integrals: their own value):
/// 1e-7 for integrals and final values (measured ≤ 4e-8), 5e-6 for maxima
/// over time, which also carry the dense-output sampling error (4 samples a
/// step with parabolic refinement; measured ≤ 1.7e-6).
#[test]
fn metrics_converge_under_tolerance_refinement() {
    let s = common::one_beam_study();
    let g = s.lqr.g0.clone();
    for plant in [&s.circular, &s.noncircular] {
        let run = |rtol: f64| {
            let set = SimSettings {
                rtol,
                atol: rtol * 1e-2,
                ..SimSettings::default()
            };
            slewgear::sim::simulate_one_beam(plant, &g, &s.q_diag, s.r, &set, RunOptions::default())
                .unwrap()
                .0
        };
        let (a, b) = (run(1e-7), run(1e-8));
        let (ja, jb) = (&a.joint, &b.joint);
        let span = std::f64::consts::FRAC_PI_2;
        let tip = jb.tip_peak;
        const FIN: f64 = 1e-7;
        const MAX: f64 = 5e-6;
        let checks = [
            ("final_error", ja.final_error, jb.final_error, span, FIN),
            (
                "settle_band_error",
                ja.settle_band_error,
                jb.settle_band_error,
                1.0,
                MAX,
            ),
            ("undershoot", ja.undershoot, jb.undershoot, 1.0, MAX),
            ("overshoot", ja.overshoot, jb.overshoot, 1.0, MAX),
            ("peak_rate", ja.peak_rate, jb.peak_rate, jb.peak_rate, MAX),
            ("tip_peak", ja.tip_peak, jb.tip_peak, tip, MAX),
            ("residual_tip", ja.residual_tip, jb.residual_tip, tip, MAX),
            ("tip_rms", ja.tip_rms, jb.tip_rms, jb.tip_rms, FIN),
            ("tip_ise", ja.tip_ise, jb.tip_ise, jb.tip_ise, FIN),
            ("peak_voltage", ja.peak_voltage, jb.peak_voltage, 24.0, MAX),
            (
                "peak_current",
                ja.peak_current,
                jb.peak_current,
                jb.peak_current,
                MAX,
            ),
            (
                "electrical_energy",
                ja.electrical_energy,
                jb.electrical_energy,
                jb.electrical_energy,
                FIN,
            ),
            (
                "peak_torque",
                ja.peak_torque,
                jb.peak_torque,
                jb.peak_torque,
                MAX,
            ),
            (
                "motor_angle_final",
                ja.motor_angle_final,
                jb.motor_angle_final,
                jb.motor_angle_final,
                FIN,
            ),
            (
                "driver_angle_final",
                ja.driver_angle_final,
                jb.driver_angle_final,
                span,
                FIN,
            ),
            (
                "quadratic_index",
                a.quadratic_index,
                b.quadratic_index,
                b.quadratic_index,
                FIN,
            ),
        ];
        for (name, x, y, scale, tol) in checks {
            let rel = (x - y).abs() / scale;
            assert!(rel < tol, "{name}: {x} vs {y} (rel {rel:e})");
        }
        let (ta, tb) = (ja.settling_time.unwrap(), jb.settling_time.unwrap());
        assert!((ta - tb).abs() < 1e-4, "settling_time {ta} vs {tb}");
    }
}

/// The reference cases of MODEL.md §8: the circular LQR case slews in
/// roughly 5–6 s and leaves about 1.5e-4 m of residual vibration.
#[test]
fn reference_cases_behave_as_the_specification_says() {
    let s = common::one_beam_study();
    let g = s.lqr.g0.clone();
    let (c, _) = s.simulate(&s.circular, &g, RunOptions::default()).unwrap();
    let ts = c.joint.settling_time.unwrap();
    assert!((5.0..6.0).contains(&ts), "settling {ts}");
    assert!(
        (1.3e-4..1.7e-4).contains(&c.joint.residual_tip),
        "{}",
        c.joint.residual_tip
    );
    assert!(c.joint.gear_range_exit.is_none());
    // Driving-gear angle for circular n0 = 1 equals the joint angle; the
    // motor turns 15× as much.
    assert!(
        (c.joint.driver_angle_final - (std::f64::consts::FRAC_PI_2 - c.joint.final_error)).abs()
            < 1e-9
    );
    assert!((c.joint.motor_angle_final - 15.0 * c.joint.driver_angle_final).abs() < 1e-7);
    // Noncircular pair c1 = 1.2, c2 = 1.2 + π/4 with the same G₀: the driver
    // turns by θ1(θ(T)) = (c1θ + θ²/2)/c2 (integrated vs geometric).
    let (n, _) = s
        .simulate(&s.noncircular, &g, RunOptions::default())
        .unwrap();
    let th = std::f64::consts::FRAC_PI_2 - n.joint.final_error;
    let geo = s.noncircular.drive.gear.driving_angle(th);
    assert!(
        (n.joint.driver_angle_final - geo).abs() < 1e-6,
        "{} vs {geo}",
        n.joint.driver_angle_final
    );
}

/// Replaying the recorded step sequence reproduces the adaptive run exactly.
#[test]
fn replay_is_bit_identical() {
    let s = common::one_beam_study();
    let g = s.lqr.g0.clone();
    let opts = RunOptions {
        record_steps: true,
        ..RunOptions::default()
    };
    let (a, ta) = s.simulate(&s.noncircular, &g, opts).unwrap();
    let opts = RunOptions {
        replay: Some(&ta.steps),
        ..RunOptions::default()
    };
    let (b, _) = s.simulate(&s.noncircular, &g, opts).unwrap();
    assert_eq!(a.joint, b.joint);
    assert_eq!(a.quadratic_index.to_bits(), b.quadratic_index.to_bits());
}

/// A heavily damped loop (30× G₀'s tachometer gain: a fast real pole) at
/// the scoring tolerance: the exponential integrator's steps are capped so
/// that exp(−τA) of the fast pole stays bounded — uncapped, its stage
/// values grew as e^{|α|h} and the maxima read on the dense output came
/// out as 1e19 (found by a design run of one_beam_payload). Its maxima
/// agree with DOP853 at rtol 1e-10 within 1e-4 of the slew (the scoring
/// accuracy) and its integrals within 1e-5.
#[test]
fn the_exponential_integrator_stays_accurate_on_a_stiff_loop() {
    let s = common::one_beam_study();
    let mut g = s.lqr.g0.clone();
    g[(0, 1)] *= 30.0;
    let run = |integrator, rtol: f64, samples| {
        let set = SimSettings {
            integrator,
            rtol,
            atol: rtol * 1e-2,
            samples_per_step: samples,
            ..SimSettings::default()
        };
        slewgear::sim::simulate_one_beam(
            &s.noncircular,
            &g,
            &s.q_diag,
            s.r,
            &set,
            RunOptions::default(),
        )
        .unwrap()
        .0
    };
    let (a, b) = (run(Method::Lawson5, 1e-7, 4), run(Method::Dop853, 1e-10, 8));
    let span = (s.noncircular.target - s.noncircular.start).abs();
    assert!(
        (a.joint.undershoot - b.joint.undershoot).abs() < 1e-4,
        "{} vs {}",
        a.joint.undershoot,
        b.joint.undershoot
    );
    assert!((a.joint.theta_max - b.joint.theta_max).abs() < 1e-4 * span);
    assert!((a.joint.residual_tip - b.joint.residual_tip).abs() < 1e-4 * b.joint.tip_peak);
    assert!(((a.joint.tip_ise - b.joint.tip_ise) / b.joint.tip_ise).abs() < 1e-5);
}

/// A scoring slew that leaves out the motion signals (`without_motion`:
/// no rate row, acceleration, ratio or voltage per sample) gives every
/// other metric to the bit — the windowed maxima and their candidate
/// peaks too, which the optimiser reads — with the rate, voltage, current
/// and torque peaks NaN; a run keeping a history samples them anyway.
/// For each integrator (the exponential one maps its samples its own way).
#[test]
fn leaving_out_the_motion_signals_changes_no_other_metric() {
    let s = common::one_beam_study();
    let g = s.lqr.g0.clone();
    for method in [Method::Dopri5, Method::Dop853, Method::Lawson5] {
        let set = SimSettings::default().with_method(method);
        let run = |without_motion: bool, history: bool| {
            let opts = RunOptions {
                without_motion,
                history,
                ..RunOptions::default()
            };
            slewgear::sim::simulate_one_beam(&s.noncircular, &g, &s.q_diag, s.r, &set, opts)
                .unwrap()
                .0
        };
        let (full, lean) = (run(false, false), run(true, false));
        let j = &lean.joint;
        for (name, v) in [
            ("peak_rate", j.peak_rate),
            ("peak_voltage", j.peak_voltage),
            ("peak_current", j.peak_current),
            ("peak_torque", j.peak_torque),
        ] {
            assert!(v.is_nan(), "{method:?}: {name} = {v} without motion");
        }
        let mut filled = lean.joint.clone();
        filled.peak_rate = full.joint.peak_rate;
        filled.peak_voltage = full.joint.peak_voltage;
        filled.peak_current = full.joint.peak_current;
        filled.peak_torque = full.joint.peak_torque;
        assert_eq!(filled, full.joint, "{method:?}");
        assert_eq!(
            lean.quadratic_index.to_bits(),
            full.quadratic_index.to_bits()
        );
        assert_eq!(
            (lean.steps, lean.evaluations),
            (full.steps, full.evaluations)
        );
        let with_history = run(true, true);
        assert_eq!(with_history.joint, full.joint, "{method:?}: a history run");
    }
}
