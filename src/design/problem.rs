//! The slewing design as an optimisation problem (MODEL.md §7), seen by the
//! optimiser only through [`NlpProblem`]: variables scaled to order one
//! (c1, c2 in rad; each gain as a multiple of |G₀ᵢ|), a normalised weighted
//! objective, and every constraint separately as g(x) ≤ 0 divided by its
//! natural scale. Finite differences replay the base point's step sequence
//! (a frozen discretisation), so they see a smooth function.

use crate::gear::{Law, SlewGear};
use crate::model::OneBeam;
use crate::opt::{DerivativeContext, EvalError, Evaluation, NlpProblem};
use crate::problem::ConstraintSpec;
use crate::sim::{RunOptions, SlewResult, StepPlan};
use crate::study::OneBeamStudy;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::Mutex;

/// Names of the constraints, in the order of g.
pub const CONSTRAINT_NAMES: [&str; 11] = [
    "convexity_driving",
    "convexity_driven",
    "cam_extent",
    "min_radius_driving",
    "min_radius_driven",
    "undershoot",
    "overshoot",
    "residual_tip",
    "gear_range_max",
    "gear_range_min",
    "stability",
];

/// One constraint's value against its limit.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ConstraintValue {
    pub name: String,
    /// The quantity (units of the metric: rad, m, 1/s, or dimensionless).
    pub value: f64,
    /// The limit it is held to.
    pub limit: f64,
    /// "max" (value ≤ limit) or "min" (value ≥ limit).
    pub kind: String,
    /// The scaled constraint g ≤ 0 the optimiser sees.
    pub g: f64,
    pub satisfied: bool,
}

/// Everything one design point evaluates to.
#[derive(Clone, Debug)]
pub struct PointEvaluation {
    pub slew: SlewResult,
    pub constraints: Vec<ConstraintValue>,
    pub objective: f64,
    pub max_real_eig: f64,
    pub plan: StepPlan,
    /// The time history, when asked for.
    pub history: Vec<crate::sim::slew::HistoryRow>,
}

/// The design problem of one case (circular: gains only; noncircular:
/// c1, c2 and gains).
pub struct SlewDesign<'a> {
    pub study: &'a OneBeamStudy,
    pub noncircular: bool,
    /// Gain scales |G₀ᵢ| (a zero G₀ᵢ fixes that gain at zero).
    pub gain_scale: Vec<f64>,
    pub c_bounds: [(f64, f64); 2],
    pub gain_factor: f64,
    pub weights: BTreeMap<String, f64>,
    pub limits: ConstraintSpec,
    /// The objective's normalisation (its value for case 1).
    pub f_ref: f64,
    cache: Mutex<Option<(Vec<u64>, StepPlan)>>,
}

/// The weighted objective of a slew's metrics (unnormalised).
pub fn weighted_objective(weights: &BTreeMap<String, f64>, r: &SlewResult) -> f64 {
    let j = &r.joint;
    weights
        .iter()
        .map(|(k, w)| {
            w * match k.as_str() {
                "tip_ise" => j.tip_ise,
                "tip_rms" => j.tip_rms,
                "tip_peak" => j.tip_peak,
                "residual_tip" => j.residual_tip,
                "final_error" => j.final_error,
                "settle_band_error" => j.settle_band_error,
                "electrical_energy" => j.electrical_energy,
                "peak_voltage" => j.peak_voltage,
                "peak_current" => j.peak_current,
                "peak_torque" => j.peak_torque,
                "quadratic_index" => r.quadratic_index,
                _ => f64::NAN,
            }
        })
        .sum()
}

impl<'a> SlewDesign<'a> {
    pub fn new(study: &'a OneBeamStudy, noncircular: bool, f_ref: f64) -> Self {
        let d = study
            .problem
            .design
            .clone()
            .expect("validated: a design run needs a design section");
        let gain_scale = study.lqr.g0.iter().map(|v| v.abs()).collect();
        SlewDesign {
            study,
            noncircular,
            gain_scale,
            c_bounds: [
                (d.c1_bounds.lo, d.c1_bounds.hi),
                (d.c2_bounds.lo, d.c2_bounds.hi),
            ],
            gain_factor: d.gain_bound_factor,
            weights: d.objective,
            limits: d.constraints,
            f_ref: if f_ref > 0.0 && f_ref.is_finite() {
                f_ref
            } else {
                1.0
            },
            cache: Mutex::new(None),
        }
    }

    fn n_c(&self) -> usize {
        if self.noncircular {
            2
        } else {
            0
        }
    }

    /// The starting point: the problem's law (noncircular) and G₀.
    pub fn start_point(&self) -> Vec<f64> {
        let mut x = Vec::new();
        if self.noncircular {
            if let Law::Hyperbolic { c1, c2 } = self.study.noncircular.drive.gear.pair.law {
                x.push(c1);
                x.push(c2);
            } else {
                x.push(1.0);
                x.push(1.0);
            }
        }
        for (g, s) in self.study.lqr.g0.iter().zip(&self.gain_scale) {
            x.push(if *s > 0.0 { g / s } else { 0.0 });
        }
        x
    }

    /// Law and gains of a point.
    pub fn decode(&self, x: &[f64]) -> (Law, DMatrix<f64>) {
        let law = if self.noncircular {
            Law::Hyperbolic { c1: x[0], c2: x[1] }
        } else {
            Law::Constant {
                n0: self.study.problem.pairs[0].baseline_ratio,
            }
        };
        let k = self.n_c();
        let g = DMatrix::from_fn(1, self.gain_scale.len(), |_, j| {
            x[k + j] * self.gain_scale[j]
        });
        (law, g)
    }

    /// The plant of a law (circular plants keep the baseline gear).
    pub fn plant(&self, law: Law) -> OneBeam {
        if self.noncircular {
            self.study.plant_with_law(law)
        } else {
            self.study.circular.clone()
        }
    }

    /// Full evaluation of a design point (law, gains) with the study's
    /// settings; `replay` freezes the step sequence.
    pub fn evaluate_design(
        &self,
        plant: &OneBeam,
        g: &DMatrix<f64>,
        replay: Option<&StepPlan>,
    ) -> Result<PointEvaluation, EvalError> {
        evaluate_point(
            self.study,
            plant,
            g,
            &self.weights,
            &self.limits,
            self.f_ref,
            replay,
            None,
            false,
        )
    }
}

/// Evaluates one (plant, gains) point against the design constraints.
/// `settings` overrides the study's integrator settings (verification).
#[allow(clippy::too_many_arguments)] // the point and everything it is judged by
pub fn evaluate_point(
    study: &OneBeamStudy,
    plant: &OneBeam,
    g: &DMatrix<f64>,
    weights: &BTreeMap<String, f64>,
    limits: &ConstraintSpec,
    f_ref: f64,
    replay: Option<&StepPlan>,
    settings: Option<&crate::sim::SimSettings>,
    history: bool,
) -> Result<PointEvaluation, EvalError> {
    let gear: &SlewGear = &plant.drive.gear;
    let (nmin, _) = plant.drive.ratio(gear.joint_range().0);
    if !(nmin.is_finite() && nmin > 0.0) {
        return Err(EvalError(
            "gear ratio not positive over the design range".into(),
        ));
    }
    let checks = gear.design_checks(201);
    let eig = study
        .closed_loop_eigs(plant, g)
        .iter()
        .map(|e| e.re)
        .fold(f64::NEG_INFINITY, f64::max);
    let opts = RunOptions {
        replay,
        record_steps: replay.is_none(),
        history,
    };
    let (slew, trace) = match settings {
        Some(s) => crate::sim::simulate_one_beam(plant, g, &study.q_diag, study.r, s, opts),
        None => study.simulate(plant, g, opts),
    }
    .map_err(|e| EvalError(e.to_string()))?;
    let j = &slew.joint;
    let lim = &gear.limits;
    let span = gear.span();
    let (lo, hi) = gear.joint_range();
    let m = gear.margin.max(1e-3 * span);
    // (name, value, limit, kind, scale)
    let rows: [(&str, f64, f64, &str, f64); 11] = [
        (
            "convexity_driving",
            checks.convexity_driving,
            lim.min_convexity_margin,
            "min",
            1.0,
        ),
        (
            "convexity_driven",
            checks.convexity_driven,
            lim.min_convexity_margin,
            "min",
            1.0,
        ),
        (
            "cam_extent",
            checks.cam_extent,
            lim.band_limit,
            "max",
            lim.band_limit,
        ),
        (
            "min_radius_driving",
            checks.min_radius_driving,
            lim.min_radius_fraction,
            "min",
            lim.min_radius_fraction.max(1e-3),
        ),
        (
            "min_radius_driven",
            checks.min_radius_driven,
            lim.min_radius_fraction,
            "min",
            lim.min_radius_fraction.max(1e-3),
        ),
        (
            "undershoot",
            j.undershoot,
            limits.max_undershoot,
            "max",
            limits.max_undershoot,
        ),
        (
            "overshoot",
            j.overshoot,
            limits.max_overshoot,
            "max",
            limits.max_overshoot.max(1e-3),
        ),
        (
            "residual_tip",
            j.residual_tip,
            limits.max_residual_tip_m,
            "max",
            limits.max_residual_tip_m,
        ),
        ("gear_range_max", j.theta_max, hi, "max", m),
        ("gear_range_min", j.theta_min, lo, "min", m),
        (
            "stability",
            eig,
            -limits.min_stability_margin_per_s,
            "max",
            limits.min_stability_margin_per_s.max(1e-2),
        ),
    ];
    let constraints = rows
        .iter()
        .map(|&(name, value, limit, kind, scale)| {
            let g = if kind == "max" {
                (value - limit) / scale
            } else {
                (limit - value) / scale
            };
            ConstraintValue {
                name: name.to_string(),
                value,
                limit,
                kind: kind.to_string(),
                g,
                satisfied: g <= 0.0,
            }
        })
        .collect();
    let objective = weighted_objective(weights, &slew) / f_ref;
    Ok(PointEvaluation {
        slew,
        constraints,
        objective,
        max_real_eig: eig,
        plan: trace.steps,
        history: trace.history,
    })
}

/// Simulation-based constraints are held this far (scaled units, i.e.
/// 0.2 % of their limits) inside their limits while optimising: the scoring
/// slews (rtol 1e-7) differ from the tight verification slews by up to ~5e-4
/// in these units (measured on the one-beam design's residual_tip), and the
/// verification must hold.
pub const SIMULATION_BACKOFF: f64 = 2e-3;

/// Exact (non-simulated) constraints are held this far inside, above the
/// optimiser's feasibility tolerance (1e-6), so a design at an active gear
/// or stability limit still satisfies it strictly.
pub const EXACT_BACKOFF: f64 = 2e-6;

/// The optimiser's g: every constraint backed off by [`EXACT_BACKOFF`] or,
/// for the simulated ones, [`SIMULATION_BACKOFF`].
fn optimiser_g(c: &[ConstraintValue]) -> Vec<f64> {
    c.iter()
        .map(|c| match c.name.as_str() {
            "undershoot" | "overshoot" | "residual_tip" | "gear_range_max" | "gear_range_min" => {
                c.g + SIMULATION_BACKOFF
            }
            _ => c.g + EXACT_BACKOFF,
        })
        .collect()
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

impl NlpProblem for SlewDesign<'_> {
    fn num_vars(&self) -> usize {
        self.n_c() + self.gain_scale.len()
    }
    fn num_ineq(&self) -> usize {
        CONSTRAINT_NAMES.len()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let mut lo = Vec::new();
        let mut hi = Vec::new();
        if self.noncircular {
            for (l, h) in self.c_bounds {
                lo.push(l);
                hi.push(h);
            }
        }
        for s in &self.gain_scale {
            let b = if *s > 0.0 { self.gain_factor } else { 0.0 };
            lo.push(-b);
            hi.push(b);
        }
        (lo, hi)
    }
    /// The replayed (frozen-step) slew is smooth to round-off; maxima over
    /// dense samples add a little: 1e-10 relative.
    fn noise(&self) -> Option<f64> {
        Some(1e-10)
    }
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        let (law, g) = self.decode(x);
        let plant = self.plant(law);
        let pe = self.evaluate_design(&plant, &g, None)?;
        if let Ok(mut c) = self.cache.lock() {
            *c = Some((bits(x), pe.plan.clone()));
        }
        Ok(Evaluation {
            f: pe.objective,
            g: optimiser_g(&pe.constraints),
            h: vec![],
        })
    }
    fn derivative_context(&self, x: &[f64]) -> Option<DerivativeContext> {
        let cached = self.cache.lock().ok().and_then(|c| {
            c.as_ref()
                .filter(|(b, _)| *b == bits(x))
                .map(|(_, p)| p.clone())
        });
        let plan = match cached {
            Some(p) => p,
            None => {
                let (law, g) = self.decode(x);
                self.evaluate_design(&self.plant(law), &g, None).ok()?.plan
            }
        };
        Some(Box::new(plan))
    }
    fn evaluate_near(&self, ctx: &DerivativeContext, x: &[f64]) -> Result<Evaluation, EvalError> {
        let plan = ctx.downcast_ref::<StepPlan>();
        let (law, g) = self.decode(x);
        let pe = self.evaluate_design(&self.plant(law), &g, plan)?;
        Ok(Evaluation {
            f: pe.objective,
            g: optimiser_g(&pe.constraints),
            h: vec![],
        })
    }
}
