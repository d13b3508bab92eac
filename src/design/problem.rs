//! The slewing design as an optimisation problem (MODEL.md §7), seen by the
//! optimiser only through [`NlpProblem`]: variables scaled to order one
//! (c1, c2 in rad; each gain as a multiple of |G₀ᵢ|), a normalised weighted
//! objective, and every constraint separately as g(x) ≤ 0 divided by its
//! natural scale. Finite differences replay the base point's step sequence
//! (a frozen discretisation), so they see a smooth function.

use crate::gear::Law;
use crate::opt::{DerivativeContext, EvalError, Evaluation, NlpProblem};
use crate::problem::ConstraintSpec;
use crate::sim::{RunOptions, SimSettings, StepPlan};
use crate::study::{Metrics, Outcome, Plant, Study};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::Mutex;

/// Per-pair constraint names, then per-joint, then the global one; for
/// two joints each per-pair/per-joint name gets a `_1`/`_2` suffix.
pub const PAIR_CONSTRAINTS: [&str; 5] = [
    "convexity_driving",
    "convexity_driven",
    "cam_extent",
    "min_radius_driving",
    "min_radius_driven",
];
pub const JOINT_CONSTRAINTS: [&str; 5] = [
    "undershoot",
    "overshoot",
    "residual_tip",
    "gear_range_max",
    "gear_range_min",
];

/// Names of the constraints of a plant with `joints` joints, in the order of g.
pub fn constraint_names(joints: usize) -> Vec<String> {
    let sfx = |k: usize| {
        if joints > 1 {
            format!("_{}", k + 1)
        } else {
            String::new()
        }
    };
    let mut v = Vec::new();
    for k in 0..joints {
        v.extend(PAIR_CONSTRAINTS.iter().map(|n| format!("{n}{}", sfx(k))));
    }
    for k in 0..joints {
        v.extend(JOINT_CONSTRAINTS.iter().map(|n| format!("{n}{}", sfx(k))));
    }
    v.push("stability".into());
    v
}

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
    pub outcome: Outcome,
    pub constraints: Vec<ConstraintValue>,
    pub objective: f64,
    pub max_real_eig: f64,
}

/// The design problem of one case (circular: gains only; noncircular: the
/// pairs' c1, c2 and the gains).
pub struct SlewDesign<'a> {
    pub study: &'a Study,
    pub noncircular: bool,
    /// Gain scales |G₀ᵢ| (row-major; a zero G₀ᵢ fixes that gain at zero).
    pub gain_scale: Vec<f64>,
    pub gain_shape: (usize, usize),
    pub c_bounds: [(f64, f64); 2],
    pub gain_factor: f64,
    pub weights: BTreeMap<String, f64>,
    pub limits: ConstraintSpec,
    /// The objective's normalisation (its value for case 1).
    pub f_ref: f64,
    base: Plant,
    cache: Mutex<Option<(Vec<u64>, StepPlan)>>,
    /// Extra back-off per constraint (scaled units), added after a
    /// verification run found the scoring slews optimistic there.
    pub extra_backoff: Vec<f64>,
}

/// The weighted objective of a slew's metrics (unnormalised): per-joint
/// metrics are summed over the joints (links), MODEL.md §7.
pub fn weighted_objective(weights: &BTreeMap<String, f64>, m: &Metrics) -> f64 {
    weights
        .iter()
        .map(|(k, w)| {
            let per_joint =
                |f: fn(&crate::sim::JointMetrics) -> f64| m.joints.iter().map(f).sum::<f64>();
            w * match k.as_str() {
                "tip_ise" => per_joint(|j| j.tip_ise),
                "tip_rms" => per_joint(|j| j.tip_rms),
                "tip_peak" => per_joint(|j| j.tip_peak),
                "residual_tip" => per_joint(|j| j.residual_tip),
                "final_error" => per_joint(|j| j.final_error),
                "settle_band_error" => per_joint(|j| j.settle_band_error),
                "electrical_energy" => per_joint(|j| j.electrical_energy),
                "peak_voltage" => per_joint(|j| j.peak_voltage),
                "peak_current" => per_joint(|j| j.peak_current),
                "peak_torque" => per_joint(|j| j.peak_torque),
                "quadratic_index" => m.quadratic_index,
                _ => f64::NAN,
            }
        })
        .sum()
}

impl<'a> SlewDesign<'a> {
    /// `None` when the problem has no design section.
    pub fn new(study: &'a Study, noncircular: bool, f_ref: f64) -> Option<Self> {
        let d = study.problem().design.clone()?;
        let g0 = &study.lqr().g0;
        let gain_scale = (0..g0.nrows())
            .flat_map(|i| (0..g0.ncols()).map(move |j| (i, j)))
            .map(|(i, j)| g0[(i, j)].abs())
            .collect();
        Some(SlewDesign {
            study,
            noncircular,
            gain_scale,
            gain_shape: g0.shape(),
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
            base: if noncircular {
                study.noncircular()
            } else {
                study.circular()
            },
            cache: Mutex::new(None),
            extra_backoff: vec![0.0; constraint_names(study.noncircular().joints()).len()],
        })
    }

    fn joints(&self) -> usize {
        self.base.joints()
    }

    fn n_c(&self) -> usize {
        if self.noncircular {
            2 * self.joints()
        } else {
            0
        }
    }

    /// The starting point: the problem's laws (noncircular) and G₀.
    pub fn start_point(&self) -> Vec<f64> {
        let mut x = Vec::new();
        if self.noncircular {
            for g in self.base.gears() {
                match g.pair.law {
                    Law::Hyperbolic { c1, c2 } => x.extend([c1, c2]),
                    _ => x.extend([1.0, 1.0]),
                }
            }
        }
        let g0 = &self.study.lqr().g0;
        let (r, c) = self.gain_shape;
        for (k, s) in self.gain_scale.iter().enumerate() {
            let g = g0[(k / c, k % c)];
            let _ = r;
            x.push(if *s > 0.0 { g / s } else { 0.0 });
        }
        x
    }

    /// Laws and gains of a point.
    pub fn decode(&self, x: &[f64]) -> (Vec<Law>, DMatrix<f64>) {
        let laws = if self.noncircular {
            (0..self.joints())
                .map(|k| Law::Hyperbolic {
                    c1: x[2 * k],
                    c2: x[2 * k + 1],
                })
                .collect()
        } else {
            self.base
                .gears()
                .iter()
                .map(|g| g.pair.law.clone())
                .collect()
        };
        let k0 = self.n_c();
        let (r, c) = self.gain_shape;
        let g = DMatrix::from_fn(r, c, |i, j| x[k0 + i * c + j] * self.gain_scale[i * c + j]);
        (laws, g)
    }

    /// The plant of a set of laws (circular plants keep their baseline).
    pub fn plant(&self, laws: &[Law]) -> Plant {
        if self.noncircular {
            self.base.with_laws(laws)
        } else {
            self.base.clone()
        }
    }

    /// Full evaluation of a design point with the study's settings;
    /// `replay` freezes the step sequence.
    pub fn evaluate_design(
        &self,
        plant: &Plant,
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
    study: &Study,
    plant: &Plant,
    g: &DMatrix<f64>,
    weights: &BTreeMap<String, f64>,
    limits: &ConstraintSpec,
    f_ref: f64,
    replay: Option<&StepPlan>,
    settings: Option<&SimSettings>,
    history: bool,
) -> Result<PointEvaluation, EvalError> {
    let gears = plant.gears();
    for gear in &gears {
        let (n, _) = gear.ratio(gear.joint_range().0);
        if !(n.is_finite() && n > 0.0) {
            return Err(EvalError(
                "gear ratio not positive over the design range".into(),
            ));
        }
    }
    let eig = study
        .closed_loop_eigs(plant, g)
        .iter()
        .map(|e| e.re)
        .fold(f64::NEG_INFINITY, f64::max);
    let opts = RunOptions {
        replay,
        record_steps: replay.is_none(),
        history,
        step_states: false,
    };
    let outcome = study
        .run(plant, g, opts, settings)
        .map_err(|e| EvalError(e.to_string()))?;
    let names = constraint_names(gears.len());
    // (value, limit, kind, scale) per constraint, in the order of `names`.
    let mut rows: Vec<(f64, f64, &str, f64)> = Vec::new();
    for gear in &gears {
        let ch = gear.design_checks(201);
        let lim = &gear.limits;
        let rf = lim.min_radius_fraction.max(1e-3);
        rows.push((ch.convexity_driving, lim.min_convexity_margin, "min", 1.0));
        rows.push((ch.convexity_driven, lim.min_convexity_margin, "min", 1.0));
        rows.push((ch.cam_extent, lim.band_limit, "max", lim.band_limit));
        rows.push((ch.min_radius_driving, lim.min_radius_fraction, "min", rf));
        rows.push((ch.min_radius_driven, lim.min_radius_fraction, "min", rf));
    }
    for (gear, j) in gears.iter().zip(&outcome.metrics.joints) {
        let (lo, hi) = gear.joint_range();
        let m = gear.margin.max(1e-3 * gear.span());
        rows.push((
            j.undershoot,
            limits.max_undershoot,
            "max",
            limits.max_undershoot,
        ));
        rows.push((
            j.overshoot,
            limits.max_overshoot,
            "max",
            limits.max_overshoot.max(1e-3),
        ));
        rows.push((
            j.residual_tip,
            limits.max_residual_tip_m,
            "max",
            limits.max_residual_tip_m,
        ));
        rows.push((j.theta_max, hi, "max", m));
        rows.push((j.theta_min, lo, "min", m));
    }
    let sigma = limits.min_stability_margin_per_s;
    rows.push((eig, -sigma, "max", sigma.max(1e-2)));
    let constraints = names
        .into_iter()
        .zip(rows)
        .map(|(name, (value, limit, kind, scale))| {
            let g = if kind == "max" {
                (value - limit) / scale
            } else {
                (limit - value) / scale
            };
            ConstraintValue {
                name,
                value,
                limit,
                kind: kind.to_string(),
                g,
                satisfied: g <= 0.0,
            }
        })
        .collect();
    let objective = weighted_objective(weights, &outcome.metrics) / f_ref;
    Ok(PointEvaluation {
        outcome,
        constraints,
        objective,
        max_real_eig: eig,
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
fn optimiser_g(c: &[ConstraintValue], extra: &[f64]) -> Vec<f64> {
    c.iter()
        .zip(extra)
        .map(|(c, e)| {
            let simulated = JOINT_CONSTRAINTS.iter().any(|n| c.name.starts_with(n));
            c.g + e
                + if simulated {
                    SIMULATION_BACKOFF
                } else {
                    EXACT_BACKOFF
                }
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
        constraint_names(self.joints()).len()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let mut lo = Vec::new();
        let mut hi = Vec::new();
        if self.noncircular {
            for _ in 0..self.joints() {
                for (l, h) in self.c_bounds {
                    lo.push(l);
                    hi.push(h);
                }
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
        let (laws, g) = self.decode(x);
        let plant = self.plant(&laws);
        let pe = self.evaluate_design(&plant, &g, None)?;
        if let Ok(mut c) = self.cache.lock() {
            *c = Some((bits(x), pe.outcome.plan.clone()));
        }
        Ok(Evaluation {
            f: pe.objective,
            g: optimiser_g(&pe.constraints, &self.extra_backoff),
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
                let (laws, g) = self.decode(x);
                self.evaluate_design(&self.plant(&laws), &g, None)
                    .ok()?
                    .outcome
                    .plan
            }
        };
        Some(Box::new(plan))
    }
    fn evaluate_near(&self, ctx: &DerivativeContext, x: &[f64]) -> Result<Evaluation, EvalError> {
        let plan = ctx.downcast_ref::<StepPlan>();
        let (laws, g) = self.decode(x);
        let pe = self.evaluate_design(&self.plant(&laws), &g, plan)?;
        Ok(Evaluation {
            f: pe.objective,
            g: optimiser_g(&pe.constraints, &self.extra_backoff),
            h: vec![],
        })
    }
}
