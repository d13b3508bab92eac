//! The slewing design as an optimisation problem (MODEL.md §7), seen by the
//! optimiser only through [`NlpProblem`]: variables of order one (the gear
//! variables — c1, c2 in rad for a noncircular pair, n0 for a circular one —
//! and each gain as a multiple of |G₀ᵢ|), a normalised weighted objective,
//! and every constraint separately as g(x) ≤ 0 divided by its natural
//! scale. The max-over-time constraints reach the optimiser in their smooth,
//! windowed form (one row per fixed time window, see
//! [`crate::sim::metrics::Windows`]); the reported values are the exact
//! maxima. Finite differences replay the base point's step sequence (a
//! frozen discretisation), so they see a smooth function.

use crate::gear::Law;
use crate::opt::{DerivativeContext, EvalError, Evaluation, NlpProblem};
use crate::problem::{ConstraintSpec, Metric, TimeMaxima};
use crate::sim::metrics::{
    JointKs, JointProbes, Windows, CANDIDATES, OVERSHOOT_WINDOW_S, RESIDUAL_WINDOW_S, WINDOW_S,
};
use crate::sim::{RunOptions, SimSettings, StepPlan};

/// A frozen discretisation (the derivative context of a design point): its
/// step sequence and the sample numbers of its windows' candidate peaks.
#[derive(Clone, Debug, PartialEq)]
pub struct Frozen {
    pub plan: StepPlan,
    pub probes: Vec<JointProbes>,
    /// The scenarios' own discretisations (case 6), in scenario order.
    pub scenarios: Vec<Frozen>,
}
use crate::study::{Metrics, Outcome, Plant, Study};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::Mutex;

/// What a constraint of the design problem bounds (MODEL.md §7): five per
/// gear pair, five per joint (from the slew) and the loop's stability.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ConstraintKind {
    ConvexityDriving,
    ConvexityDriven,
    CamExtent,
    MinRadiusDriving,
    MinRadiusDriven,
    Undershoot,
    Overshoot,
    ResidualTip,
    GearRangeMax,
    GearRangeMin,
    Stability,
}

impl ConstraintKind {
    /// Per gear pair, in the order of g.
    pub const PAIR: [ConstraintKind; 5] = [
        ConstraintKind::ConvexityDriving,
        ConstraintKind::ConvexityDriven,
        ConstraintKind::CamExtent,
        ConstraintKind::MinRadiusDriving,
        ConstraintKind::MinRadiusDriven,
    ];
    /// Per joint, in the order of g: maxima and minima over a slew.
    pub const JOINT: [ConstraintKind; 5] = [
        ConstraintKind::Undershoot,
        ConstraintKind::Overshoot,
        ConstraintKind::ResidualTip,
        ConstraintKind::GearRangeMax,
        ConstraintKind::GearRangeMin,
    ];

    /// The name result files and reports use.
    pub fn name(self) -> &'static str {
        match self {
            ConstraintKind::ConvexityDriving => "convexity_driving",
            ConstraintKind::ConvexityDriven => "convexity_driven",
            ConstraintKind::CamExtent => "cam_extent",
            ConstraintKind::MinRadiusDriving => "min_radius_driving",
            ConstraintKind::MinRadiusDriven => "min_radius_driven",
            ConstraintKind::Undershoot => "undershoot",
            ConstraintKind::Overshoot => "overshoot",
            ConstraintKind::ResidualTip => "residual_tip",
            ConstraintKind::GearRangeMax => "gear_range_max",
            ConstraintKind::GearRangeMin => "gear_range_min",
            ConstraintKind::Stability => "stability",
        }
    }

    /// A value read from a slew (backed off by [`SIMULATION_BACKOFF`]),
    /// not computed exactly from the gears or the loop.
    pub fn is_simulated(self) -> bool {
        Self::JOINT.contains(&self)
    }
}

/// A constraint of the design problem: its kind and, on a structure with
/// more than one joint, the joint it is of (the name's `_1`/`_2` suffix).
/// Written to files as its name (`undershoot`, `cam_extent_2`, `stability`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ConstraintName {
    pub kind: ConstraintKind,
    /// 0-based; `None` for the stability constraint and on one joint.
    pub joint: Option<usize>,
}

impl std::fmt::Display for ConstraintName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.kind.name())?;
        match self.joint {
            Some(j) => write!(f, "_{}", j + 1),
            None => Ok(()),
        }
    }
}

impl std::str::FromStr for ConstraintName {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let all = ConstraintKind::PAIR
            .into_iter()
            .chain(ConstraintKind::JOINT)
            .chain([ConstraintKind::Stability]);
        let kind_of = |n: &str| all.clone().find(|k| k.name() == n);
        if let Some(kind) = kind_of(s) {
            return Ok(ConstraintName { kind, joint: None });
        }
        // A written suffix is always canonical (`_1`, `_2`, …, never `_01`).
        let suffixed = s.rsplit_once('_').and_then(|(n, d)| {
            let j = d
                .parse::<usize>()
                .ok()
                .filter(|&j| j >= 1 && j.to_string() == d)?;
            Some((kind_of(n)?, j - 1))
        });
        match suffixed {
            Some((kind, j)) if kind != ConstraintKind::Stability => Ok(ConstraintName {
                kind,
                joint: Some(j),
            }),
            _ => Err(format!("`{s}` is not a constraint of the design problem")),
        }
    }
}

impl Serialize for ConstraintName {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for ConstraintName {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// The constraints of a plant with `joints` joints, in the order of g:
/// per pair, then per joint, then stability.
pub fn constraint_names(joints: usize) -> Vec<ConstraintName> {
    let joint = |k: usize| (joints > 1).then_some(k);
    let mut v = Vec::new();
    for k in 0..joints {
        v.extend(ConstraintKind::PAIR.map(|kind| ConstraintName {
            kind,
            joint: joint(k),
        }));
    }
    for k in 0..joints {
        v.extend(ConstraintKind::JOINT.map(|kind| ConstraintName {
            kind,
            joint: joint(k),
        }));
    }
    v.push(ConstraintName {
        kind: ConstraintKind::Stability,
        joint: None,
    });
    v
}

/// Which side of its limit a constraint keeps its value.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Sense {
    /// value ≤ limit
    Max,
    /// value ≥ limit
    Min,
}

impl Sense {
    /// The relation symbol for people.
    pub fn symbol(self) -> &'static str {
        match self {
            Sense::Max => "≤",
            Sense::Min => "≥",
        }
    }
}

/// What a design varies besides the gains.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GearVariables {
    /// Circular pairs: the constant ratio n0 of each (case 3).
    Ratio,
    /// Hyperbolic pairs: c1, c2 of each (case 4).
    Hyperbolic,
    /// None: the base plant's pairs as they are, only the gains vary (case
    /// 5: case 3's circular pairs).
    Fixed,
}

impl GearVariables {
    /// What an optimised case of a design run varies: case 3 the circular
    /// ratios, case 5 only the gains (case 3's pairs), cases 4 and 6 the
    /// hyperbolic laws.
    pub fn of_case(id: u8) -> Self {
        match id {
            3 => GearVariables::Ratio,
            5 => GearVariables::Fixed,
            _ => GearVariables::Hyperbolic,
        }
    }
}

/// Optimiser rows per window of a form.
fn rows_per_window(form: TimeMaxima) -> usize {
    match form {
        TimeMaxima::Peaks | TimeMaxima::Both | TimeMaxima::PeaksThenKs => CANDIDATES,
        TimeMaxima::Ks { .. } => 1,
    }
}

/// One constraint's value against its limit.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ConstraintValue {
    pub name: ConstraintName,
    /// The quantity (units of the metric: rad, m, 1/s, or dimensionless).
    pub value: f64,
    /// The limit it is held to.
    pub limit: f64,
    pub kind: Sense,
    /// The scaled constraint g ≤ 0 the optimiser sees: (value − limit)/scale
    /// for a maximum, (limit − value)/scale for a minimum.
    pub g: f64,
    pub scale: f64,
    pub satisfied: bool,
    /// Within 0.1 % of its limit (|g| ≤ [`ACTIVE_WITHIN`]): a constraint
    /// the design is pressed against.
    pub active: bool,
}

/// A constraint this close to its limit (scaled) is reported active: the
/// back-offs hold simulated ones 0.02–0.06 % inside.
pub const ACTIVE_WITHIN: f64 = 1e-3;

/// Frozen discretisations kept per design problem (one per concurrent
/// start is what matters; a few more cost little).
const CACHED_POINTS: usize = 8;

/// Everything one design point evaluates to.
#[derive(Clone, Debug)]
pub struct PointEvaluation {
    pub outcome: Outcome,
    pub constraints: Vec<ConstraintValue>,
    /// The optimiser's rows of each constraint (scaled g, no back-off): one
    /// for an exact constraint, one per window for a max over time.
    pub rows: Vec<Vec<f64>>,
    pub objective: f64,
    pub max_real_eig: f64,
    /// Case 6: every scenario's own evaluation (the nominal is this one's
    /// outcome), and the objective's mean and standard deviation over the
    /// nominal and the scenarios (normalised); empty and `None` otherwise.
    pub scenarios: Vec<PointEvaluation>,
    pub spread: Option<(f64, f64)>,
}

/// The design problem of one case: the gains and the gear variables.
pub struct SlewDesign<'a> {
    pub study: &'a Study,
    pub gears: GearVariables,
    /// Gain scales |G₀ᵢ| (row-major; a zero G₀ᵢ fixes that gain at zero).
    pub gain_scale: Vec<f64>,
    pub gain_shape: (usize, usize),
    pub c_bounds: [(f64, f64); 2],
    pub n0_bounds: (f64, f64),
    pub gain_factor: f64,
    pub weights: BTreeMap<Metric, f64>,
    pub limits: ConstraintSpec,
    /// The objective's normalisation (its value for case 1).
    pub f_ref: f64,
    /// Follow the ZVD-shaped reference of MODEL.md §7a, re-designed for the
    /// closed loop at every point's gains (case 5); else the plain step.
    pub shaped: bool,
    /// The mode the shaper follows (chosen at the start point's gains).
    pub shaped_mode: Option<crate::model::shaper::ShapedMode>,
    base: Plant,
    /// The frozen discretisations of the last points evaluated (by their
    /// bits), so the difference columns at a point just evaluated need no
    /// slew of their own; a few, since a case's multistart starts share
    /// this problem concurrently.
    cache: Mutex<Vec<(Vec<u64>, Frozen)>>,
    /// Extra back-off per constraint (scaled units), added after a
    /// verification run found the scoring slews optimistic there.
    pub extra_backoff: Vec<f64>,
    /// Rows per constraint (windows), fixed by the problem's times.
    pub row_counts: Vec<usize>,
    /// The smooth form of the max-over-time constraints.
    pub form: TimeMaxima,
    /// The scoring slews' integrator settings (for the current form).
    pub scoring: SimSettings,
    /// Case 6 (robust design): the scenario set besides the nominal plant —
    /// each sample's study and its base plant — and κ; empty otherwise.
    pub scenarios: Vec<(&'a Study, Plant)>,
    pub kappa: f64,
}

/// Optimiser rows per constraint of a plant (in the order of
/// [`constraint_names`]): one for an exact constraint, rows per window
/// times the windows for a max over time.
fn row_counts(base: &Plant, form: TimeMaxima) -> Vec<usize> {
    let joints = base.joints();
    let (t_req, horizon) = base.times();
    let k = rows_per_window(form);
    let whole = k * Windows::covering(0.0, horizon, WINDOW_S).count;
    let over = k * Windows::covering(0.0, horizon, OVERSHOOT_WINDOW_S).count;
    let late = k * Windows::covering(t_req, horizon, WINDOW_S).count;
    let residual = k * Windows::covering(t_req, horizon, RESIDUAL_WINDOW_S).count;
    let mut rows = vec![1; ConstraintKind::PAIR.len() * joints];
    for _ in 0..joints {
        // undershoot, overshoot, residual_tip, gear_range_max, gear_range_min
        rows.extend([late, over, residual, whole, whole]);
    }
    rows.push(1);
    rows
}

/// What a point's slew keeps beyond the optimiser's values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Record {
    /// What the objective and the constraints read (the optimiser's
    /// slews): the motion signals are sampled only where the objective
    /// weighs one of their peaks ([`Metric::needs_motion`]); the peaks
    /// left out are NaN.
    Scoring,
    /// Every metric (verification, reports, studies).
    Metrics,
    /// Every metric and the time histories.
    Histories,
}

/// The weighted objective of a slew's metrics (unnormalised): per-joint
/// metrics are summed over the joints (links), MODEL.md §7.
pub fn weighted_objective(weights: &BTreeMap<Metric, f64>, m: &Metrics) -> f64 {
    weights
        .iter()
        .map(|(k, w)| {
            let per_joint =
                |f: fn(&crate::sim::JointMetrics) -> f64| m.joints.iter().map(f).sum::<f64>();
            w * match k {
                Metric::TipIse => per_joint(|j| j.tip_ise),
                Metric::TipRms => per_joint(|j| j.tip_rms),
                Metric::TipPeak => per_joint(|j| j.tip_peak),
                Metric::ResidualTip => per_joint(|j| j.residual_tip),
                Metric::FinalError => per_joint(|j| j.final_error),
                Metric::SettleBandError => per_joint(|j| j.settle_band_error),
                Metric::ElectricalEnergy => per_joint(|j| j.electrical_energy),
                Metric::PeakVoltage => per_joint(|j| j.peak_voltage),
                Metric::PeakCurrent => per_joint(|j| j.peak_current),
                Metric::PeakTorque => per_joint(|j| j.peak_torque),
                Metric::QuadraticIndex => m.quadratic_index,
            }
        })
        .sum()
}

impl<'a> SlewDesign<'a> {
    /// `None` when the problem has no design section.
    pub fn new(study: &'a Study, gears: GearVariables, f_ref: f64) -> Option<Self> {
        let d = study.problem().design.clone()?;
        let g0 = &study.lqr().g0;
        let gain_scale = (0..g0.nrows())
            .flat_map(|i| (0..g0.ncols()).map(move |j| (i, j)))
            .map(|(i, j)| g0[(i, j)].abs())
            .collect();
        let base = match gears {
            GearVariables::Hyperbolic => study.noncircular(),
            GearVariables::Ratio | GearVariables::Fixed => study.circular(),
        };
        let joints = base.joints();
        let form = d.time_maxima.forms()[0];
        let row_counts = row_counts(&base, form);
        Some(SlewDesign {
            study,
            gears,
            gain_scale,
            gain_shape: g0.shape(),
            c_bounds: [
                (d.c1_bounds.lo, d.c1_bounds.hi),
                (d.c2_bounds.lo, d.c2_bounds.hi),
            ],
            n0_bounds: (d.n0_bounds[0], d.n0_bounds[1]),
            gain_factor: d.gain_bound_factor,
            weights: d.objective,
            limits: d.constraints,
            f_ref: if f_ref > 0.0 && f_ref.is_finite() {
                f_ref
            } else {
                1.0
            },
            shaped: false,
            shaped_mode: None,
            base,
            cache: Mutex::new(Vec::new()),
            extra_backoff: vec![0.0; constraint_names(joints).len()],
            row_counts,
            form,
            scoring: super::accuracy::for_form(study, form),
            scenarios: Vec::new(),
            kappa: 0.0,
        })
    }

    /// The robust design (case 6): c1, c2 and the gains for mean + κ·std of
    /// the objective over the nominal plant and `scenarios`, every
    /// constraint's rows on every scenario. The gains stay multiples of
    /// the nominal |G₀|: one gain matrix for every plant.
    pub fn robust(
        study: &'a Study,
        scenarios: &'a [Study],
        kappa: f64,
        f_ref: f64,
    ) -> Option<Self> {
        let mut d = SlewDesign::new(study, GearVariables::Hyperbolic, f_ref)?;
        d.scenarios = scenarios.iter().map(|s| (s, s.noncircular())).collect();
        d.kappa = kappa;
        d.row_counts = d.rows_for(d.form);
        Some(d)
    }

    /// Rows per constraint in `form`: every scenario's rows (nominal first).
    fn rows_for(&self, form: TimeMaxima) -> Vec<usize> {
        let per = 1 + self.scenarios.len();
        row_counts(&self.base, form)
            .into_iter()
            .map(|n| n * per)
            .collect()
    }

    /// The design of the gains alone on `base` (its pairs fixed), with the
    /// shaped reference when `shaped_from` gives the gains whose closed loop
    /// chooses the mode to shape for (case 5: case 3's optimum).
    pub fn gains_only(
        study: &'a Study,
        base: Plant,
        f_ref: f64,
        shaped_from: Option<&DMatrix<f64>>,
    ) -> Option<Self> {
        let mut d = SlewDesign::new(study, GearVariables::Fixed, f_ref)?;
        if let Some(g) = shaped_from {
            d.shaped = true;
            d.shaped_mode = study.zvd_shaper(&base, g, None).mode;
        }
        d.base = base;
        Some(d)
    }

    fn joints(&self) -> usize {
        self.base.joints()
    }

    /// Switches the smooth form of the max-over-time constraints (the
    /// optimiser's rows change with it).
    pub fn set_form(&mut self, form: TimeMaxima) {
        self.form = form;
        self.scoring = super::accuracy::for_form(self.study, form);
        self.row_counts = self.rows_for(form);
        if let Ok(mut c) = self.cache.lock() {
            c.clear();
        }
    }

    /// The variables' names, in order: `c1`, `c2` or `n0` per pair (with a
    /// `_k` suffix for two pairs), then `G[i][j]`.
    pub fn variable_names(&self) -> Vec<String> {
        let j = self.joints();
        let sfx = |k: usize| {
            if j > 1 {
                format!("_{}", k + 1)
            } else {
                String::new()
            }
        };
        let mut v = Vec::new();
        for k in 0..j {
            match self.gears {
                GearVariables::Hyperbolic => {
                    v.extend([format!("c1{}", sfx(k)), format!("c2{}", sfx(k))])
                }
                GearVariables::Ratio => v.push(format!("n0{}", sfx(k))),
                GearVariables::Fixed => {}
            }
        }
        let (r, c) = self.gain_shape;
        for i in 0..r {
            for jj in 0..c {
                v.push(format!("G[{i}][{jj}]"));
            }
        }
        v
    }

    /// Number of gear variables (before the gains).
    pub fn n_gear(&self) -> usize {
        match self.gears {
            GearVariables::Hyperbolic => 2 * self.joints(),
            GearVariables::Ratio => self.joints(),
            GearVariables::Fixed => 0,
        }
    }

    /// The starting point: the problem's laws (c1, c2 or the baseline n0)
    /// and G₀.
    pub fn start_point(&self) -> Vec<f64> {
        let mut x = Vec::new();
        for g in self.base.gears() {
            match (self.gears, &g.pair.law) {
                (GearVariables::Hyperbolic, Law::Hyperbolic { c1, c2 }) => x.extend([*c1, *c2]),
                (GearVariables::Hyperbolic, _) => x.extend([1.0, 1.0]),
                (GearVariables::Ratio, Law::Constant { n0 }) => x.push(*n0),
                (GearVariables::Ratio, _) => x.push(1.0),
                (GearVariables::Fixed, _) => {}
            }
        }
        let g0 = &self.study.lqr().g0;
        let c = self.gain_shape.1;
        for (k, s) in self.gain_scale.iter().enumerate() {
            let g = g0[(k / c, k % c)];
            x.push(if *s > 0.0 { g / s } else { 0.0 });
        }
        x
    }

    /// A point with these gear variables and the gains of `other` (a point
    /// of a design with other gear variables).
    pub fn with_gains_of(&self, gear: &[f64], other: &[f64], other_gear: usize) -> Vec<f64> {
        let mut x = gear.to_vec();
        x.extend_from_slice(&other[other_gear..]);
        x
    }

    /// Laws and gains of a point.
    pub fn decode(&self, x: &[f64]) -> (Vec<Law>, DMatrix<f64>) {
        let fixed = self.base.gears();
        let laws = (0..self.joints())
            .map(|k| match self.gears {
                GearVariables::Hyperbolic => Law::Hyperbolic {
                    c1: x[2 * k],
                    c2: x[2 * k + 1],
                },
                GearVariables::Ratio => Law::Constant { n0: x[k] },
                GearVariables::Fixed => fixed[k].pair.law.clone(),
            })
            .collect();
        let k0 = self.n_gear();
        let (r, c) = self.gain_shape;
        let g = DMatrix::from_fn(r, c, |i, j| x[k0 + i * c + j] * self.gain_scale[i * c + j]);
        (laws, g)
    }

    /// The plant and gains of a point, with the reference it follows.
    pub fn point(&self, x: &[f64]) -> (Plant, DMatrix<f64>) {
        let (laws, g) = self.decode(x);
        let plant = self.base.with_laws(&laws);
        if self.shaped {
            let shaper = match &self.shaped_mode {
                Some(m) => self.study.zvd_shaper(&plant, &g, Some(m)),
                None => crate::model::Shaper::step(),
            };
            (plant.with_shaper(shaper), g)
        } else {
            (plant, g)
        }
    }

    /// Full evaluation of a design point with the scoring settings;
    /// `replay` freezes the discretisation.
    pub fn evaluate_design(
        &self,
        plant: &Plant,
        g: &DMatrix<f64>,
        replay: Option<&Frozen>,
    ) -> Result<PointEvaluation, EvalError> {
        self.evaluate_with(
            plant,
            g,
            replay,
            self.form,
            Some(&self.scoring),
            Record::Scoring,
        )
    }

    /// Evaluation of a point in `form` at `settings` (None: the study's):
    /// the nominal plant and, for case 6, every scenario with the same
    /// laws and gains, combined by [`combine_scenarios`].
    pub fn evaluate_with(
        &self,
        plant: &Plant,
        g: &DMatrix<f64>,
        replay: Option<&Frozen>,
        form: TimeMaxima,
        settings: Option<&SimSettings>,
        record: Record,
    ) -> Result<PointEvaluation, EvalError> {
        let nominal = evaluate_point(
            self.study,
            plant,
            g,
            &self.weights,
            &self.limits,
            self.f_ref,
            replay,
            form,
            settings,
            record,
        )?;
        if self.scenarios.is_empty() {
            return Ok(nominal);
        }
        let laws: Vec<Law> = plant.gears().iter().map(|x| x.pair.law.clone()).collect();
        let mut each = Vec::with_capacity(self.scenarios.len());
        for (k, (study, base)) in self.scenarios.iter().enumerate() {
            let pe = evaluate_point(
                study,
                &base.with_laws(&laws),
                g,
                &self.weights,
                &self.limits,
                self.f_ref,
                replay.and_then(|r| r.scenarios.get(k)),
                form,
                settings,
                // The histories are the nominal plant's.
                match record {
                    Record::Histories => Record::Metrics,
                    other => other,
                },
            )
            .map_err(|e| EvalError(format!("scenario {}: {}", k + 1, e.0)))?;
            each.push(pe);
        }
        Ok(combine_scenarios(nominal, each, self.kappa))
    }
}

/// One evaluation of the scenario set: the objective is the mean plus κ
/// population standard deviations over the nominal and the scenarios;
/// each constraint is reported at its worst scenario (the largest g, the
/// nominal first on ties) and gives the optimiser every scenario's rows.
pub fn combine_scenarios(
    nominal: PointEvaluation,
    scenarios: Vec<PointEvaluation>,
    kappa: f64,
) -> PointEvaluation {
    let all: Vec<&PointEvaluation> = std::iter::once(&nominal).chain(&scenarios).collect();
    let n = all.len() as f64;
    let mean = all.iter().map(|p| p.objective).sum::<f64>() / n;
    let var = all
        .iter()
        .map(|p| (p.objective - mean).powi(2))
        .sum::<f64>()
        / n;
    let std = var.sqrt();
    let constraints = (0..nominal.constraints.len())
        .map(|c| {
            all.iter()
                .map(|p| &p.constraints[c])
                .fold(None::<&ConstraintValue>, |w, x| match w {
                    Some(w) if !(x.g > w.g) => Some(w),
                    _ => Some(x),
                })
                .cloned()
                .unwrap_or_else(|| nominal.constraints[c].clone())
        })
        .collect();
    let rows = (0..nominal.rows.len())
        .map(|c| all.iter().flat_map(|p| p.rows[c].iter().copied()).collect())
        .collect();
    let max_real_eig = all
        .iter()
        .map(|p| p.max_real_eig)
        .fold(f64::NEG_INFINITY, f64::max);
    PointEvaluation {
        constraints,
        rows,
        objective: mean + kappa * std,
        max_real_eig,
        spread: Some((mean, std)),
        outcome: nominal.outcome,
        scenarios,
    }
}

/// Evaluates one (plant, gains) point against the design constraints.
/// `settings` overrides the study's integrator settings (verification).
#[allow(clippy::too_many_arguments)] // the point and everything it is judged by
pub fn evaluate_point(
    study: &Study,
    plant: &Plant,
    g: &DMatrix<f64>,
    weights: &BTreeMap<Metric, f64>,
    limits: &ConstraintSpec,
    f_ref: f64,
    replay: Option<&Frozen>,
    form: TimeMaxima,
    settings: Option<&SimSettings>,
    record: Record,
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
    // NaN (eigenvalues that cannot be computed) stays NaN: never a margin.
    let eig =
        study
            .closed_loop_eigs(plant, g)
            .iter()
            .map(|e| e.re)
            .fold(f64::NEG_INFINITY, |a, v| {
                if a.is_nan() || v.is_nan() {
                    f64::NAN
                } else {
                    a.max(v)
                }
            });
    // KS sharpness per unit of each signal: ρ over its constraint's scale.
    let ks: Vec<JointKs> = match form {
        TimeMaxima::Peaks | TimeMaxima::Both | TimeMaxima::PeaksThenKs => Vec::new(),
        TimeMaxima::Ks { rho } => gears
            .iter()
            .map(|gear| {
                let m = gear.margin.max(1e-3 * gear.span());
                JointKs {
                    overshoot: rho / limits.max_overshoot.max(1e-3),
                    undershoot: rho / limits.max_undershoot,
                    residual_tip: rho / limits.max_residual_tip_m,
                    theta_max: rho / m,
                    theta_min: rho / m,
                }
            })
            .collect(),
    };
    let opts = RunOptions {
        ks: (!ks.is_empty()).then_some(ks.as_slice()),
        replay: replay.map(|r| &r.plan),
        probes: replay.map(|r| r.probes.as_slice()),
        record_steps: replay.is_none(),
        history: record == Record::Histories,
        step_states: false,
        without_motion: record == Record::Scoring && !weights.keys().any(|m| m.needs_motion()),
    };
    let outcome = study
        .run(plant, g, opts, settings)
        .map_err(|e| EvalError(e.to_string()))?;
    let names = constraint_names(gears.len());
    // (value, limit, sense, scale, windowed values) per constraint, in the
    // order of `names`; exact constraints have no windows.
    type Row<'w> = (f64, f64, Sense, f64, Option<&'w [f64]>);
    let mut rows: Vec<Row<'_>> = Vec::new();
    for gear in &gears {
        let ch = gear.design_checks(201);
        let lim = &gear.limits;
        let rf = lim.min_radius_fraction.max(1e-3);
        let (mx, mn) = (Sense::Max, Sense::Min);
        rows.push((
            ch.convexity_driving,
            lim.min_convexity_margin,
            mn,
            1.0,
            None,
        ));
        rows.push((ch.convexity_driven, lim.min_convexity_margin, mn, 1.0, None));
        rows.push((ch.cam_extent, lim.band_limit, mx, lim.band_limit, None));
        rows.push((ch.min_radius_driving, lim.min_radius_fraction, mn, rf, None));
        rows.push((ch.min_radius_driven, lim.min_radius_fraction, mn, rf, None));
    }
    for (gear, j) in gears.iter().zip(&outcome.metrics.joints) {
        let (lo, hi) = gear.joint_range();
        let m = gear.margin.max(1e-3 * gear.span());
        let w = &j.windows;
        let (u, o, r) = (
            limits.max_undershoot,
            limits.max_overshoot,
            limits.max_residual_tip_m,
        );
        rows.push((j.undershoot, u, Sense::Max, u, Some(&w.undershoot)));
        rows.push((j.overshoot, o, Sense::Max, o.max(1e-3), Some(&w.overshoot)));
        rows.push((j.residual_tip, r, Sense::Max, r, Some(&w.residual_tip)));
        rows.push((j.theta_max, hi, Sense::Max, m, Some(&w.theta_max)));
        rows.push((j.theta_min, lo, Sense::Min, m, Some(&w.theta_min)));
    }
    let sigma = limits.min_stability_margin_per_s;
    rows.push((eig, -sigma, Sense::Max, sigma.max(1e-2), None));
    let scaled = |sense: Sense, value: f64, limit: f64, scale: f64| match sense {
        Sense::Max => (value - limit) / scale,
        Sense::Min => (limit - value) / scale,
    };
    // A window no sample fell in (−∞) or far inside its limit is a row
    // that cannot bind: floor it, so g stays finite.
    const FLOOR: f64 = -1e3;
    let opt_rows: Vec<Vec<f64>> = rows
        .iter()
        .map(|&(value, limit, sense, scale, win)| match win {
            None => vec![scaled(sense, value, limit, scale)],
            Some(w) => w
                .iter()
                .map(|v| {
                    let g = scaled(sense, *v, limit, scale);
                    if g.is_nan() {
                        g
                    } else {
                        g.max(FLOOR)
                    }
                })
                .collect(),
        })
        .collect();
    let constraints = names
        .into_iter()
        .zip(rows)
        .map(|(name, (value, limit, kind, scale, _))| {
            let g = scaled(kind, value, limit, scale);
            ConstraintValue {
                name,
                value,
                limit,
                kind,
                g,
                scale,
                satisfied: g <= 0.0,
                active: g.abs() <= ACTIVE_WITHIN,
            }
        })
        .collect();
    let objective = weighted_objective(weights, &outcome.metrics) / f_ref;
    Ok(PointEvaluation {
        outcome,
        constraints,
        rows: opt_rows,
        objective,
        max_real_eig: eig,
        scenarios: Vec::new(),
        spread: None,
    })
}

/// Simulation-based constraints are held this far (scaled units, i.e.
/// 0.02 % of their limits) inside their limits while optimising: the
/// scoring slews (rtol 1e-7) differ from the tight verification slews by up
/// to ~5e-4 in these units (3.8e-4 measured on the 1.5 m beam's
/// residual_tip); where the verification finds more, the refinement adds
/// the excess. A larger default costs objective (0.2 % cost the 1.5 m beam
/// 0.3 % of tip_ise) and, measured, did not make the runs converge more
/// often.
pub const SIMULATION_BACKOFF: f64 = 2e-4;

/// Exact (non-simulated) constraints are held this far inside, above the
/// optimiser's feasibility tolerance (1e-6), so a design at an active gear
/// or stability limit still satisfies it strictly.
pub const EXACT_BACKOFF: f64 = 2e-6;

/// The optimiser's g: every row of a constraint backed off by
/// [`EXACT_BACKOFF`] or, for the simulated ones, [`SIMULATION_BACKOFF`],
/// plus the constraint's extra back-off.
fn optimiser_g(pe: &PointEvaluation, extra: &[f64]) -> Vec<f64> {
    pe.constraints
        .iter()
        .zip(&pe.rows)
        .zip(extra)
        .flat_map(|((c, rows), e)| {
            let backoff = e + if c.name.kind.is_simulated() {
                SIMULATION_BACKOFF
            } else {
                EXACT_BACKOFF
            };
            rows.iter().map(move |g| g + backoff)
        })
        .collect()
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

impl NlpProblem for SlewDesign<'_> {
    fn num_vars(&self) -> usize {
        self.n_gear() + self.gain_scale.len()
    }
    fn num_ineq(&self) -> usize {
        self.row_counts.iter().sum()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let mut lo = Vec::new();
        let mut hi = Vec::new();
        for _ in 0..self.joints() {
            let gear_bounds = match self.gears {
                GearVariables::Hyperbolic => self.c_bounds.to_vec(),
                GearVariables::Ratio => vec![self.n0_bounds],
                GearVariables::Fixed => vec![],
            };
            for (l, h) in gear_bounds {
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
    /// The objective is normalised by case 1's already.
    fn objective_scale(&self) -> Option<f64> {
        Some(1.0)
    }
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, EvalError> {
        let (plant, g) = self.point(x);
        let pe = self.evaluate_design(&plant, &g, None)?;
        if let Ok(mut c) = self.cache.lock() {
            if c.len() >= CACHED_POINTS {
                c.remove(0);
            }
            c.push((bits(x), frozen(&pe)));
        }
        Ok(Evaluation {
            f: pe.objective,
            g: optimiser_g(&pe, &self.extra_backoff),
            h: vec![],
        })
    }
    fn derivative_context(&self, x: &[f64]) -> Option<DerivativeContext> {
        let cached = self.cache.lock().ok().and_then(|c| {
            let key = bits(x);
            c.iter()
                .rev()
                .find(|(b, _)| *b == key)
                .map(|(_, f)| f.clone())
        });
        let fz = match cached {
            Some(f) => f,
            None => {
                let (plant, g) = self.point(x);
                frozen(&self.evaluate_design(&plant, &g, None).ok()?)
            }
        };
        Some(Box::new(fz))
    }
    fn evaluate_near(&self, ctx: &DerivativeContext, x: &[f64]) -> Result<Evaluation, EvalError> {
        let fz = ctx.downcast_ref::<Frozen>();
        let (plant, g) = self.point(x);
        let pe = self.evaluate_design(&plant, &g, fz)?;
        Ok(Evaluation {
            f: pe.objective,
            g: optimiser_g(&pe, &self.extra_backoff),
            h: vec![],
        })
    }
}

/// The frozen discretisation of an evaluated point.
fn frozen(pe: &PointEvaluation) -> Frozen {
    Frozen {
        plan: pe.outcome.plan.clone(),
        probes: pe
            .outcome
            .metrics
            .joints
            .iter()
            .map(|j| j.windows.probes.clone())
            .collect(),
        scenarios: pe.scenarios.iter().map(frozen).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn evaluation(objective: f64, gs: &[f64], rows: &[&[f64]]) -> PointEvaluation {
        PointEvaluation {
            outcome: Outcome {
                metrics: Metrics {
                    joints: Vec::new(),
                    quadratic_index: 0.0,
                    steps: 0,
                    rejected_steps: 0,
                    evaluations: 0,
                    samples: 0,
                },
                plan: StepPlan::default(),
                histories: Vec::new(),
            },
            constraints: gs
                .iter()
                .enumerate()
                .map(|(k, &g)| ConstraintValue {
                    name: constraint_names(1)[k % 11],
                    value: g,
                    limit: 0.0,
                    kind: Sense::Max,
                    g,
                    scale: 1.0,
                    satisfied: g <= 0.0,
                    active: false,
                })
                .collect(),
            rows: rows.iter().map(|r| r.to_vec()).collect(),
            objective,
            max_real_eig: -objective,
            scenarios: Vec::new(),
            spread: None,
        }
    }

    /// Mean + κ·(population) std of the objective; each constraint at its
    /// worst scenario (the nominal on a tie); every scenario's rows, the
    /// nominal's first; the largest eigenvalue real part.
    #[test]
    fn scenarios_combine_to_mean_plus_kappa_std_and_worst_constraints() {
        let nominal = evaluation(1.0, &[-0.5, 0.1], &[&[-0.5], &[0.1, 0.0]]);
        let s1 = evaluation(2.0, &[-0.2, 0.1], &[&[-0.2], &[0.1, -1.0]]);
        let s2 = evaluation(3.0, &[-0.9, -0.3], &[&[-0.9], &[-0.3, -0.4]]);
        let c = combine_scenarios(nominal, vec![s1, s2], 2.0);
        let std = (2.0f64 / 3.0).sqrt();
        assert!((c.objective - (2.0 + 2.0 * std)).abs() < 1e-15);
        assert_eq!(c.spread, Some((2.0, std)));
        assert_eq!(c.constraints[0].g, -0.2);
        assert_eq!(c.constraints[1].g, 0.1);
        assert_eq!(c.rows[0], [-0.5, -0.2, -0.9]);
        assert_eq!(c.rows[1], [0.1, 0.0, 0.1, -1.0, -0.3, -0.4]);
        assert_eq!(c.max_real_eig, -1.0);
        assert_eq!(c.scenarios.len(), 2);
    }
}
