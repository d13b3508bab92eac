//! A case whose SQP run stalls (no acceptable step) is restarted from its
//! end point: a fresh quasi-Newton matrix, trust region and frozen step
//! sequence there. On the tiny one-beam problem with T_req = 5 s, case 3
//! (the best circular design) stalls at an infeasible point from the
//! problem's start (KKT ~1.9e3, undershoot and residual_tip violated in
//! verification); restarted, it converges to the optimum the sweep's warm
//! start also finds (1.6628e-4 m²·s, within 0.1 %: two optima of one
//! problem reached from different starts, at the KKT tolerance).

mod common;

#[test]
fn a_stalled_case_is_restarted_and_converges() {
    let dir_guard = common::scratch("slewgear_restart_");
    let dir = dir_guard.path();
    let base = common::tiny_problem(dir);
    let mut p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&base).unwrap()).unwrap();
    p["slew"]["required_time_s"] = serde_json::json!(5.0);
    let prob = dir.join("t5.json");
    std::fs::write(&prob, serde_json::to_string(&p).unwrap()).unwrap();
    let r = common::design_run(&prob, &dir.join("out"));
    let c3 = &r["cases"][2];
    assert_eq!(
        c3["optimiser"]["status"], "converged",
        "{}",
        c3["optimiser"]["status"]
    );
    assert_eq!(c3["feasible"], true);
    let f = c3["objective"].as_f64().unwrap();
    assert!(
        (f - 1.6628e-4).abs() < 1e-3 * 1.6628e-4,
        "case 3 objective {f:e}"
    );
}
