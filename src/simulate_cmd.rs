//! `slewgear simulate`: one reference slew (or the noncircular pairs and the
//! circular baseline side by side), as a summary, JSON, CSV and SVG, for
//! either structure.

use crate::{io_fail, Failure};
use nalgebra::DMatrix;
use serde_json::json;
use slewgear::control::Eig;
use slewgear::fsutil::write_atomic;
use slewgear::problem;
use slewgear::report::{history_csv, write_slew_figures, Trace};
use slewgear::sim::RunOptions;
use slewgear::study::{matrix_to_rows, Outcome, Plant, Study, StudyError};
use std::path::Path;

/// A study the problem file cannot make is bad input (exit 2), the LQR's
/// failure included: it is the file's plant and weights that fail it.
/// What a command about to use the design in `file` on problem `p` says
/// first: that its run did not converge, or was of another version of
/// the problem.
pub(crate) fn design_notices(file: &Path, d: &problem::DesignFileSpec, p: &problem::ProblemSpec) {
    let foreign = slewgear::design::run::foreign_result_notice(file, p);
    for n in d.unconverged_notice(file).into_iter().chain(foreign) {
        eprintln!("{n}");
    }
}

/// A design file as `simulate --design` and `gear --design` read it: a
/// `design.json`, or a `result.json` held to what `report` and `robust`
/// hold one to before using it (the cases a run writes, their summaries,
/// prices and shapes, a design that is its case 4's): an edited result is
/// refused by field, not run.
pub(crate) fn load_design_file(path: &Path) -> Result<problem::DesignFileSpec, Failure> {
    let design = problem::load_design(path)?;
    let is_result = slewgear::fsutil::read_input_text(path)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|v| v.get("format").and_then(|f| f.as_str()) == Some(problem::RESULT_FORMAT));
    if is_result {
        check_result_file(path)?;
    }
    Ok(design)
}

/// A result.json read for its designs is held to what a run writes, as
/// `report` holds it (`design::check_result`).
pub(crate) fn check_result_file(path: &Path) -> Result<(), Failure> {
    let whole = slewgear::design::load_result(path)?;
    slewgear::design::check_result(&whole).map_err(|e| Failure {
        code: 2,
        msg: format!("{}: {e}", path.display()),
    })
}

pub(crate) fn study_fail(path: &Path, e: StudyError) -> Failure {
    let field = match e {
        StudyError::Lqr(_) => "control.lqr: ",
        StudyError::Degenerate(_) => "plant: ",
        StudyError::Invalid(_) | StudyError::NoPlant(_) => "",
    };
    Failure {
        code: 2,
        msg: format!("{}: {field}{e}", path.display()),
    }
}

/// A slew the integrator could not finish within the problem file's
/// `simulation` settings is the file's to change (exit 2, naming the
/// field); anything else is a failed simulation (exit 1).
fn slew_fail(
    path: &Path,
    design: Option<&Path>,
    case: &str,
    e: slewgear::sim::SimError,
) -> Failure {
    use slewgear::sim::integrator::IntegrateError;
    use slewgear::sim::SimError;
    let gains = match design {
        Some(d) => format!("the gains of {} make the loop too fast", d.display()),
        None => "the gains make the loop too fast".to_string(),
    };
    let field = match &e {
        SimError::Integrate(IntegrateError::MaxSteps(_)) => Some(format!(
            "simulation.max_steps: the slew needs more steps (raise it; or {gains})"
        )),
        SimError::Integrate(IntegrateError::StepUnderflow(_)) => Some(format!(
            "simulation.atol/rtol: the step size underflowed (tolerances too tight, or {gains})"
        )),
        _ => None,
    };
    match field {
        Some(f) => Failure {
            code: 2,
            msg: format!("{}: {f}: {case} slew failed: {e}", path.display()),
        },
        None => Failure {
            code: 1,
            msg: format!("{case} slew failed: {e}"),
        },
    }
}

struct Run {
    case: &'static str,
    plant: Plant,
    gains: DMatrix<f64>,
    source: &'static str,
    outcome: Outcome,
    eigs: Vec<Eig>,
}

pub fn run(
    path: &Path,
    design: Option<&Path>,
    circular: bool,
    both: bool,
    json_out: bool,
    out: Option<&Path>,
) -> Result<(), Failure> {
    let p = problem::load(path)?;
    let study = Study::new(&p).map_err(|e| study_fail(path, e))?;
    let (nc_plant, nc_gains, source) = match design {
        Some(d) => {
            let spec = load_design_file(d)?;
            design_notices(d, &spec, &p);
            let (pl, g) = study.apply_design(&spec).map_err(|e| Failure {
                code: 2,
                msg: format!("{}: {e}", d.display()),
            })?;
            (pl, g, "design")
        }
        None => {
            let src = if p.control.as_ref().is_some_and(|c| c.gains.is_some()) {
                "problem"
            } else {
                // G₀ is what runs: a loop it does not settle is refused.
                study.check_g0().map_err(|e| study_fail(path, e))?;
                "lqr_g0"
            };
            (study.noncircular(), study.default_gains(), src)
        }
    };
    let mut cases: Vec<(&'static str, Plant, DMatrix<f64>, &'static str)> = Vec::new();
    if !circular {
        cases.push(("noncircular", nc_plant, nc_gains.clone(), source));
    }
    if circular || both {
        cases.push(("circular", study.circular(), nc_gains, source));
    }
    let mut runs = Vec::new();
    for (case, plant, gains, source) in cases {
        let opts = RunOptions {
            history: out.is_some(),
            ..RunOptions::default()
        };
        let outcome = study
            .run(&plant, &gains, opts, None)
            .map_err(|e| slew_fail(path, design, case, e))?;
        let eigs = study.closed_loop_eigs(&plant, &gains);
        runs.push(Run {
            case,
            plant,
            gains,
            source,
            outcome,
            eigs,
        });
    }
    // What makes a slew no design is said first; the numbers follow as
    // they are (a simulation reports, it does not judge).
    for r in &runs {
        let max_re = r
            .eigs
            .iter()
            .map(|e| e.re)
            .fold(f64::NEG_INFINITY, f64::max);
        // (A NaN margin, of an eigenvalue iteration that did not converge,
        // is no stable loop either.)
        if max_re >= 0.0 || max_re.is_nan() {
            eprintln!(
                "note: the {} closed loop is not stable at the target (max Re λ = {max_re:.4} 1/s)",
                r.case
            );
        }
        for (j, m) in r.outcome.metrics.joints.iter().enumerate() {
            if let Some(t) = m.gear_range_exit {
                eprintln!(
                    "note: the {} slew leaves pair {}'s design range at t = {t:.3} s: no gear exists there",
                    r.case,
                    j + 1
                );
            }
        }
        for (k, g) in r.plant.gears().iter().enumerate() {
            let c = g.check();
            if !c.feasible {
                eprintln!(
                    "note: the {} pair {} fails its gear checks: {}",
                    r.case,
                    k + 1,
                    c.violations.join("; ")
                );
            }
        }
    }
    let joints = runs[0].plant.joints();
    if let Some(dir) = out {
        let stride = study.settings().samples_per_step;
        for j in 0..joints {
            let prefix = if joints > 1 {
                format!("joint{}_", j + 1)
            } else {
                String::new()
            };
            for r in &runs {
                let csv = history_csv(&r.outcome.histories[j], stride);
                write_atomic(
                    &dir.join(format!("{prefix}history_{}.csv", r.case)),
                    csv.as_bytes(),
                )
                .map_err(io_fail)?;
            }
            let traces: Vec<Trace> = runs
                .iter()
                .map(|r| Trace {
                    label: r.case.to_string(),
                    dashed: r.case == "circular",
                    color: if r.case == "circular" { 5 } else { 0 },
                    rows: &r.outcome.histories[j],
                })
                .collect();
            let title = if joints > 1 {
                format!("{} joint {}", p.name, j + 1)
            } else {
                p.name.clone()
            };
            let residual = p.design.as_ref().map(|d| d.constraints.max_residual_tip_m);
            let marks = runs[0].plant.marks(j, residual);
            write_slew_figures(&traces, dir, &prefix, &title, &marks).map_err(io_fail)?;
        }
    }
    let as_json = |r: &Run| {
        let max_re = r
            .eigs
            .iter()
            .map(|e| e.re)
            .fold(f64::NEG_INFINITY, f64::max);
        let m = &r.outcome.metrics;
        // One joint: the §6 names at the top of `metrics`; two: per joint.
        let metrics = if joints == 1 {
            let mut v = serde_json::to_value(&m.joints[0]).unwrap_or_default();
            v["quadratic_index"] = json!(m.quadratic_index);
            v["steps"] = json!(m.steps);
            v["rejected_steps"] = json!(m.rejected_steps);
            v["evaluations"] = json!(m.evaluations);
            v
        } else {
            serde_json::to_value(m).unwrap_or_default()
        };
        let gears: Vec<_> = r.plant.gears().iter().map(|g| g.check()).collect();
        let laws: Vec<_> = r
            .plant
            .gears()
            .iter()
            .map(|g| law_json(&g.pair.law))
            .collect();
        json!({
            "case": r.case,
            "law": if joints == 1 { laws[0].clone() } else { json!(laws) },
            "metrics": metrics,
            "gains": matrix_to_rows(&r.gains),
            "gain_source": r.source,
            "eigenvalues": r.eigs,
            "max_real_eigenvalue": max_re,
            "gear": if joints == 1 { json!(gears[0]) } else { json!(gears) },
        })
    };
    if json_out {
        let lqr = study.lqr();
        let mut top = as_json(&runs[0]);
        top["problem"] = json!(p.name);
        top["lqr"] = json!({
            "k": matrix_to_rows(&lqr.k),
            "g0": matrix_to_rows(&lqr.g0),
            "care_relative_residual": lqr.care.relative_residual,
            "eigenvalues_state_feedback": lqr.eig_state,
            "eigenvalues_output_feedback": lqr.eig_output,
        });
        top["settings"] = json!(study.settings());
        if runs.len() > 1 {
            top["circular"] = as_json(&runs[1]);
        }
        println!("{}", serde_json::to_string_pretty(&top).unwrap_or_default());
    } else {
        for r in &runs {
            print_summary(r);
        }
    }
    Ok(())
}

fn law_json(law: &slewgear::gear::Law) -> serde_json::Value {
    match law {
        slewgear::gear::Law::Hyperbolic { c1, c2 } => {
            json!({"hyperbolic": {"c1": {"rad": c1}, "c2": {"rad": c2}}})
        }
        slewgear::gear::Law::Constant { n0 } => json!({"constant": {"ratio": n0}}),
        _ => json!("table"),
    }
}

fn print_summary(r: &Run) {
    let mm = &r.outcome.metrics;
    println!(
        "{} slew ({} gains): {} steps, {} rejected",
        r.case, r.source, mm.steps, mm.rejected_steps
    );
    let opt = |v: Option<f64>| v.map_or("never".to_string(), |t| format!("{t:.3} s"));
    for (j, m) in mm.joints.iter().enumerate() {
        if mm.joints.len() > 1 {
            println!(" joint {}:", j + 1);
        }
        println!("  settling_time      {}", opt(m.settling_time));
        println!("  final_error        {:.3e} rad", m.final_error);
        println!(
            "  undershoot         {:.4}   overshoot {:.4}",
            m.undershoot, m.overshoot
        );
        println!("  tip_ise            {:.4e} m²·s", m.tip_ise);
        println!(
            "  tip_peak           {:.4e} m   residual_tip {:.4e} m",
            m.tip_peak, m.residual_tip
        );
        println!(
            "  peak_voltage       {:.3} V   peak_current {:.3} A   peak_torque {:.4} N·m",
            m.peak_voltage, m.peak_current, m.peak_torque
        );
        println!("  electrical_energy  {:.4} J", m.electrical_energy);
        println!(
            "  gear_range_exit    {}",
            m.gear_range_exit
                .map_or("none".into(), |t| format!("{t:.3} s"))
        );
    }
    println!("  quadratic_index    {:.4}", mm.quadratic_index);
    let max_re = r
        .eigs
        .iter()
        .map(|e| e.re)
        .fold(f64::NEG_INFINITY, f64::max);
    println!("  max Re λ (closed loop at target) {max_re:.4} 1/s");
}
