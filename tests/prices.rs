//! The prices of binding limits (multipliers as sensitivities) against
//! re-optimising with the limit moved.

mod common;

use common::design_run as design;
use serde_json::{json, Value};
use std::path::Path;

/// Case 3 of the weak-motor variant presses against residual_tip; relaxing
/// that limit by 2 % and re-optimising lowers the objective by what the
/// price predicts to first order (measured: 6.18e-3 against 6.20e-3). The
/// band (±10 % of the predicted change) covers the second-order term of a
/// 2 % move and the optimisers' tolerance on both runs (KKT 1e-5 against a
/// change of ~6e-3 relative).
#[test]
fn the_price_of_a_limit_predicts_re_optimisation() {
    let dir_guard = common::scratch("slewgear_prices_");
    let dir = dir_guard.path();
    let text = std::fs::read_to_string("problems/one_beam_weak_motor.json").unwrap();
    let mut p: Value = serde_json::from_str(&text).unwrap();
    let a = design(
        Path::new("problems/one_beam_weak_motor.json"),
        &dir.join("a"),
    );
    let case3 = &a["cases"][2];
    let price = case3["prices"]
        .as_array()
        .unwrap()
        .iter()
        .find(|q| q["constraint"] == "residual_tip")
        .expect("residual_tip binds case 3")
        .clone();
    let limit = p["design"]["constraints"]["max_residual_tip_m"]
        .as_f64()
        .unwrap();
    let step = 0.02;
    p["design"]["constraints"]["max_residual_tip_m"] = json!(limit * (1.0 + step));
    let moved = dir.join("moved.json");
    std::fs::write(&moved, serde_json::to_string(&p).unwrap()).unwrap();
    let b = design(&moved, &dir.join("b"));
    let (fa, fb) = (
        case3["objective"].as_f64().unwrap(),
        b["cases"][2]["objective"].as_f64().unwrap(),
    );
    let actual = (fa - fb) / fa;
    let predicted = price["percent_per_percent"].as_f64().unwrap() * step;
    assert!(
        actual > 0.0 && (actual - predicted).abs() <= 0.1 * predicted,
        "relaxing by {step}: objective fell {actual:.4e} (relative), price predicts {predicted:.4e}"
    );
}
