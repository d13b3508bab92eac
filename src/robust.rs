//! Monte Carlo evaluation of designs under uncertain plant parameters
//! (MODEL.md §9): scrambled Sobol samples of the problem's `uncertainty`
//! (deterministic for a seed, any thread count), one study per sample,
//! every design slewed on every sample, and the statistics of every §6
//! metric and the probability of every §7 constraint holding.

use crate::design::problem::evaluate_point;
use crate::model::Shaper;
pub use crate::problem::uncertainty::{perturbed, quantile, sample_parameters, MAX_SAMPLES};
use crate::problem::{self, DesignFileSpec, DistributionSpec, ProblemSpec, TimeMaxima};
use crate::study::Study;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// A design to evaluate: its laws and gains, and the shaped reference of
/// case 5 when it has one.
#[derive(Clone, Debug)]
pub struct Candidate {
    pub name: String,
    /// Where the design sits in the file it came from (`cases[3].` in a
    /// result.json, empty for a design file): the prefix of its field paths.
    pub at: String,
    pub design: DesignFileSpec,
    pub shaper: Option<Shaper>,
    /// At an optimum of a design run: the multiplier of each constraint
    /// (scaled units) and case 1's objective, for the envelope theorem.
    pub optimum: Option<(Vec<f64>, f64)>,
}

/// ∂f*/∂p of an optimum for one plant parameter (envelope theorem: the
/// derivative of the Lagrangian f + f₁Σλₖgₖ at the fixed optimum).
#[derive(Clone, Debug, Serialize)]
pub struct Sensitivity {
    pub parameter: String,
    pub nominal: f64,
    /// Objective units per parameter unit.
    pub derivative: f64,
    /// % of the objective per 1 % of the parameter (0 for a zero nominal).
    pub elasticity: f64,
}

/// Statistics of one quantity over the samples that could be evaluated.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Stats {
    pub mean: f64,
    pub std: f64,
    /// Standard error of the mean, std/√n.
    pub standard_error: f64,
    pub q05: f64,
    pub q50: f64,
    pub q95: f64,
    /// The 95 % quantile over the first half of the samples: its distance
    /// to `q95` shows how far the estimate has converged.
    pub q95_half: f64,
}

/// One design's results over the samples.
#[derive(Clone, Debug, Serialize)]
pub struct DesignStats {
    pub name: String,
    /// Samples whose slew could not be evaluated (counted as failing every
    /// constraint).
    pub failed_samples: usize,
    /// The weighted objective (the problem's `design.objective`).
    pub objective: Stats,
    /// Every §6 metric (per joint `_1`, `_2` for two joints).
    pub metrics: BTreeMap<String, Stats>,
    /// Per §7 constraint, the fraction of samples on which it holds.
    pub constraint_probability: BTreeMap<String, f64>,
    /// All constraints at once.
    pub all_constraints_probability: f64,
    /// The sample with the largest objective: its index and its
    /// parameters' values (absolute, in the problem file's units, also
    /// where the uncertainty is given as a factor of the nominal value).
    pub worst_sample: usize,
    pub worst_parameters: Vec<f64>,
    /// Objective and tip quantities per sample (for the figures), in
    /// sample order.
    #[serde(skip)]
    pub per_sample: Vec<BTreeMap<String, f64>>,
}

/// What `slewgear robust` writes as robust.json.
#[derive(Clone, Debug, Serialize)]
pub struct RobustResult {
    pub format: String,
    pub problem: String,
    pub problem_hash: String,
    pub samples: usize,
    pub seed: u32,
    pub sequence: String,
    /// The uncertain parameters' paths, in sample-vector order.
    pub parameters: Vec<String>,
    pub designs: Vec<DesignStats>,
    /// Per optimised design (those with multipliers), ∂f*/∂p for every
    /// uncertain parameter.
    pub sensitivities: BTreeMap<String, Vec<Sensitivity>>,
}

/// One evaluated sample of one design: the objective, the named metrics
/// and which constraints held.
type Evaluated = (f64, BTreeMap<String, f64>, BTreeMap<String, bool>);
/// `None` when the sample could not be built or simulated.
type SampleOutcome = Option<Evaluated>;

fn run_sample(p: &ProblemSpec, values: &[f64], designs: &[Candidate]) -> Vec<SampleOutcome> {
    let Ok(q) = perturbed(p, values) else {
        return vec![None; designs.len()];
    };
    let Ok(study) = Study::new(&q) else {
        return vec![None; designs.len()];
    };
    let Some(spec) = q.design.as_ref() else {
        return vec![None; designs.len()];
    };
    designs
        .iter()
        .map(|c| {
            let pe = evaluate_design(&study, spec, &c.design, c.shaper.as_ref(), None).ok()?;
            let joints = pe.outcome.metrics.joints.len();
            let mut metrics = BTreeMap::new();
            for (j, m) in pe.outcome.metrics.joints.iter().enumerate() {
                let suffix = if joints > 1 {
                    format!("_{}", j + 1)
                } else {
                    String::new()
                };
                if let Ok(serde_json::Value::Object(o)) = serde_json::to_value(m) {
                    for (k, v) in o {
                        if let Some(x) = v.as_f64() {
                            metrics.insert(format!("{k}{suffix}"), x);
                        }
                    }
                }
            }
            metrics.insert("quadratic_index".into(), pe.outcome.metrics.quadratic_index);
            let held = pe
                .constraints
                .iter()
                .map(|c| (c.name.to_string(), c.satisfied))
                .collect();
            Some((pe.objective, metrics, held))
        })
        .collect()
}

/// A design (with its shaper) on a study: the exact metrics and the
/// constraints of the problem's design section, at `settings` or the
/// study's own.
fn evaluate_design(
    study: &Study,
    spec: &crate::problem::DesignSpec,
    design: &DesignFileSpec,
    shaper: Option<&Shaper>,
    settings: Option<&crate::sim::SimSettings>,
) -> Result<crate::design::problem::PointEvaluation, String> {
    let (plant, g) = study.apply_design(design).map_err(|e| e.to_string())?;
    let plant = match shaper {
        Some(s) => plant.with_shaper(s.clone()),
        None => plant,
    };
    evaluate_point(
        study,
        &plant,
        &g,
        &spec.objective,
        &spec.constraints,
        1.0,
        None,
        TimeMaxima::Peaks,
        settings,
        crate::design::problem::Record::Metrics,
    )
    .map_err(|e| e.to_string())
}

/// Quantile q of sorted values (linear interpolation).
fn quantile_sorted(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let x = q * (v.len() - 1) as f64;
    let (i, f) = (x.floor() as usize, x - x.floor());
    let j = (i + 1).min(v.len() - 1);
    v[i] + f * (v[j] - v[i])
}

fn stats(values: &[f64]) -> Stats {
    let n = values.len();
    // No value (every sample failed): no statistic, rather than a mean of 0.
    let mean = if n == 0 {
        f64::NAN
    } else {
        values.iter().sum::<f64>() / n as f64
    };
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n.max(2) - 1) as f64;
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let mut half = values[..n / 2].to_vec();
    half.sort_by(f64::total_cmp);
    Stats {
        mean,
        std: var.sqrt(),
        standard_error: (var / n.max(1) as f64).sqrt(),
        q05: quantile_sorted(&sorted, 0.05),
        q50: quantile_sorted(&sorted, 0.5),
        q95: quantile_sorted(&sorted, 0.95),
        q95_half: quantile_sorted(&half, 0.95),
    }
}

/// The Lagrangian f + f₁·Σλₖgₖ of a design on a problem (tight slews),
/// at the optimiser's fixed point: its gain variables are multiples of
/// |G₀|, so each gain moves with G₀ of the perturbed plant (the box of the
/// gains at a bound moves with it; in those variables the bounds are
/// constant and the envelope theorem needs no bound term).
fn lagrangian(
    q: &ProblemSpec,
    c: &Candidate,
    lambda: &[f64],
    f_ref: f64,
    g0_nominal: &nalgebra::DMatrix<f64>,
) -> Result<f64, String> {
    let study = Study::new(q).map_err(|e| e.to_string())?;
    let spec = q.design.as_ref().ok_or("no design section")?;
    let g0 = &study.lqr().g0;
    let mut design = c.design.clone();
    for (i, row) in design.gains.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            let n = g0_nominal[(i, j)].abs();
            if n > 0.0 {
                *v *= g0[(i, j)].abs() / n;
            }
        }
    }
    let tight = crate::sim::SimSettings {
        integrator: crate::sim::integrator::Method::Dop853,
        rtol: 1e-11,
        atol: 1e-13,
        samples_per_step: 8,
        ..study.settings().clone()
    };
    let pe = evaluate_design(&study, spec, &design, c.shaper.as_ref(), Some(&tight))?;
    let penalty: f64 = pe
        .constraints
        .iter()
        .zip(lambda)
        .map(|(c, l)| l * c.g)
        .sum();
    Ok(pe.objective + f_ref * penalty)
}

/// ∂f*/∂p of an optimum for each uncertain parameter of `p`, by central
/// differences of the Lagrangian at the fixed optimum: a step of 1 % of
/// the parameter's range (the distribution's, in the parameter's units),
/// slews at rtol 1e-11 so the difference is far above integration noise.
/// A shaped case keeps its shaper (as built): its ZVD is not re-tuned to
/// the perturbed plant.
pub fn sensitivities(p: &ProblemSpec, c: &Candidate) -> Result<Vec<Sensitivity>, String> {
    let Some((lambda, f_ref)) = &c.optimum else {
        return Ok(Vec::new());
    };
    let g0_nominal = Study::new(p).map_err(|e| e.to_string())?.lqr().g0.clone();
    let mut plain = p.clone();
    plain.uncertainty.clear();
    let value = serde_json::to_value(&plain).map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    for (k, u) in p.uncertainty.iter().enumerate() {
        let nominal = problem::number_at(&value, &u.path).ok_or("bad path")?;
        let (lo, hi) = match u.distribution {
            DistributionSpec::Uniform { lo, hi } | DistributionSpec::Normal { lo, hi, .. } => {
                (lo, hi)
            }
        };
        let scale = if u.relative { nominal.abs() } else { 1.0 };
        let h = 0.01 * (hi - lo) * scale;
        // Values relative to the nominal problem: a one-parameter problem
        // whose only uncertainty is this one, given absolutely.
        let at = |x: f64| -> Result<f64, String> {
            let mut q = p.clone();
            q.uncertainty = vec![crate::problem::UncertainSpec {
                relative: false,
                ..p.uncertainty[k].clone()
            }];
            let q = perturbed(&q, &[x])?;
            lagrangian(&q, c, lambda, *f_ref, &g0_nominal)
        };
        // Forward at a nominal of zero that cannot go negative (a zero
        // payload, zero damping), else central.
        let (a, b) = if nominal >= 0.0 && nominal - h < 0.0 {
            (nominal, nominal + h)
        } else {
            (nominal - h, nominal + h)
        };
        let derivative = (at(b)? - at(a)?) / (b - a);
        let f0 = at(nominal)?;
        out.push(Sensitivity {
            parameter: u.path.clone(),
            nominal,
            derivative,
            elasticity: if nominal != 0.0 {
                derivative * nominal / f0
            } else {
                0.0
            },
        });
    }
    Ok(out)
}

/// Evaluates `designs` on `n` samples of `p`'s uncertainty; `progress` is
/// called once per finished sample (from worker threads). The samples run
/// in parallel and are gathered in sample order, so the result is the same
/// for any thread count.
pub fn evaluate(
    p: &ProblemSpec,
    designs: &[Candidate],
    n: usize,
    seed: u32,
    progress: &(dyn Fn() + Sync),
) -> RobustResult {
    let params = sample_parameters(p, n, seed);
    // A relative sample is a factor of the nominal value: what a parameter
    // is multiplied by to be written in the file's units (1 if absolute).
    let nominal = serde_json::to_value(p).unwrap_or_default();
    let factor: Vec<f64> = p
        .uncertainty
        .iter()
        .map(|u| match u.relative {
            true => problem::number_at(&nominal, &u.path).unwrap_or(f64::NAN),
            false => 1.0,
        })
        .collect();
    let outcomes: Vec<Vec<SampleOutcome>> = params
        .par_iter()
        .map(|v| {
            let r = run_sample(p, v, designs);
            progress();
            r
        })
        .collect();
    let designs_out = designs
        .iter()
        .enumerate()
        .map(|(d, c)| {
            let runs: Vec<&SampleOutcome> = outcomes.iter().map(|o| &o[d]).collect();
            let ok: Vec<&Evaluated> = runs.iter().filter_map(|r| r.as_ref()).collect();
            let objectives: Vec<f64> = ok.iter().map(|r| r.0).collect();
            let mut metrics = BTreeMap::new();
            if let Some(first) = ok.first() {
                for name in first.1.keys() {
                    let vals: Vec<f64> = ok.iter().filter_map(|r| r.1.get(name).copied()).collect();
                    metrics.insert(name.clone(), stats(&vals));
                }
            }
            let mut constraint_probability = BTreeMap::new();
            if let Some(first) = ok.first() {
                for name in first.2.keys() {
                    let held = ok.iter().filter(|r| r.2.get(name) == Some(&true)).count();
                    constraint_probability.insert(name.clone(), held as f64 / runs.len() as f64);
                }
            }
            let all = ok.iter().filter(|r| r.2.values().all(|h| *h)).count();
            let worst = runs
                .iter()
                .enumerate()
                .max_by(|a, b| {
                    let f = |r: &SampleOutcome| r.as_ref().map_or(f64::INFINITY, |x| x.0);
                    f(a.1).total_cmp(&f(b.1))
                })
                .map_or(0, |(i, _)| i);
            DesignStats {
                name: c.name.clone(),
                failed_samples: runs.len() - ok.len(),
                objective: stats(&objectives),
                metrics,
                constraint_probability,
                all_constraints_probability: all as f64 / runs.len().max(1) as f64,
                worst_sample: worst,
                worst_parameters: params
                    .get(worst)
                    .map(|v| v.iter().zip(&factor).map(|(x, k)| x * k).collect())
                    .unwrap_or_default(),
                per_sample: runs
                    .iter()
                    .filter_map(|r| r.as_ref().map(|x| x.1.clone()))
                    .collect(),
            }
        })
        .collect();
    let sensitivities = designs
        .par_iter()
        .filter(|c| c.optimum.is_some())
        .map(|c| (c.name.clone(), sensitivities(p, c).unwrap_or_default()))
        .collect::<Vec<_>>()
        .into_iter()
        .collect();
    RobustResult {
        sensitivities,
        format: "slewgear-robust-1".into(),
        problem: p.name.clone(),
        problem_hash: crate::design::run::problem_hash(p),
        samples: params.len(),
        seed,
        sequence: "Owen-scrambled Sobol (sobol_burley)".into(),
        parameters: p.uncertainty.iter().map(|u| u.path.clone()).collect(),
        designs: designs_out,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate() {
        let v: Vec<f64> = (0..=100).map(f64::from).collect();
        assert_eq!(quantile_sorted(&v, 0.05), 5.0);
        assert_eq!(quantile_sorted(&v, 0.5), 50.0);
        let s = stats(&v);
        assert!((s.mean - 50.0).abs() < 1e-12 && (s.q95 - 95.0).abs() < 1e-12);
    }

    /// Every sample failed: no mean (it was reported as −0).
    #[test]
    fn no_values_give_no_statistics() {
        let s = stats(&[]);
        assert!(s.mean.is_nan() && s.q95.is_nan(), "{s:?}");
    }
}
