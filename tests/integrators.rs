//! Accuracy first: every integrator, at the setting the design run verifies
//! with, reproduces a DOP853 reference that is itself converged under
//! refinement — on both structures, on the noncircular slew with G₀.

mod common;

use slewgear::sim::integrator::Method;
use slewgear::sim::{JointMetrics, SimSettings};
use slewgear::study::{Study, TwoBeamStudy};

/// Every metric of a joint with the scale its error is judged against
/// (angles: the slew; deflections: the tip peak; voltage: its limit;
/// everything else: its own size) and whether it is an integral (or a
/// final value) rather than a maximum over time or an event time.
fn metric_rows(j: &JointMetrics, span: f64, e_max: f64) -> Vec<(&'static str, f64, f64, bool)> {
    let tip = j.tip_peak;
    vec![
        ("final_error", j.final_error, span, true),
        ("undershoot", j.undershoot, 1.0, false),
        ("overshoot", j.overshoot, 1.0, false),
        ("peak_rate", j.peak_rate, j.peak_rate, false),
        ("tip_peak", j.tip_peak, tip, false),
        ("residual_tip", j.residual_tip, tip, false),
        ("tip_rms", j.tip_rms, j.tip_rms, true),
        ("tip_ise", j.tip_ise, j.tip_ise, true),
        ("peak_voltage", j.peak_voltage, e_max, false),
        ("peak_current", j.peak_current, j.peak_current, false),
        (
            "electrical_energy",
            j.electrical_energy,
            j.electrical_energy,
            true,
        ),
        ("peak_torque", j.peak_torque, j.peak_torque, false),
        (
            "motor_angle_final",
            j.motor_angle_final,
            j.motor_angle_final,
            true,
        ),
        ("driver_angle_final", j.driver_angle_final, span, true),
        ("theta_max", j.theta_max, span, false),
        ("theta_min", j.theta_min, span, false),
        ("settling_time", j.settling_time.unwrap_or(0.0), 10.0, false),
    ]
}

/// Largest scaled differences (integrals, maxima) between two runs.
fn worst(
    a: &[JointMetrics],
    b: &[JointMetrics],
    spans: &[f64],
    e_max: f64,
) -> ((f64, String), (f64, String)) {
    let (mut wi, mut wm) = ((0.0, String::new()), (0.0, String::new()));
    for (k, (ja, jb)) in a.iter().zip(b).enumerate() {
        let rb = metric_rows(jb, spans[k], e_max);
        for ((name, x, _, integral), (_, y, scale, _)) in
            metric_rows(ja, spans[k], e_max).into_iter().zip(rb)
        {
            let e = (x - y).abs() / scale.abs().max(1e-300);
            let w = if integral { &mut wi } else { &mut wm };
            if e > w.0 {
                *w = (e, format!("joint {k} {name}"));
            }
        }
    }
    (wi, wm)
}

fn settings(method: Method, rtol: f64, samples: usize) -> SimSettings {
    SimSettings {
        integrator: method,
        rtol,
        atol: rtol * 1e-2,
        samples_per_step: samples,
        ..SimSettings::default()
    }
}

/// Runs of one structure: (joints' metrics, quadratic index).
type Runner<'a> = Box<dyn Fn(&SimSettings) -> (Vec<JointMetrics>, f64) + 'a>;

fn check_structure(run: Runner<'_>, spans: &[f64], e_max: f64) {
    // The reference is converged: rtol 1e-12 against 1e-13 differs by
    // less than a tenth of the tolerances the integrators are held to.
    let (r12, q12) = run(&settings(Method::Dop853, 1e-12, 8));
    let (r13, q13) = run(&settings(Method::Dop853, 1e-13, 8));
    let (wi, wm) = worst(&r12, &r13, spans, e_max);
    assert!(wi.0 < 1e-8, "reference integrals not converged: {wi:?}");
    assert!(wm.0 < 1e-7, "reference maxima not converged: {wm:?}");
    assert!(
        (q12 - q13).abs() < 1e-8 * q13,
        "quadratic index {q12} vs {q13}"
    );
    // Integrals within 1e-7 relative, maxima and event times within 1e-6
    // of their scale, for every integrator at rtol 1e-10 with 8 samples a
    // step (the verification setting).
    for method in [Method::Dopri5, Method::Dop853, Method::Lawson5] {
        let (r, q) = run(&settings(method, 1e-10, 8));
        let (wi, wm) = worst(&r, &r13, spans, e_max);
        assert!(wi.0 < 1e-7, "{method:?} integrals: {wi:?}");
        assert!(wm.0 < 1e-6, "{method:?} maxima: {wm:?}");
        assert!((q - q13).abs() < 1e-7 * q13, "{method:?} quadratic index");
    }
}

#[test]
fn one_beam_integrators_reproduce_the_converged_reference() {
    let s = common::one_beam_study();
    let g = s.lqr.g0.clone();
    let span = (s.noncircular.target - s.noncircular.start).abs();
    let e_max = s.noncircular.drive.motor.e_max;
    let run: Runner<'_> = Box::new(|set: &SimSettings| {
        let (r, _) = slewgear::sim::simulate_one_beam(
            &s.noncircular,
            &g,
            &s.q_diag,
            s.r,
            set,
            Default::default(),
        )
        .unwrap();
        (vec![r.joint], r.quadratic_index)
    });
    check_structure(run, &[span], e_max);
}

#[test]
fn two_beam_integrators_reproduce_the_converged_reference() {
    let p = common::two_beam_problem();
    let s = TwoBeamStudy::new(&p).unwrap();
    let g = s.lqr.g0.clone();
    let plant = &s.noncircular;
    let spans: Vec<f64> = (0..2)
        .map(|j| (plant.target[j] - plant.start[j]).abs())
        .collect();
    let e_max = plant.drives[0].motor.e_max;
    let run: Runner<'_> = Box::new(|set: &SimSettings| {
        let r = slewgear::sim::two_beam::simulate_two_beam(plant, &g, &s.q_diag, s.r, set).unwrap();
        (r.joints, r.quadratic_index)
    });
    check_structure(run, &spans, e_max);
}

/// The design run's choice: with `auto` it measures both pairs and records
/// them; the problem's own choice is kept without measuring.
#[test]
fn a_study_takes_the_integrator_it_is_given() {
    let mut study = Study::new(&common::one_beam_problem()).unwrap();
    assert_eq!(
        study.settings().integrator,
        Method::Dop853,
        "auto → DOP853 for single slews"
    );
    study.set_integrator(Method::Dopri5);
    assert_eq!(study.settings().integrator, Method::Dopri5);
}
