//! The two-beam problem through the design machinery and the CLI (the full
//! two-beam design run takes minutes; `results/two_beam/` holds one).

mod common;

use slewgear::design::problem::GearVariables;
use slewgear::design::{constraint_names, SlewDesign};
use slewgear::opt::NlpProblem;
use slewgear::study::Study;
use std::process::Command;

#[test]
fn two_beam_design_problem_has_both_pairs_and_all_gains() {
    let mut p = common::two_beam_problem();
    // Rows counted in the candidate-peaks form (the shipped file uses KS).
    if let Some(d) = p.design.as_mut() {
        d.time_maxima = slewgear::problem::TimeMaxima::Peaks;
    }
    let study = Study::new(&p).unwrap();
    let dp = SlewDesign::new(&study, GearVariables::Hyperbolic, 1.0).unwrap();
    // c1, c2 of two pairs and the 2 × 10 gains.
    assert_eq!(dp.num_vars(), 4 + 20);
    assert_eq!(constraint_names(2).len(), 2 * 5 + 2 * 5 + 1);
    // The optimiser's rows: exact constraints once, the maxima over time
    // three candidate peaks per window (T = 10 s, T_req = 6 s: undershoot
    // on 8 windows of 0.5 s, overshoot on 40 of 0.25 s, residual |w| on 40
    // of 0.1 s, the gear range on 2 × 20 of 0.5 s).
    assert_eq!(dp.num_ineq(), 2 * 5 + 2 * 3 * (8 + 40 + 40 + 20 + 20) + 1);
    let names: Vec<String> = constraint_names(2).iter().map(|n| n.to_string()).collect();
    assert!(names.contains(&"residual_tip_2".to_string()), "{names:?}");
    assert!(names.contains(&"stability".to_string()), "{names:?}");
    // Every name reads back as the constraint it was written from.
    for n in constraint_names(2).into_iter().chain(constraint_names(1)) {
        assert_eq!(
            n.to_string().parse::<slewgear::design::ConstraintName>(),
            Ok(n)
        );
    }
    for bad in [
        "residual_tip_0",
        "residual_tip_01",
        "stability_1",
        "undershot",
        "",
    ] {
        assert!(
            bad.parse::<slewgear::design::ConstraintName>().is_err(),
            "{bad}"
        );
    }
    let x0 = dp.start_point();
    let e = dp.evaluate(&x0).unwrap();
    assert!(e.is_finite());
    // Replaying the base point's steps reproduces its evaluation exactly.
    let ctx = dp.derivative_context(&x0).unwrap();
    let again = dp.evaluate_near(&ctx, &x0).unwrap();
    assert_eq!(e, again);
    // The circular case optimises each pair's ratio n0 and the gains.
    let dp3 = SlewDesign::new(&study, GearVariables::Ratio, 1.0).unwrap();
    assert_eq!(dp3.num_vars(), 2 + 20);
}

#[test]
fn simulate_two_beam_json_reports_both_joints() {
    let out = Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .args(["simulate", "problems/two_beam.json", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let joints = v["metrics"]["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 2);
    for j in joints {
        assert!(j["tip_ise"].as_f64().unwrap() > 0.0);
        assert!(j["settling_time"].is_number());
    }
    assert_eq!(v["gains"].as_array().unwrap().len(), 2);
    assert_eq!(v["gains"][0].as_array().unwrap().len(), 10);
    assert_eq!(v["gear"].as_array().unwrap().len(), 2);
    assert!(v["max_real_eigenvalue"].as_f64().unwrap() < 0.0);
}
