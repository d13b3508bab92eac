//! A slew that blows up is a failed slew, never a set of metrics.
//!
//! An unstable closed loop can grow for the whole horizon without leaving
//! f64: a design point of a one-mode problem reached tip deflections of
//! 1e16 m, and the quadrature of their squares gave a tip ISE of −1e29,
//! which the optimiser took for its best point. The engine now refuses a
//! slew whose tip deflects beyond its link's length (the linear beam
//! model no longer holds there), and the optimiser sees a failed
//! evaluation.

mod common;

use serde_json::Value;
use std::process::Command;

/// `slewgear simulate PROBLEM --design FILE` with the committed design's
/// gains multiplied by `factor`: (exit code, stderr).
fn simulate_with_gains(problem: &str, design: &str, factor: f64, tag: &str) -> (i32, String) {
    let mut d: Value = serde_json::from_str(&std::fs::read_to_string(design).unwrap()).unwrap();
    for row in d["gains"].as_array_mut().unwrap() {
        for g in row.as_array_mut().unwrap() {
            *g = Value::from(factor * g.as_f64().unwrap());
        }
    }
    let dir = common::scratch(&format!("slewgear_diverged_{tag}_"));
    let f = dir.path().join("design.json");
    std::fs::write(&f, d.to_string()).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .args(["simulate", problem, "--design", f.to_str().unwrap()])
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// one_beam's design gains ×20: the beam's tip swings to 1.46 m, past the
/// beam's length of 1 m. The slew fails (exit 1) and says why. The gains
/// reversed leave the loop unstable too, but the amplifier's saturation
/// bounds the swing: that slew is simulated as before, its instability
/// noted. (The two-beam kernel runs the same engine check, with each
/// link's length; its committed gains ×±20 saturate short of a link's
/// length, or end in a step-size underflow first.)
#[test]
fn a_slew_whose_tip_swings_past_the_beam_fails_and_says_so() {
    let (code, err) = simulate_with_gains(
        "problems/one_beam.json",
        "results/one_beam/design.json",
        20.0,
        "one",
    );
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("noncircular slew failed: the slew blew up: link 1's tip deflected")
            && err.contains("beyond the link's length of 1 m, where the linear beam model"),
        "{err}"
    );
    let (code, err) = simulate_with_gains(
        "problems/one_beam.json",
        "results/one_beam/design.json",
        -1.0,
        "one_bounded",
    );
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("is not stable at the target"), "{err}");
}

/// Where it was found: the tiny problem (one mode, one gauge;
/// `common::tiny_problem`), its circular case 3's first trial step from
/// the start (n0 = 1, the LQR gains) to n0 = 1.70. The trial is scored by
/// replaying the start's DOPRI5 steps, and that replay blew up: f =
/// −1.3e50, taken for the best point of the run. Now the replay is a
/// failed slew (the tip far beyond the beam's 1 m), and the optimiser
/// evaluates such a trial afresh (`Counted::eval_trial`): the point's own
/// slew is well behaved.
#[test]
fn a_replay_that_blows_up_fails_where_the_points_own_slew_does_not() {
    use slewgear::design::problem::GearVariables;
    use slewgear::design::SlewDesign;
    use slewgear::opt::NlpProblem;
    use slewgear::sim::integrator::Method;
    use slewgear::study::Study;
    let dir = common::scratch("slewgear_diverged_tiny_");
    let p = slewgear::problem::load(&common::tiny_problem(dir.path())).unwrap();
    let mut study = Study::new(&p).unwrap();
    // As its design run chose: DOP853, whose candidate-peak form scores
    // with DOPRI5 (`design::accuracy::peaks_method`).
    study.set_integrator(Method::Dop853);
    let mut dp = SlewDesign::new(&study, GearVariables::Ratio, 1.0).unwrap();
    dp.set_form(slewgear::problem::TimeMaxima::Peaks);
    let x0 = dp.start_point();
    assert_eq!(x0, [1.0, 1.0, 1.0, -1.0]);
    let ctx = dp.derivative_context(&x0).unwrap();
    let x = [
        1.7001065235054196,
        0.5836379997351089,
        0.9138132144640363,
        -1.005536719843101,
    ];
    match dp.evaluate_near(&ctx, &x) {
        Err(e) => assert!(e.0.contains("the slew blew up"), "{}", e.0),
        Ok(e) => panic!("a replay that blew up gave f = {:e}", e.f),
    }
    let own = dp.evaluate(&x).unwrap();
    assert!(own.f > 0.0 && own.f < 1.0, "{}", own.f);
}

/// The two-beam kernel runs the same check with each link's own length:
/// link 2 (0.4 m) released from a first-mode deflection of about 0.44 m
/// at its tip, no feedback, for 10 ms, fails as link 2, whose length it
/// names, while link 1 (0.6 m) stays within its own. (Released from
/// 0.5 m, the run ends first in a step-size underflow at 25 ms: the
/// check reads the finished run's peaks.)
#[test]
fn a_two_beam_link_swinging_past_its_own_length_fails_by_name() {
    use slewgear::gear::SlewGear;
    use slewgear::model::TwoBeam;
    use slewgear::problem::PlantSpec;
    use slewgear::sim::two_beam::integrate_two_beam_from;
    use slewgear::sim::SimError;
    let p = common::two_beam_problem();
    let Some(PlantSpec::TwoBeam(t)) = &p.plant else {
        unreachable!()
    };
    let gears = [0, 1].map(|k| SlewGear::from_spec(&p.pairs[k], &p.slew.joints[k], true));
    let tb = TwoBeam::new(t, &p.slew, gears);
    let dof = tb.dof();
    let n1 = t.link1.modes;
    let g = nalgebra::DMatrix::zeros(2, tb.cf.nrows());
    let settings = slewgear::sim::SimSettings::default();
    // ξ = [θ1, θ2, q of link 1, q of link 2]; a clamped-free mode shape is
    // 2 at the tip.
    let swing = |q: f64| {
        let mut init = vec![0.0; 2 * dof];
        init[2 + n1] = q;
        integrate_two_beam_from(&tb, &g, &init, 0.01, &settings)
    };
    match swing(0.22) {
        Err(SimError::TipBeyondLength { joint, tip, length }) => {
            assert_eq!((joint, length), (2, 0.4), "tip {tip}");
            assert!(tip > 0.4 && tip < 0.5, "{tip}");
        }
        other => panic!("{:?}", other.map(|_| ())),
    }
    // A tenth of it swings within both lengths and runs.
    swing(0.025).unwrap();
}
