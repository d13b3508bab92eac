//! Monte Carlo evaluation of designs under uncertain plant parameters
//! (MODEL.md §9): scrambled Sobol samples of the problem's `uncertainty`
//! (deterministic for a seed, any thread count), one study per sample,
//! every design slewed on every sample, and the statistics of every §6
//! metric and the probability of every §7 constraint holding.

use crate::design::problem::evaluate_point;
use crate::model::Shaper;
use crate::problem::{self, DesignFileSpec, DistributionSpec, ProblemSpec, TimeMaxima};
use crate::study::Study;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// Sobol samples per run at most (the sequence's index range).
pub const MAX_SAMPLES: usize = 1 << 16;

/// A design to evaluate: its laws and gains, and the shaped reference of
/// case 5 when it has one.
#[derive(Clone, Debug)]
pub struct Candidate {
    pub name: String,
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
    /// The sample with the largest objective: its index and parameters.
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

/// Inverse of the standard normal CDF (Acklam's rational approximation,
/// then one Halley step on erfc: ~1e-15 relative).
fn inverse_normal(p: f64) -> f64 {
    let a = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383_577_518_672_69e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    let b = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    let c = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    let d = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let p = p.clamp(1e-300, 1.0 - 1e-16);
    let x = if p < 0.02425 {
        let q = (-2.0 * p.ln()).sqrt();
        (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5])
            / ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0)
    } else if p <= 1.0 - 0.02425 {
        let q = p - 0.5;
        let r = q * q;
        (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q
            / (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0)
    } else {
        let q = (-2.0 * (1.0 - p).ln()).sqrt();
        -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5])
            / ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0)
    };
    let e = 0.5 * libm::erfc(-x / std::f64::consts::SQRT_2) - p;
    let u = e * (2.0 * std::f64::consts::PI).sqrt() * (x * x / 2.0).exp();
    x - u / (1.0 + x * u / 2.0)
}

fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

/// The value of a distribution at the quantile u ∈ [0, 1).
pub fn quantile(d: &DistributionSpec, u: f64) -> f64 {
    match *d {
        DistributionSpec::Uniform { lo, hi } => lo + u * (hi - lo),
        DistributionSpec::Normal { mean, std, lo, hi } => {
            let (a, b) = (normal_cdf((lo - mean) / std), normal_cdf((hi - mean) / std));
            (mean + std * inverse_normal(a + u * (b - a))).clamp(lo, hi)
        }
    }
}

/// The parameter vectors of `n` samples: Owen-scrambled Sobol points
/// (sobol_burley, seeded), mapped through each distribution.
pub fn sample_parameters(p: &ProblemSpec, n: usize, seed: u32) -> Vec<Vec<f64>> {
    (0..n.min(MAX_SAMPLES))
        .map(|i| {
            p.uncertainty
                .iter()
                .enumerate()
                .map(|(d, u)| {
                    let x = f64::from(sobol_burley::sample(i as u32, d as u32, seed));
                    quantile(&u.distribution, x)
                })
                .collect()
        })
        .collect()
}

/// The problem with one sample's parameters in place (relative ones
/// multiply the nominal value); validated like any problem file.
pub fn perturbed(p: &ProblemSpec, values: &[f64]) -> Result<ProblemSpec, String> {
    let mut plain = p.clone();
    plain.uncertainty.clear();
    let mut v = serde_json::to_value(&plain).map_err(|e| e.to_string())?;
    for (u, &x) in p.uncertainty.iter().zip(values) {
        let ptr = problem::pointer(&u.path).ok_or_else(|| format!("bad path `{}`", u.path))?;
        let slot = v
            .pointer_mut(&ptr)
            .ok_or_else(|| format!("`{}` names no number", u.path))?;
        let nominal = slot
            .as_f64()
            .ok_or_else(|| format!("`{}` is not a number", u.path))?;
        let value = if u.relative { nominal * x } else { x };
        *slot = serde_json::Value::from(value);
    }
    let text = serde_json::to_string(&v).map_err(|e| e.to_string())?;
    problem::parse(&text).map_err(|errors| {
        errors
            .iter()
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join("; ")
    })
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
                .map(|c| (c.name.clone(), c.satisfied))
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
        false,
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
    let mean = values.iter().sum::<f64>() / n.max(1) as f64;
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
                worst_parameters: params.get(worst).cloned().unwrap_or_default(),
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
    fn the_truncated_normal_inverts_its_cdf() {
        for p in [1e-6, 0.01, 0.3, 0.5, 0.77, 0.99, 1.0 - 1e-9] {
            let x = inverse_normal(p);
            assert!((normal_cdf(x) - p).abs() < 1e-12 * p.max(1e-3), "{p}: {x}");
        }
        let d = DistributionSpec::Normal {
            mean: 1.0,
            std: 0.1,
            lo: 0.9,
            hi: 1.3,
        };
        assert!((quantile(&d, 0.0) - 0.9).abs() < 1e-12);
        assert!((quantile(&d, 1.0 - 1e-15) - 1.3).abs() < 1e-6);
        // The median of N(1, 0.1) truncated to [0.9, 1.3]: Φ⁻¹ of the mid
        // mass, above the mean because more is cut below.
        let m = quantile(&d, 0.5);
        let (a, b) = (normal_cdf(-1.0), normal_cdf(3.0));
        assert!((normal_cdf((m - 1.0) / 0.1) - (a + b) / 2.0).abs() < 1e-12);
    }

    #[test]
    fn quantiles_interpolate() {
        let v: Vec<f64> = (0..=100).map(f64::from).collect();
        assert_eq!(quantile_sorted(&v, 0.05), 5.0);
        assert_eq!(quantile_sorted(&v, 0.5), 50.0);
        let s = stats(&v);
        assert!((s.mean - 50.0).abs() < 1e-12 && (s.q95 - 95.0).abs() < 1e-12);
    }
}
