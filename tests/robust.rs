//! `slewgear robust`: the sampling is right, the run is deterministic for
//! any thread count, bad input is refused by name.

mod common;

use serde_json::Value;
use slewgear::problem::{DistributionSpec, ProblemSpec, UncertainSpec};
use slewgear::robust::sample_parameters;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A fresh scratch directory, removed when the guard drops (also when the
/// test fails).
fn tmp(name: &str) -> tempfile::TempDir {
    common::scratch(&format!("slewgear_robust_{name}_"))
}

fn problem() -> ProblemSpec {
    slewgear::problem::load(Path::new("problems/one_beam_uncertain.json")).unwrap()
}

/// The one_beam optimum as a design file for the uncertain problem (the
/// nominal plants are the same: zero payload, zero damping).
fn design_file(dir: &Path) -> PathBuf {
    let r: Value =
        serde_json::from_str(&std::fs::read_to_string("results/one_beam/result.json").unwrap())
            .unwrap();
    let mut d = r["design"].clone();
    d["problem"] = "one_beam_uncertain".into();
    let p = dir.join("design.json");
    std::fs::write(&p, serde_json::to_string(&d).unwrap()).unwrap();
    p
}

fn robust(args: &[&str], threads: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .arg("robust")
        .args(args)
        .env("RAYON_NUM_THREADS", threads)
        .output()
        .unwrap()
}

/// Quasi-random samples integrate smoothly: the sample mean of a uniform
/// on [2, 4] and of a normal N(1, 0.1) truncated to [0.9, 1.3] over 1024
/// scrambled Sobol points are within 2e-3 of the exact means (the
/// truncated normal's: μ + σ(φ(α) − φ(β))/(Φ(β) − Φ(α)), α = −1, β = 3),
/// and every value lies in its bounds.
#[test]
fn samples_follow_their_distributions() {
    let mut p = problem();
    p.uncertainty = vec![
        UncertainSpec {
            path: "plant.one_beam.payload.mass_kg".into(),
            distribution: DistributionSpec::Uniform { lo: 2.0, hi: 4.0 },
            relative: false,
        },
        UncertainSpec {
            path: "plant.one_beam.hub_inertia_kg_m2".into(),
            distribution: DistributionSpec::Normal {
                mean: 1.0,
                std: 0.1,
                lo: 0.9,
                hi: 1.3,
            },
            relative: true,
        },
    ];
    let s = sample_parameters(&p, 1024, 7);
    let mean = |k: usize| s.iter().map(|v| v[k]).sum::<f64>() / s.len() as f64;
    assert!((mean(0) - 3.0).abs() < 2e-3, "{}", mean(0));
    let phi = |x: f64| (-x * x / 2.0).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let cdf = |x: f64| 0.5 * libm::erfc(-x / std::f64::consts::SQRT_2);
    let exact = 1.0 + 0.1 * (phi(-1.0) - phi(3.0)) / (cdf(3.0) - cdf(-1.0));
    assert!((mean(1) - exact).abs() < 2e-3, "{} vs {exact}", mean(1));
    assert!(s
        .iter()
        .all(|v| (2.0..=4.0).contains(&v[0]) && (0.9..=1.3).contains(&v[1])));
    // Another seed is another (scrambled) point set.
    assert_ne!(sample_parameters(&p, 4, 8), sample_parameters(&p, 4, 7));
}

#[test]
fn a_robust_run_is_the_same_on_one_and_two_threads() {
    let dir_guard = tmp("threads");
    let dir = dir_guard.path();
    let d = design_file(dir);
    let run = |threads: &str| {
        let out = dir.join(format!("t{threads}"));
        let o = robust(
            &[
                "problems/one_beam_uncertain.json",
                "--design",
                d.to_str().unwrap(),
                "--samples",
                "48",
                "--out",
                out.to_str().unwrap(),
                "--quiet",
            ],
            threads,
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read(out.join("robust.json")).unwrap()
    };
    let (a, b) = (run("1"), run("2"));
    assert_eq!(a, b);
    let v: Value = serde_json::from_slice(&a).unwrap();
    let d0 = &v["designs"][0];
    assert_eq!(v["samples"], 48);
    assert_eq!(d0["failed_samples"], 0);
    // A payload of up to 0.5 kg and softer beams spread the tip ISE: the
    // quantiles are ordered and the mean lies between them.
    let s = &d0["metrics"]["tip_ise"];
    let (q05, q50, q95, mean) = (
        s["q05"].as_f64().unwrap(),
        s["q50"].as_f64().unwrap(),
        s["q95"].as_f64().unwrap(),
        s["mean"].as_f64().unwrap(),
    );
    assert!(q05 < q50 && q50 < q95 && q05 < mean && mean < q95, "{s}");
    let p = d0["constraint_probability"]["residual_tip"]
        .as_f64()
        .unwrap();
    assert!((0.0..=1.0).contains(&p));
}

#[test]
fn bad_robust_input_is_refused_by_name() {
    let dir_guard = tmp("bad");
    let dir = dir_guard.path();
    let d = design_file(dir);
    let ds = d.to_str().unwrap();
    let o = robust(
        &[
            "problems/one_beam_uncertain.json",
            "--design",
            ds,
            "--samples",
            "0",
        ],
        "1",
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--samples"));
    // No uncertainty in the problem.
    let o = robust(&["problems/one_beam.json", "--design", ds], "1");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("uncertainty"));
    // A design for another problem.
    let o = robust(
        &[
            "problems/one_beam_uncertain.json",
            "--design",
            "results/one_beam/result.json",
        ],
        "1",
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("result.json: problem: design is for `one_beam`"),
        "{err}"
    );
    // Edited result.json cases, each refused by its field: a G of the wrong
    // shape, a shaper edited away from its mode's ZVD, and a case 1
    // objective (the sensitivities' normalisation) that is not positive.
    let good: Value =
        serde_json::from_slice(&std::fs::read("results/one_beam_uncertain/result.json").unwrap())
            .unwrap();
    let mut gains = good.clone();
    gains["cases"][3]["gains"] = serde_json::json!([[1.0, 2.0]]);
    let mut shaper = good.clone();
    shaper["cases"][4]["shaper"]["impulses"][0]["amplitude"] = serde_json::json!(1e308);
    let mut f_ref = good.clone();
    f_ref["cases"][0]["objective"] = serde_json::json!(-1.0);
    // Cases out of a run's order (their names and sensitivities are
    // printed by id), a renamed case, and a negative price (it scaled the
    // sensitivities): each was evaluated as if a run wrote it.
    let mut swapped = good.clone();
    let cases = swapped["cases"].as_array_mut().unwrap();
    cases.swap(2, 3);
    let mut renamed = good.clone();
    renamed["cases"][3]["name"] = serde_json::json!("bogus");
    let mut price = good.clone();
    price["cases"][2]["optimiser"]["constraint_multipliers"][0] = serde_json::json!(-1e6);
    // Held to what a run writes as `report` holds it: a multiplier its
    // prices do not show (it moved two sensitivity rows), a design that
    // is not case 4's, a field no run writes.
    let mut inflated = good.clone();
    inflated["cases"][3]["optimiser"]["constraint_multipliers"][2] = serde_json::json!(1e6);
    let mut other_design = good.clone();
    other_design["design"]["gains"][0][0] = serde_json::json!(1e300);
    let mut unknown = good;
    unknown["cases"][4]["shaper"]["impulses"][0]["time_s"] = serde_json::json!(0.5);
    let bad = dir.join("result.json");
    for (edited, field) in [
        (gains, "cases[3].gains: G must be"),
        (shaper, "cases[4].shaper"),
        (f_ref, "cases[0].objective"),
        (swapped, "cases: the ids are [1, 2, 4, 3, 5"),
        (renamed, "cases[3].name"),
        (price, "cases[2].optimiser.constraint_multipliers[0]"),
        (inflated, "cases[3].prices"),
        (other_design, "design: not case 4's"),
        (unknown, "unknown field `time_s`"),
    ] {
        std::fs::write(&bad, edited.to_string()).unwrap();
        let o = robust(
            &[
                "problems/one_beam_uncertain.json",
                "--design",
                bad.to_str().unwrap(),
            ],
            "1",
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(field), "{field}: {err}");
    }
    // A case that did not converge is evaluated, and said to be no optimum
    // first (a sample count of 0 then refuses the run before any slew).
    let mut stalled: Value =
        serde_json::from_slice(&std::fs::read("results/one_beam_uncertain/result.json").unwrap())
            .unwrap();
    stalled["cases"][3]["optimiser"]["status"] = serde_json::json!("stalled");
    std::fs::write(&bad, stalled.to_string()).unwrap();
    let o = robust(
        &[
            "problems/one_beam_uncertain.json",
            "--design",
            bad.to_str().unwrap(),
            "--samples",
            "2",
            "--out",
            dir.join("stalled").to_str().unwrap(),
        ],
        "1",
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.starts_with(&format!(
            "note: {}: case 4 (design) did not converge (stalled): it is evaluated as given",
            bad.display()
        )),
        "{err}"
    );
}

/// ∂f*/∂p by the envelope theorem against re-optimising with p moved, for
/// two parameters on the committed one_beam_uncertain optimum: a 5 g tip
/// payload (+4.9e-2 of f* re-optimised) and the hub inertia +2 % (+9e-4).
#[test]
fn sensitivities_predict_re_optimisation() {
    let dir_guard = tmp("sensitivity");
    let dir = dir_guard.path();
    let mut p: Value =
        serde_json::from_str(&std::fs::read_to_string("problems/one_beam_uncertain.json").unwrap())
            .unwrap();
    // The plain design problem: the re-optimisations need cases 3 and 4 only.
    p["design"].as_object_mut().unwrap().remove("robust");
    p["uncertainty"] = serde_json::json!([
        {"path": "plant.one_beam.payload.mass_kg", "distribution": {"uniform": {"lo": 0.0, "hi": 0.5}}},
        {"path": "plant.one_beam.hub_inertia_kg_m2", "distribution": {"uniform": {"lo": 0.9, "hi": 1.1}}, "relative": true}
    ]);
    let base = dir.join("base.json");
    std::fs::write(&base, serde_json::to_string(&p).unwrap()).unwrap();
    let out = dir.join("robust");
    let o = robust(
        &[
            base.to_str().unwrap(),
            "--design",
            "results/one_beam_uncertain/result.json",
            "--samples",
            "4",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ],
        "2",
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: Value =
        serde_json::from_slice(&std::fs::read(out.join("robust.json")).unwrap()).unwrap();
    let nominal: Value = serde_json::from_str(
        &std::fs::read_to_string("results/one_beam_uncertain/result.json").unwrap(),
    )
    .unwrap();
    // (field, tag, step, tolerance as a fraction of the predicted change):
    // the payload within 2 % (measured 0.6 % and 1.9 %; the run is
    // deterministic, so the margin is the model's, not noise); the hub
    // inertia's change is 50× smaller, so the re-optimised optimum's own
    // tolerance weighs more: 15 % (measured 3.3 % and 8.8 %). Each side
    // also carries the optimiser's own reproducibility of f*, 2e-4 of f*
    // (two optimisations of case 3's valley, nearly flat in n0, ended
    // 1.5e-4 of f* apart in session 10: 19 % of the hub's 9e-4 change).
    //
    // Case 3's hub prediction is left out: its optimum lies in a valley
    // nearly flat in n0, and the hub's envelope derivative depends on where
    // in it a run stops — at the optimum DOPRI5 scoring reached (n0 2.216)
    // it predicts +7.0e-8 for +2 %, at lawson5's (n0 2.188, f* 5e-5 of
    // itself higher) +1.6e-7, while re-optimising changes f* by 8e-8 with
    // either: a measure of the optimiser's stopping point, not of the
    // model (session 29). Case 3's payload and case 4's both still count.
    let moves: [(&str, &str, f64, f64, &[usize]); 2] = [
        ("payload.mass_kg", "mass", 0.005, 0.02, &[2, 3]),
        ("hub_inertia_kg_m2", "hub", 0.02 * 0.02, 0.15, &[3]),
    ];
    for (field, tag, dp, tol, cases) in moves {
        let mut q = p.clone();
        match tag {
            "mass" => q["plant"]["one_beam"]["payload"]["mass_kg"] = dp.into(),
            _ => {
                let h = q["plant"]["one_beam"]["hub_inertia_kg_m2"]
                    .as_f64()
                    .unwrap();
                q["plant"]["one_beam"]["hub_inertia_kg_m2"] = (h * 1.02).into();
            }
        }
        let f = dir.join(format!("{tag}.json"));
        std::fs::write(&f, serde_json::to_string(&q).unwrap()).unwrap();
        let moved = common::design_run(&f, &dir.join(tag));
        for (case, name) in [(2, "case 3 circular_optimised"), (3, "case 4 design")] {
            if !cases.contains(&case) {
                continue;
            }
            let d = r["sensitivities"][name]
                .as_array()
                .unwrap()
                .iter()
                .find(|s| s["parameter"].as_str().unwrap().ends_with(field))
                .unwrap()["derivative"]
                .as_f64()
                .unwrap();
            let predicted = d * dp;
            let actual = moved["cases"][case]["objective"].as_f64().unwrap()
                - nominal["cases"][case]["objective"].as_f64().unwrap();
            eprintln!(
                "{name}, {field} +{dp}: re-optimised {actual:e}, envelope {predicted:e} ({:.2} % apart)",
                100.0 * (actual - predicted).abs() / predicted.abs()
            );
            let f_star = nominal["cases"][case]["objective"].as_f64().unwrap();
            assert!(
                (actual - predicted).abs() <= tol * predicted.abs() + 2e-4 * f_star,
                "{name}, {field} moved by {dp}: f* changed {actual:e}, the envelope theorem says {predicted:e}"
            );
        }
    }
}

/// The tiny problem with an uncertain EI (±10 %) and Kt (±5 %) and a
/// robust design over 3 samples (κ = 1).
fn tiny_robust(dir: &Path) -> PathBuf {
    let f = common::tiny_problem(dir);
    let mut p: Value = serde_json::from_str(&std::fs::read_to_string(&f).unwrap()).unwrap();
    p["name"] = "tiny_robust".into();
    p["uncertainty"] = serde_json::json!([
        {"path": "plant.one_beam.beam.youngs_modulus_pa",
         "distribution": {"uniform": {"lo": 0.9, "hi": 1.1}}, "relative": true},
        {"path": "plant.one_beam.drive.motor.torque_constant_n_m_per_a",
         "distribution": {"uniform": {"lo": 0.95, "hi": 1.05}}, "relative": true}
    ]);
    p["design"]["robust"] = serde_json::json!({"scenarios": 3, "kappa": 1.0, "check_samples": 200});
    let g = dir.join("tiny_robust.json");
    std::fs::write(&g, serde_json::to_string_pretty(&p).unwrap()).unwrap();
    g
}

/// Case 6 holds every constraint on every scenario of its set, checked by
/// independent verification slews of each scenario's own problem, and its
/// reported objective is mean + κ·std over them; the Monte Carlo check of
/// cases 4 and 6 is written beside it.
#[test]
fn the_robust_design_holds_on_every_scenario() {
    use slewgear::design::problem::{evaluate_point, weighted_objective};
    use slewgear::problem::uncertainty::{perturbed, sample_parameters};
    let dir_guard = tmp("robust_design");
    let dir = dir_guard.path();
    let prob = tiny_robust(dir);
    let out = dir.join("out");
    let r = common::design_run(&prob, &out);
    let c6 = &r["cases"][5];
    assert_eq!(c6["id"], 6);
    assert_eq!(c6["optimiser"]["status"], "converged");
    assert_eq!(c6["scenarios"]["count"], 4);
    assert!(out.join("design_robust.json").exists());
    assert!(out.join("robust_check/robust.json").exists());
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("## Robust design (case 6)"), "{md}");
    let p = slewgear::problem::load(&prob).unwrap();
    let design = slewgear::problem::load_design(&out.join("design_robust.json")).unwrap();
    let verify = slewgear::design::DesignOptions::new(dir.to_path_buf()).verify;
    let d = p.design.clone().unwrap();
    let mut problems = vec![{
        let mut q = p.clone();
        q.uncertainty.clear();
        q.design.as_mut().unwrap().robust = None;
        q
    }];
    for v in sample_parameters(&p, 3, 2) {
        problems.push(perturbed(&p, &v).unwrap());
    }
    let mut objectives = Vec::new();
    for (k, q) in problems.iter().enumerate() {
        let study = slewgear::study::Study::new(q).unwrap();
        let (plant, g) = study.apply_design(&design).unwrap();
        let pe = evaluate_point(
            &study,
            &plant,
            &g,
            &d.objective,
            &d.constraints,
            1.0,
            None,
            slewgear::problem::TimeMaxima::Peaks,
            Some(&verify),
            slewgear::design::problem::Record::Metrics,
        )
        .unwrap();
        for c in &pe.constraints {
            assert!(
                c.satisfied,
                "scenario {k}: {} = {} (limit {})",
                c.name, c.value, c.limit
            );
        }
        objectives.push(weighted_objective(&d.objective, &pe.outcome.metrics));
    }
    let n = objectives.len() as f64;
    let mean = objectives.iter().sum::<f64>() / n;
    let std = (objectives.iter().map(|o| (o - mean).powi(2)).sum::<f64>() / n).sqrt();
    let reported = c6["scenarios"]["robust_objective"].as_f64().unwrap();
    // The same slews as the run's verification (same settings): agreement
    // to round-off of the design file's decimal round trip.
    assert!(
        ((mean + std) - reported).abs() <= 1e-9 * reported,
        "mean + std {} against reported {reported}",
        mean + std
    );
    // Without uncertainty a robust design is refused by name.
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(&prob).unwrap()).unwrap();
    v["uncertainty"] = serde_json::json!([]);
    v["design"]["robust"]["scenarios"] = 0.into();
    let bad = dir.join("bad.json");
    std::fs::write(&bad, serde_json::to_string(&v).unwrap()).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .args(["check", bad.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        err.contains("design.robust: a robust design needs uncertain parameters"),
        "{err}"
    );
    assert!(err.contains("design.robust.scenarios"), "{err}");
}

/// A metric linear in an uncertain parameter has the closed-form mean: with
/// circular gears and G₀, the peak drive voltage is the initial step's
/// G_θ·k_pot·Δθ (the error only shrinks afterwards), linear in the
/// potentiometer gain k_pot ~ U[0.9, 1.1]. The Monte Carlo mean must equal
/// |G_θ|·Δθ times the mean of the sampled k_pot (1e-9: the same samples,
/// round-off only), and that mean lies within 1e-3 of E[k_pot] = 1 (256
/// scrambled Sobol points of a linear function integrate far closer).
#[test]
fn a_metric_linear_in_a_parameter_has_the_closed_form_mean() {
    let dir_guard = tmp("linear");
    let dir = dir_guard.path();
    let mut p: Value =
        serde_json::from_str(&std::fs::read_to_string("problems/one_beam.json").unwrap()).unwrap();
    p["uncertainty"] = serde_json::json!([
        {"path": "plant.one_beam.sensors.potentiometer_v_per_rad",
         "distribution": {"uniform": {"lo": 0.9, "hi": 1.1}}}
    ]);
    let prob = dir.join("linear.json");
    std::fs::write(&prob, serde_json::to_string(&p).unwrap()).unwrap();
    let r: Value =
        serde_json::from_str(&std::fs::read_to_string("results/one_beam/result.json").unwrap())
            .unwrap();
    let g0 = r["cases"][0]["gains"].clone();
    let design = dir.join("circular.json");
    std::fs::write(
        &design,
        serde_json::to_string(&serde_json::json!({
            "problem": "one_beam",
            "laws": [{"constant": {"ratio": 1.0}}],
            "gains": g0
        }))
        .unwrap(),
    )
    .unwrap();
    let out = dir.join("mc");
    let o = robust(
        &[
            prob.to_str().unwrap(),
            "--design",
            design.to_str().unwrap(),
            "--samples",
            "256",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ],
        "2",
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: Value =
        serde_json::from_slice(&std::fs::read(out.join("robust.json")).unwrap()).unwrap();
    let mc = m["designs"][0]["metrics"]["peak_voltage"]["mean"]
        .as_f64()
        .unwrap();
    let spec = slewgear::problem::load(&prob).unwrap();
    let k: Vec<f64> = sample_parameters(&spec, 256, 1)
        .iter()
        .map(|s| s[0])
        .collect();
    let k_mean = k.iter().sum::<f64>() / k.len() as f64;
    let g_theta = g0[0][0].as_f64().unwrap().abs();
    let closed = g_theta * std::f64::consts::FRAC_PI_2 * k_mean;
    assert!(
        (mc - closed).abs() <= 1e-9 * closed,
        "Monte Carlo {mc} against {closed}"
    );
    assert!((k_mean - 1.0).abs() < 1e-3, "sample mean of k_pot {k_mean}");
}
