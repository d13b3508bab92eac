//! `slewgear robust`: Monte Carlo evaluation of a design (or of a design
//! run's cases 3, 4 and 5 side by side) under the problem's uncertain
//! parameters, with a progress bar; writes robust.json, robust.md and the
//! empirical CDFs of tip_ise and residual_tip.

use crate::{io_fail, Failure};
use indicatif::{ProgressBar, ProgressStyle};
use slewgear::design::run::CASES;
use slewgear::fsutil::write_atomic;
use slewgear::model::Shaper;
use slewgear::plot::{chart_svg, Chart, Series};
use slewgear::problem::{self, DesignFileSpec, LawSpec, RESULT_FORMAT};
use slewgear::robust::{evaluate, Candidate, RobustResult, MAX_SAMPLES};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn bad(file: &Path, path: &str, reason: impl Into<String>) -> Failure {
    problem::ProblemError::Invalid {
        file: file.display().to_string(),
        errors: vec![problem::FieldError {
            path: path.into(),
            reason: reason.into(),
        }],
    }
    .into()
}

/// The designs to evaluate: a result.json's optimised cases (3, 4, 5), or
/// the one design of a design file.
pub(crate) fn candidates(path: &Path) -> Result<Vec<Candidate>, Failure> {
    let text = slewgear::fsutil::read_input_text(path).map_err(|e| Failure {
        code: 2,
        msg: format!("{}: cannot read: {e}", path.display()),
    })?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(path, "", format!("not JSON: {e}")))?;
    if v.get("format").and_then(|f| f.as_str()) != Some(RESULT_FORMAT) {
        let design = problem::load_design(path)?;
        if let Some(n) = design.unconverged_notice(path) {
            eprintln!("{n}");
        }
        return Ok(vec![Candidate {
            name: "design".into(),
            at: String::new(),
            design,
            shaper: None,
            optimum: None,
        }]);
    }
    // Held to what a run writes, as `report` holds it (prices, the
    // optimiser's summaries, shapes, the design: an edited file is refused
    // by field, not evaluated).
    crate::simulate_cmd::check_result_file(path)?;
    // The typed read from the text (not from the parsed value, whose
    // objects keep only the last of duplicated keys): a duplicate of a
    // field read here is refused with its path, as `design` and `report`
    // refuse it.
    #[derive(serde::Deserialize)]
    struct Optimiser {
        status: String,
        /// A NaN is written as `null`: such multipliers are not an
        /// optimum's.
        #[serde(default)]
        constraint_multipliers: Option<Vec<Option<f64>>>,
    }
    #[derive(serde::Deserialize)]
    struct Case {
        id: u64,
        name: String,
        laws: Vec<LawSpec>,
        gains: Vec<Vec<f64>>,
        #[serde(default)]
        objective: Option<f64>,
        #[serde(default)]
        shaper: Option<Shaper>,
        #[serde(default)]
        optimiser: Option<Optimiser>,
        #[serde(default)]
        scenarios: Option<serde::de::IgnoredAny>,
    }
    #[derive(serde::Deserialize)]
    struct ResultFile {
        problem: String,
        cases: Vec<Case>,
    }
    let r: ResultFile = problem::read_object(&text).map_err(|e| bad(path, &e.path, e.reason))?;
    let f_ref = r.cases.first().and_then(|c| c.objective);
    if let Some(f) = f_ref.filter(|f| !(f.is_finite() && *f > 0.0)) {
        return Err(bad(
            path,
            "cases[0].objective",
            format!("{f:e}: case 1's objective (the normalisation) must be positive"),
        ));
    }
    // The cases are the ones a run writes, in its order (their names and
    // sensitivities are printed by id): 1–5, and 6 where it designed a
    // robust case. The result may be of another uncertainty set than the
    // problem's — evaluating a design under another one is what `robust`
    // is for — so its problem hash is not required to match; the design
    // must fit the problem (name, shapes: checked below).
    let ids: Vec<u64> = r.cases.iter().map(|c| c.id).collect();
    if ids != (1..=5).collect::<Vec<u64>>() && ids != (1..=6).collect::<Vec<u64>>() {
        return Err(bad(
            path,
            "cases",
            format!("the ids are {ids:?}, a design run writes [1, 2, 3, 4, 5] (and 6)"),
        ));
    }
    for (i, c) in r.cases.iter().enumerate() {
        if c.name != CASES[i].0 {
            return Err(bad(
                path,
                &format!("cases[{i}].name"),
                format!("`{}`: case {} is `{}`", c.name, c.id, CASES[i].0),
            ));
        }
        let prices = c
            .optimiser
            .as_ref()
            .and_then(|o| o.constraint_multipliers.as_ref());
        for (k, l) in prices.into_iter().flatten().enumerate() {
            if let Some(l) = l.filter(|l| !(*l >= 0.0 && l.is_finite())) {
                return Err(bad(
                    path,
                    &format!("cases[{i}].optimiser.constraint_multipliers[{k}]"),
                    format!("{l:e}: a constraint's price is finite and never negative"),
                ));
            }
        }
    }
    let mut out = Vec::new();
    for (i, c) in r.cases.into_iter().enumerate() {
        if let Some(s) = &c.shaper {
            s.check()
                .map_err(|e| bad(path, &format!("cases[{i}].shaper"), e))?;
        }
        let Some(o) = c.optimiser else {
            continue;
        };
        if o.status != "converged" {
            eprintln!(
                "note: {}: case {} ({}) did not converge ({}): it is evaluated as given, a point that is no optimum",
                path.display(),
                c.id,
                c.name,
                o.status
            );
        }
        out.push(Candidate {
            at: format!("cases[{i}]."),
            name: format!("case {} {}", c.id, c.name),
            design: DesignFileSpec {
                format: None,
                problem: r.problem.clone(),
                laws: c.laws,
                gains: c.gains,
                unconverged: Vec::new(),
            },
            shaper: c.shaper,
            // The multipliers of a converged optimum only: the envelope
            // theorem holds at a KKT point. Not for the robust design: its
            // Lagrangian is over its scenario set, not the nominal plant.
            optimum: o
                .constraint_multipliers
                .filter(|_| o.status == "converged" && c.scenarios.is_none())
                .and_then(|l| l.into_iter().collect::<Option<Vec<f64>>>())
                .zip(f_ref),
        });
    }
    if out.is_empty() {
        return Err(bad(path, "cases", "no optimised case to evaluate"));
    }
    Ok(out)
}

pub fn run(
    path: &Path,
    design: &Path,
    samples: usize,
    seed: u32,
    out: Option<PathBuf>,
    quiet: bool,
) -> Result<(), Failure> {
    let p = problem::load(path)?;
    if p.uncertainty.is_empty() {
        return Err(bad(
            path,
            "uncertainty",
            "no uncertain parameters: give `uncertainty` (see README, robust)",
        ));
    }
    if p.design.is_none() {
        return Err(bad(
            path,
            "design",
            "needed: its objective and constraints are evaluated",
        ));
    }
    if !(2..=MAX_SAMPLES).contains(&samples) {
        return Err(Failure {
            code: 2,
            msg: format!("--samples {samples}: give 2 to {MAX_SAMPLES}"),
        });
    }
    let designs = candidates(design)?;
    // A design that does not fit the nominal problem is bad input, not a
    // failed sample.
    let nominal =
        slewgear::study::Study::new(&p).map_err(|e| crate::simulate_cmd::study_fail(path, e))?;
    for c in &designs {
        nominal.apply_design(&c.design).map_err(|e| Failure {
            code: 2,
            msg: match e {
                slewgear::study::StudyError::Invalid(errs) => format!(
                    "{}: {}",
                    design.display(),
                    errs.iter()
                        // A result's problem name is its own, not a case's.
                        .map(|f| match f.path.as_str() {
                            "problem" => format!("problem: {}", f.reason),
                            _ => format!("{}{}: {}", c.at, f.path, f.reason),
                        })
                        .collect::<Vec<_>>()
                        .join("; ")
                ),
                e => format!("{}: {}{e}", design.display(), c.at),
            },
        })?;
    }
    let dir = match out {
        Some(d) => d,
        None => {
            let stem = slewgear::fsutil::results_name(path, &p.name)
                .map_err(|msg| Failure { code: 2, msg })?;
            PathBuf::from("results").join(stem).join("robust")
        }
    };
    let r = evaluate_into(&p, &designs, samples, seed, &dir, quiet)?;
    println!("{}", summary(&r));
    println!("written to {}", dir.display());
    // Statistics of no sample are no result: say so in the exit code.
    let empty: Vec<&str> = r
        .designs
        .iter()
        .filter(|d| d.failed_samples == r.samples)
        .map(|d| d.name.as_str())
        .collect();
    if !empty.is_empty() {
        return Err(Failure {
            code: 4,
            msg: format!(
                "no sample could be simulated for {}: the uncertainty's range makes plants \
                 the design cannot slew (or whose LQR fails); narrow `uncertainty`",
                empty.join(", ")
            ),
        });
    }
    Ok(())
}

/// Evaluates `designs` on `samples` samples of `p`'s uncertainty (seed)
/// with a progress bar and writes robust.json, robust.md and the CDFs
/// into `dir`.
pub(crate) fn evaluate_into(
    p: &problem::ProblemSpec,
    designs: &[Candidate],
    samples: usize,
    seed: u32,
    dir: &Path,
    quiet: bool,
) -> Result<RobustResult, Failure> {
    std::fs::create_dir_all(dir).map_err(|e| Failure {
        code: 1,
        msg: format!("{}: {e}", dir.display()),
    })?;
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(samples as u64)
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} samples [{elapsed_precise}, eta {eta}]")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let r = evaluate(p, designs, samples, seed, &|| bar.inc(1));
    bar.finish_and_clear();
    let json = serde_json::to_string_pretty(&r).map_err(|e| Failure {
        code: 1,
        msg: e.to_string(),
    })?;
    write_atomic(&dir.join("robust.json"), json.as_bytes()).map_err(io_fail)?;
    write_atomic(&dir.join("robust.md"), markdown(&r).as_bytes()).map_err(io_fail)?;
    write_cdfs(&r, dir).map_err(io_fail)?;
    write_constraint_bars(&r, dir).map_err(io_fail)?;
    Ok(r)
}

/// Metrics shown in the tables (those the structure has).
const SHOWN: [&str; 6] = [
    "tip_ise",
    "residual_tip",
    "tip_peak",
    "settling_time",
    "peak_voltage",
    "overshoot",
];

fn shown(r: &RobustResult) -> Vec<String> {
    let names = r
        .designs
        .first()
        .map(|d| d.metrics.keys().cloned().collect::<Vec<_>>());
    let names = names.unwrap_or_default();
    SHOWN
        .iter()
        .flat_map(|m| {
            names
                .iter()
                .filter(move |n| *n == m || n.strip_prefix(m).is_some_and(|s| s.starts_with('_')))
                .cloned()
        })
        .collect()
}

fn summary(r: &RobustResult) -> String {
    let mut s = format!("{}: {} samples (seed {})", r.problem, r.samples, r.seed);
    // Failed slews first: the statistics below are of the others only.
    for d in r.designs.iter().filter(|d| d.failed_samples > 0) {
        let _ = write!(
            s,
            "\n  {}: {} of {} samples could not be simulated (the statistics are of the rest; \
             a failed sample counts as a violation)",
            d.name, d.failed_samples, r.samples
        );
    }
    for d in &r.designs {
        let _ = write!(
            s,
            "\n  {:<28} objective mean {:.4e}, 95 % {:.4e}; all constraints hold on {:.1} %",
            d.name,
            d.objective.mean,
            d.objective.q95,
            100.0 * d.all_constraints_probability
        );
    }
    s
}

fn markdown(r: &RobustResult) -> String {
    let mut s = format!(
        "# slewgear robustness — {}\n\nMonte Carlo over {} samples ({}, seed {}) of: {}. Problem hash `{}`.\n\n",
        r.problem,
        r.samples,
        r.sequence,
        r.seed,
        r.parameters
            .iter()
            .map(|p| format!("`{p}`"))
            .collect::<Vec<_>>()
            .join(", "),
        r.problem_hash
    );
    let _ = writeln!(
        s,
        "Convergence of the estimate: the standard error of each mean, and the 95 % quantile over \
         the first half of the samples beside the one over all.\n"
    );
    for d in &r.designs {
        let _ = writeln!(s, "## {}\n", d.name);
        let _ = writeln!(
            s,
            "All constraints hold on **{:.1} %** of the samples; {} sample(s) could not be evaluated.\n",
            100.0 * d.all_constraints_probability,
            d.failed_samples
        );
        let _ = writeln!(
            s,
            "| quantity | mean | std | std. error | 5 % | 50 % | 95 % | 95 % (first half) |\n|---|---|---|---|---|---|---|---|"
        );
        let mut row = |name: &str, st: &slewgear::robust::Stats| {
            let _ = writeln!(
                s,
                "| {name} | {:.4e} | {:.3e} | {:.2e} | {:.4e} | {:.4e} | {:.4e} | {:.4e} |",
                st.mean, st.std, st.standard_error, st.q05, st.q50, st.q95, st.q95_half
            );
        };
        row("objective", &d.objective);
        for m in shown(r) {
            if let Some(st) = d.metrics.get(&m) {
                row(&m, st);
            }
        }
        let _ = writeln!(s, "\n| constraint | holds on |\n|---|---|");
        for (c, prob) in &d.constraint_probability {
            let _ = writeln!(s, "| {c} | {:.1} % |", 100.0 * prob);
        }
        let _ = writeln!(
            s,
            "\nWorst sample (largest objective): #{} with {}.\n",
            d.worst_sample,
            r.parameters
                .iter()
                .zip(&d.worst_parameters)
                .map(|(p, v)| format!("{p} = {v:.5e}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if !r.sensitivities.is_empty() {
        let _ = writeln!(
            s,
            "## Sensitivities of the optima\n\nEnvelope theorem: ∂f*/∂p is the derivative of the Lagrangian at the \
             fixed optimum (central differences, 1 % of each parameter's range, slews at rtol 1e-11).\n\n\
             | design | parameter | nominal | ∂f*/∂p | % per 1 % |\n|---|---|---|---|---|"
        );
        for (d, list) in &r.sensitivities {
            for x in list {
                let _ = writeln!(
                    s,
                    "| {d} | `{}` | {:.4e} | {:.4e} | {:.3} |",
                    x.parameter, x.nominal, x.derivative, x.elasticity
                );
            }
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(
        s,
        "Figures: `cdf_<metric>.svg`, the empirical distribution of each design's tip_ise and residual_tip; `constraints.svg`, the probability that each constraint holds, a bar per design."
    );
    s
}

/// The probability of each constraint holding (and of all at once), a
/// bar per design: `constraints.svg`.
fn write_constraint_bars(r: &RobustResult, dir: &Path) -> std::io::Result<()> {
    let mut names: Vec<String> = r
        .designs
        .first()
        .map(|d| d.constraint_probability.keys().cloned().collect())
        .unwrap_or_default();
    names.push("all constraints".into());
    let values: Vec<Vec<f64>> = r
        .designs
        .iter()
        .map(|d| {
            names
                .iter()
                .map(|n| {
                    100.0
                        * d.constraint_probability
                            .get(n)
                            .copied()
                            .unwrap_or(d.all_constraints_probability)
                })
                .collect()
        })
        .collect();
    let designs: Vec<String> = r.designs.iter().map(|d| d.name.clone()).collect();
    let svg = slewgear::plot::bar_chart_svg(
        &format!(
            "{} — probability that each constraint holds ({} samples)",
            r.problem, r.samples
        ),
        "samples on which it holds (%)",
        &names,
        &designs,
        &values,
        100.0,
    )
    .map_err(std::io::Error::other)?;
    write_atomic(&dir.join("constraints.svg"), svg.as_bytes())
}

/// Empirical CDFs of tip_ise and residual_tip, one curve per design.
fn write_cdfs(r: &RobustResult, dir: &Path) -> std::io::Result<()> {
    for m in shown(r)
        .into_iter()
        .filter(|m| m.starts_with("tip_ise") || m.starts_with("residual_tip"))
    {
        let series: Vec<Series> = r
            .designs
            .iter()
            .enumerate()
            .map(|(k, d)| {
                let mut v: Vec<f64> = d
                    .per_sample
                    .iter()
                    .filter_map(|x| x.get(&m).copied())
                    .collect();
                v.sort_by(f64::total_cmp);
                let n = v.len().max(1) as f64;
                Series {
                    label: d.name.clone(),
                    points: v
                        .iter()
                        .enumerate()
                        .map(|(i, x)| (*x, (i + 1) as f64 / n))
                        .collect(),
                    color: k,
                    dashed: d.name.contains("circular"),
                }
            })
            .collect();
        let svg = chart_svg(&Chart {
            title: &format!(
                "{} — distribution of {m} over {} samples",
                r.problem, r.samples
            ),
            x_label: &m,
            y_label: "fraction of samples ≤ x",
            series: &series,
            y_range: Some((0.0, 1.0)),
            ..Chart::default()
        })
        .map_err(std::io::Error::other)?;
        write_atomic(&dir.join(format!("cdf_{m}.svg")), svg.as_bytes())?;
    }
    Ok(())
}
