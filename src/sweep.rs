//! Sweeps (MODEL.md §9): a grid over one or two fields of a problem file,
//! the problem of every grid point, which points a shard owns, the record a
//! point's design run leaves, and the merge of shards into one table.
//!
//! A point's problem is the base problem with its fields set; its design
//! run starts from the base problem's optimum ([`WarmStart`]) and falls
//! back to the problem's own start, so what a point finds does not depend
//! on which other points ran, or where. Running the points is the command
//! line's business (`sweep_cmd`); this module does no design runs.

use crate::design::problem::GearVariables;
use crate::design::run::{fnv1a, json, problem_hash, DesignResult, WarmStart};
use crate::design::{ConstraintName, ConstraintValue};
use crate::opt::Status;
use crate::problem::{self, FieldError, LawSpec, ProblemSpec};
use crate::sim::JointMetrics;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// Format tag of a shard's manifest (`shard.json`).
pub const SHARD_FORMAT: &str = "slewgear-sweep-shard-1";
/// Format tag of a point's record (`points/pNNNN/point.json`).
pub const POINT_FORMAT: &str = "slewgear-sweep-point-1";
/// Format tag of the merged sweep (`sweep.json`).
pub const SWEEP_FORMAT: &str = "slewgear-sweep-1";
/// Points per axis at most, and in a grid: a sweep is a study, not a
/// search; 10 000 design runs is already days of a cluster.
pub const MAX_AXIS_POINTS: usize = 1000;
pub const MAX_POINTS: usize = 10_000;

/// One varied field: `path=lo:hi:n`, `n` values evenly spaced from `lo` to
/// `hi` (both included). An angle field is named with its unit,
/// `slew.joints[0].target.deg` or `….rad`; the values are in that unit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    pub path: String,
    pub lo: f64,
    pub hi: f64,
    pub n: usize,
}

impl FromStr for Axis {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (path, range) = s
            .split_once('=')
            .ok_or_else(|| format!("`{s}`: write FIELD=LO:HI:N"))?;
        let parts: Vec<&str> = range.split(':').collect();
        let [lo, hi, n] = parts[..] else {
            return Err(format!("`{s}`: the range must be LO:HI:N"));
        };
        let num = |t: &str, what: &str| {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("`{s}`: {what} `{t}` is not a finite number"))
        };
        let (lo, hi) = (num(lo, "LO")?, num(hi, "HI")?);
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("`{s}`: N `{n}` is not a whole number"))?;
        if n == 0 || n > MAX_AXIS_POINTS {
            return Err(format!("`{s}`: N must be 1 to {MAX_AXIS_POINTS}"));
        }
        if n > 1 && lo == hi {
            return Err(format!("`{s}`: LO = HI with N > 1 repeats one point"));
        }
        if n == 1 && lo != hi {
            return Err(format!("`{s}`: one point needs LO = HI"));
        }
        let path = path.trim().to_string();
        if problem::pointer(&path).is_none() {
            return Err(format!(
                "`{path}` is not a field path (write it as in error messages: a.b[0].c)"
            ));
        }
        Ok(Axis { path, lo, hi, n })
    }
}

impl Axis {
    /// The k-th value; the last is `hi` exactly.
    pub fn value(&self, k: usize) -> f64 {
        if self.n == 1 || k == 0 {
            self.lo
        } else if k + 1 == self.n {
            self.hi
        } else {
            self.lo + (self.hi - self.lo) * k as f64 / (self.n - 1) as f64
        }
    }
}

/// The grid of a sweep: one or two axes, points numbered with the last
/// axis fastest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    pub axes: Vec<Axis>,
}

impl Grid {
    pub fn new(axes: Vec<Axis>) -> Result<Self, String> {
        let g = Grid { axes };
        g.check()?;
        Ok(g)
    }

    /// The limits [`Axis`] parsing and [`Grid::new`] hold, checked again
    /// for a grid read from a file (a shard manifest).
    pub fn check(&self) -> Result<(), String> {
        let axes = &self.axes;
        if axes.is_empty() || axes.len() > 2 {
            return Err("give one or two --vary fields".into());
        }
        if axes.len() == 2 && axes[0].path == axes[1].path {
            return Err(format!("`{}` is varied twice", axes[0].path));
        }
        let mut total: usize = 1;
        for a in axes {
            if a.n == 0 || a.n > MAX_AXIS_POINTS {
                return Err(format!("`{}`: N must be 1 to {MAX_AXIS_POINTS}", a.path));
            }
            if !(a.lo.is_finite() && a.hi.is_finite()) || (a.n == 1) != (a.lo == a.hi) {
                return Err(format!(
                    "`{}`: LO and HI must be finite, equal exactly when N = 1",
                    a.path
                ));
            }
            total = total.saturating_mul(a.n);
        }
        if total > MAX_POINTS {
            return Err(format!("{total} points: a sweep has at most {MAX_POINTS}"));
        }
        Ok(())
    }
    pub fn len(&self) -> usize {
        self.axes.iter().map(|a| a.n).product()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The axis values of point `i`.
    pub fn values(&self, i: usize) -> Vec<f64> {
        let mut rest = i;
        let mut ks = vec![0; self.axes.len()];
        for (a, k) in self.axes.iter().zip(ks.iter_mut()).rev() {
            *k = rest % a.n;
            rest /= a.n;
        }
        self.axes.iter().zip(ks).map(|(a, k)| a.value(k)).collect()
    }
}

/// The largest whole number an axis value holds exactly (2⁵³).
const WHOLE_MAX: f64 = 9_007_199_254_740_992.0;

/// Shard K of N (1-based): the points i with i mod N = K − 1, so that
/// every shard gets points from the whole range (costs grow along an axis).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub k: usize,
    pub n: usize,
}

impl Shard {
    pub const WHOLE: Shard = Shard { k: 1, n: 1 };
    pub fn owns(self, i: usize) -> bool {
        i % self.n == self.k - 1
    }
}

impl FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| format!("`{s}`: write K/N, e.g. 2/4"))?;
        let (k, n): (usize, usize) = match (k.trim().parse(), n.trim().parse()) {
            (Ok(k), Ok(n)) => (k, n),
            _ => return Err(format!("`{s}`: K and N must be whole numbers")),
        };
        if n == 0 || k == 0 || k > n || n > MAX_POINTS {
            return Err(format!("`{s}`: need 1 ≤ K ≤ N ≤ {MAX_POINTS}"));
        }
        Ok(Shard { k, n })
    }
}

/// How a field of the problem's canonical JSON is set.
enum Slot {
    /// A number; `integer` when the schema holds a whole number there.
    Number { pointer: String, integer: bool },
    /// An angle `{"rad": x}` set as `{unit: value}`.
    Angle { pointer: String, unit: &'static str },
}

fn slot(base: &serde_json::Value, path: &str) -> Result<Slot, String> {
    let pointer = problem::pointer(path).ok_or_else(|| "not a field path".to_string())?;
    if let Some(v) = base.pointer(&pointer) {
        return match v {
            serde_json::Value::Number(n) => Ok(Slot::Number {
                pointer,
                integer: !n.is_f64(),
            }),
            serde_json::Value::Object(m) if m.contains_key("rad") => Err(
                "is an angle: name its unit, `….deg` or `….rad` (the values are then in it)".into(),
            ),
            _ => Err("names no number of this problem".into()),
        };
    }
    for unit in ["deg", "rad"] {
        if let Some(parent) = pointer.strip_suffix(&format!("/{unit}")) {
            if base
                .pointer(parent)
                .and_then(|p| p.as_object())
                .is_some_and(|m| m.len() == 1 && m.get("rad").is_some_and(|r| r.is_f64()))
            {
                return Ok(Slot::Angle {
                    pointer: parent.to_string(),
                    unit,
                });
            }
        }
    }
    Err("names no number of this problem file (an optional section it lacks must be written in the problem first)".into())
}

/// The problems of a sweep: the base problem's canonical JSON with the
/// grid's fields set, validated like a problem file.
pub struct Points {
    base: serde_json::Value,
    slots: Vec<Slot>,
    pub grid: Grid,
    pub base_hash: String,
    pub sweep_hash: String,
}

impl Points {
    /// Checks the grid against the base problem: every axis names a number
    /// (or an angle with its unit) of it, whole-number fields get whole
    /// values, and every point's problem is valid. Errors carry the
    /// option's path (`--vary[k]`) or the point and the field.
    pub fn new(base: &ProblemSpec, grid: Grid) -> Result<Self, Vec<FieldError>> {
        if base.design.is_none() {
            return Err(vec![FieldError {
                path: "design".into(),
                reason:
                    "a sweep runs a design at every point: the problem needs a `design` section"
                        .into(),
            }]);
        }
        let value = serde_json::to_value(base).unwrap_or_default();
        let mut errors = Vec::new();
        let mut slots = Vec::new();
        for (k, a) in grid.axes.iter().enumerate() {
            match slot(&value, &a.path) {
                Ok(s) => {
                    if let Slot::Number { integer: true, .. } = s {
                        if (0..a.n).any(|j| a.value(j).fract() != 0.0) {
                            errors.push(FieldError {
                                path: format!("--vary[{k}]"),
                                reason: format!(
                                    "`{}` is a whole number: choose LO, HI and N so every value is whole",
                                    a.path
                                ),
                            });
                        } else if (0..a.n).any(|j| a.value(j).abs() > WHOLE_MAX) {
                            errors.push(FieldError {
                                path: format!("--vary[{k}]"),
                                reason: format!(
                                    "`{}` is a whole number: every value must be at most 2^53 \
                                     (9.0e15) in size, the largest a sweep's numbers hold exactly",
                                    a.path
                                ),
                            });
                        }
                    }
                    slots.push(s);
                }
                Err(reason) => errors.push(FieldError {
                    path: format!("--vary[{k}]"),
                    reason: format!("`{}` {reason}", a.path),
                }),
            }
        }
        // `….deg` and `….rad` of one angle are one field (`….rad` names the
        // canonical file's number itself, `….deg` the angle holding it).
        let pointers: Vec<&str> = slots
            .iter()
            .map(|s| match s {
                Slot::Number { pointer, .. } => pointer.strip_suffix("/rad").unwrap_or(pointer),
                Slot::Angle { pointer, .. } => pointer.as_str(),
            })
            .collect();
        if pointers.len() == 2 && pointers[0] == pointers[1] {
            errors.push(FieldError {
                path: "--vary[1]".into(),
                reason: "names the same field as --vary[0]".into(),
            });
        }
        if !errors.is_empty() {
            return Err(errors);
        }
        let base_hash = problem_hash(base);
        let key = serde_json::to_string(&(&base_hash, &grid)).unwrap_or_default();
        let points = Points {
            base: value,
            slots,
            sweep_hash: format!("{:016x}", fnv1a(key.as_bytes())),
            base_hash,
            grid,
        };
        for i in 0..points.grid.len() {
            // Valid as a file. A valid point whose plant no design can be
            // made for (no usable drive, no LQR) is a failed point, not bad
            // input: a design chart over a plant parameter is there to find
            // where designs stop.
            if let Err(es) = points.problem(i) {
                let at = points.describe(i);
                errors.extend(es.into_iter().map(|e| FieldError {
                    path: e.path,
                    reason: format!("at point {i} ({at}): {}", e.reason),
                }));
                if errors.len() >= 20 {
                    break;
                }
            }
        }
        if errors.is_empty() {
            Ok(points)
        } else {
            Err(errors)
        }
    }

    /// Point `i` as `path = value, …`.
    pub fn describe(&self, i: usize) -> String {
        self.grid
            .axes
            .iter()
            .zip(self.grid.values(i))
            .map(|(a, v)| format!("{} = {v}", a.path))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The problem of point `i`.
    pub fn problem(&self, i: usize) -> Result<ProblemSpec, Vec<FieldError>> {
        let mut v = self.base.clone();
        for (s, x) in self.slots.iter().zip(self.grid.values(i)) {
            let (pointer, new) = match s {
                Slot::Number { pointer, integer } => (
                    pointer,
                    // A whole number an f64 holds exactly (|x| ≤ 2⁵³) is
                    // written as an integer; any other value is left as it
                    // is, for the schema to refuse with the field's path
                    // (a cast would have clamped 1e19 to i64::MAX and cut
                    // 2.5 to 2).
                    if *integer && x.fract() == 0.0 && x.abs() <= WHOLE_MAX {
                        serde_json::json!(x as i64)
                    } else {
                        serde_json::json!(x)
                    },
                ),
                Slot::Angle { pointer, unit } => (pointer, serde_json::json!({ *unit: x })),
            };
            if let Some(slot) = v.pointer_mut(pointer) {
                *slot = new;
            }
        }
        problem::parse(&serde_json::to_string(&v).unwrap_or_default())
    }

    /// Every point's problem hash, in point order.
    pub fn hashes(&self) -> Vec<String> {
        (0..self.grid.len())
            .map(|i| {
                self.problem(i)
                    .map(|p| problem_hash(&p))
                    .unwrap_or_default()
            })
            .collect()
    }
}

/// The warm start of a sweep's points: the optima of cases 3 and 4 in a
/// design run's `result.json` of the base problem (checked by its hash).
pub fn warm_start_from(path: &Path, base_hash: &str) -> Result<WarmStart, FieldError> {
    let bad = |field: &str, reason: String| FieldError {
        path: field.into(),
        reason: format!("{}: {reason}", path.display()),
    };
    let text =
        crate::fsutil::read_input_text(path).map_err(|e| bad("", format!("cannot read: {e}")))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad("", format!("not JSON: {e}")))?;
    if v.get("format").and_then(|f| f.as_str()) != Some(problem::RESULT_FORMAT) {
        return Err(bad(
            "format",
            format!("not a design run's result (`{}`)", problem::RESULT_FORMAT),
        ));
    }
    if v.get("problem_hash").and_then(|h| h.as_str()) != Some(base_hash) {
        return Err(bad(
            "problem_hash",
            "the result of another problem than the sweep's base".into(),
        ));
    }
    let x = |i: usize| -> Result<Option<Vec<f64>>, FieldError> {
        let field = format!("cases[{i}].optimiser.x");
        match v.pointer(&format!("/cases/{i}/optimiser/x")) {
            None => Err(bad(&field, "missing".into())),
            Some(x) => serde_json::from_value::<Vec<f64>>(x.clone())
                .map(Some)
                .map_err(|e| bad(&field, e.to_string())),
        }
    };
    Ok(WarmStart {
        case3: x(2)?,
        case4: x(3)?,
    })
}

/// A warm start given by `--start` fits the base problem: each case's x
/// has the variables of the base's design of that case, all finite (a
/// start of another length was dropped without a word, and the points
/// started from their own problems).
pub fn check_warm_start(path: &Path, base: &ProblemSpec, w: &WarmStart) -> Result<(), FieldError> {
    let bad = |field: &str, reason: String| FieldError {
        path: field.into(),
        reason: format!("{}: {reason}", path.display()),
    };
    let study = crate::study::Study::new(base)
        .map_err(|e| bad("", format!("the base problem makes no study: {e}")))?;
    for (i, gears, x) in [
        (2, GearVariables::Ratio, &w.case3),
        (3, GearVariables::Hyperbolic, &w.case4),
    ] {
        let Some(x) = x else { continue };
        let design = crate::design::SlewDesign::new(&study, gears, 1.0);
        let n = design.as_ref().map_or(0, |d| d.variable_names().len());
        if x.len() != n || !x.iter().all(|v| v.is_finite()) {
            return Err(bad(
                &format!("cases[{i}].optimiser.x"),
                format!(
                    "{} values; case {}'s design of the base problem has {n}, all finite",
                    x.len(),
                    i + 1
                ),
            ));
        }
        // A start outside the base's box is no optimum of it (an edited
        // file): clamped, it would start the points elsewhere unsaid.
        let Some(d) = design else { continue };
        let ((lo, hi), names) = (crate::opt::NlpProblem::bounds(&d), d.variable_names());
        if let Some(j) = (0..n).find(|&j| !(lo[j] <= x[j] && x[j] <= hi[j])) {
            return Err(bad(
                &format!("cases[{i}].optimiser.x[{j}]"),
                format!(
                    "{} = {} is outside the base problem's bounds [{}, {}]",
                    names[j],
                    crate::num::show(x[j]),
                    crate::num::show(lo[j]),
                    crate::num::show(hi[j])
                ),
            ));
        }
    }
    Ok(())
}

/// The warm start of a design run held in memory.
pub fn warm_start_of(r: &DesignResult) -> WarmStart {
    let x = |i: usize| r.cases.get(i)?.optimiser.as_ref().map(|o| o.x.clone());
    WarmStart {
        case3: x(2),
        case4: x(3),
    }
}

/// An optimised case of a point, as the sweep reports it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CaseRecord {
    pub id: u8,
    pub name: String,
    pub status: Status,
    /// Every constraint held in the verification slew.
    pub feasible: bool,
    /// The weighted objective (units of the metrics).
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub objective: f64,
    /// NaN (written as null) for a case that ended without one.
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub kkt_residual: f64,
    pub laws: Vec<LawSpec>,
    pub gains: Vec<Vec<f64>>,
    pub metrics: Vec<JointMetrics>,
    pub constraints: Vec<ConstraintValue>,
    /// Variables at a bound of their box.
    pub at_bounds: Vec<String>,
    pub iterations: usize,
    pub evaluations: usize,
}

impl CaseRecord {
    /// Converged and verified: a design the sweep can give a value for.
    pub fn counts(&self) -> bool {
        self.status.is_converged() && self.feasible
    }
    /// The constraints within 0.1 % of their limit.
    pub fn active(&self) -> Vec<ConstraintName> {
        self.constraints
            .iter()
            .filter(|c| c.active)
            .map(|c| c.name)
            .collect()
    }
}

/// What a point's design run came to.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PointOutcome {
    /// The run finished: cases 3, 4 and 5 as verified, and case 1's
    /// objective (the normalisation).
    Designed {
        all_converged_and_verified: bool,
        problems: Vec<String>,
        case1_objective: f64,
        /// The measured outputs the gains multiply, in order.
        outputs: Vec<String>,
        cases: Vec<CaseRecord>,
    },
    /// The run could not be done at this point (say, the plant has no
    /// stabilising LQR there); the reason.
    Failed { reason: String },
}

/// `points/pNNNN/point.json`: one grid point, as its design run left it.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointRecord {
    pub format: String,
    pub sweep_hash: String,
    pub index: usize,
    pub values: Vec<f64>,
    pub problem_hash: String,
    pub outcome: PointOutcome,
    /// [`start_hash`] of the base optimum the point's run started from, so
    /// that `merge` refuses a point copied from a sweep with another
    /// `--start` (records written before this field have none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub started_from: Option<String>,
}

/// The hash of a sweep's warm start (none: every point from its own
/// problem's start), as points and shard manifests carry it.
pub fn start_hash(w: Option<&WarmStart>) -> String {
    format!("{:016x}", fnv1a(json(&w).unwrap_or_default().as_bytes()))
}

impl PointRecord {
    pub fn of_result(points: &Points, i: usize, r: &DesignResult) -> Self {
        let cases = r
            .cases
            .iter()
            .filter_map(|c| {
                let o = c.optimiser.as_ref()?;
                Some(CaseRecord {
                    id: c.id,
                    name: c.name.clone(),
                    status: o.status,
                    feasible: c.feasible,
                    objective: c.objective,
                    kkt_residual: o.kkt_residual,
                    laws: c.laws.clone(),
                    gains: c.gains.clone(),
                    metrics: c.metrics.joints.clone(),
                    constraints: c.constraints.clone(),
                    at_bounds: o.at_bounds.iter().map(|b| b.0.clone()).collect(),
                    iterations: o.iterations,
                    evaluations: o.evaluations,
                })
            })
            .collect();
        PointRecord {
            format: POINT_FORMAT.into(),
            sweep_hash: points.sweep_hash.clone(),
            index: i,
            values: points.grid.values(i),
            problem_hash: r.problem_hash.clone(),
            started_from: None,
            outcome: PointOutcome::Designed {
                all_converged_and_verified: r.verdict.all_converged_and_verified,
                problems: r.verdict.problems.clone(),
                case1_objective: r.cases.first().map_or(f64::NAN, |c| c.objective),
                outputs: r.outputs.clone(),
                cases,
            },
        }
    }

    pub fn failed(points: &Points, i: usize, problem_hash: String, reason: String) -> Self {
        PointRecord {
            format: POINT_FORMAT.into(),
            sweep_hash: points.sweep_hash.clone(),
            index: i,
            values: points.grid.values(i),
            problem_hash,
            started_from: None,
            outcome: PointOutcome::Failed { reason },
        }
    }

    /// Every optimised case converged and verified.
    pub fn ok(&self) -> bool {
        matches!(
            self.outcome,
            PointOutcome::Designed {
                all_converged_and_verified: true,
                ..
            }
        )
    }

    pub fn case(&self, id: u8) -> Option<&CaseRecord> {
        match &self.outcome {
            PointOutcome::Designed { cases, .. } => cases.iter().find(|c| c.id == id),
            PointOutcome::Failed { .. } => None,
        }
    }
}

/// `shard.json`: what a shard was asked to do. The merge takes the base
/// problem and the grid from here.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardManifest {
    pub format: String,
    pub sweep_hash: String,
    pub base_problem_hash: String,
    pub base_problem: ProblemSpec,
    pub grid: Grid,
    pub shard: Shard,
    /// The base optimum every point started from (none when the base run
    /// could not be done: then every point starts from its own problem).
    pub warm_start: Option<WarmStart>,
}

/// The merged sweep (`sweep.json`): the same bytes however it was sharded
/// (no timings, no shard layout).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SweepResult {
    pub format: String,
    pub problem: String,
    pub base_problem_hash: String,
    pub sweep_hash: String,
    pub grid: Grid,
    pub warm_start: Option<WarmStart>,
    /// Every point converged and verified in every optimised case.
    pub all_converged_and_verified: bool,
    pub points: Vec<PointRecord>,
}

/// Why shards cannot be merged.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    #[error("{file}: {reason}")]
    Bad { file: String, reason: String },
    #[error("{0}")]
    Refused(String),
}

/// A shard folder: its manifest and the point records it holds.
pub struct ShardOutput {
    pub dir: String,
    pub manifest: ShardManifest,
    pub points: Vec<PointRecord>,
    /// The folder each point was read from, in `points`' order.
    pub folders: Vec<PathBuf>,
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, MergeError> {
    let bad = |reason: String| MergeError::Bad {
        file: path.display().to_string(),
        reason,
    };
    let text =
        crate::fsutil::read_input_text(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    crate::problem::read_object(&text).map_err(|e| bad(e.to_string()))
}

/// Reads a shard folder: `shard.json` and every `points/*/point.json`.
pub fn read_shard(dir: &Path) -> Result<ShardOutput, MergeError> {
    let manifest: ShardManifest = read_json(&dir.join("shard.json"))?;
    let bad = |reason: String| MergeError::Bad {
        file: dir.join("shard.json").display().to_string(),
        reason,
    };
    if manifest.format != SHARD_FORMAT {
        return Err(bad(format!(
            "format: `{}` is not `{SHARD_FORMAT}`",
            manifest.format
        )));
    }
    manifest
        .grid
        .check()
        .map_err(|e| bad(format!("grid: {e}")))?;
    let s = manifest.shard;
    if s.n == 0 || s.k == 0 || s.k > s.n || s.n > MAX_POINTS {
        return Err(bad(format!("shard: {}/{} is not 1 ≤ K ≤ N", s.k, s.n)));
    }
    let (mut points, mut folders) = (Vec::new(), Vec::new());
    let pdir = dir.join("points");
    if pdir.is_dir() {
        let mut entries: Vec<_> = std::fs::read_dir(&pdir)
            .map_err(|e| MergeError::Bad {
                file: pdir.display().to_string(),
                reason: e.to_string(),
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            // A point.json that is there but cannot be read (a dangling
            // link) is refused when read, not passed over as missing.
            .filter(|p| p.join("point.json").symlink_metadata().is_ok())
            .collect();
        entries.sort();
        for p in entries {
            let f = p.join("point.json");
            let r: PointRecord = read_json(&f)?;
            if r.format != POINT_FORMAT {
                return Err(MergeError::Bad {
                    file: f.display().to_string(),
                    reason: format!("format: `{}` is not `{POINT_FORMAT}`", r.format),
                });
            }
            points.push(r);
            folders.push(p);
        }
    }
    Ok(ShardOutput {
        dir: dir.display().to_string(),
        manifest,
        points,
        folders,
    })
}

/// Gathers shards into the sweep: all of one sweep (same base problem and
/// grid), every point exactly once, each computed from the problem its
/// values give. Refuses anything else, naming the point and the folders.
pub fn merge(shards: Vec<ShardOutput>) -> Result<SweepResult, MergeError> {
    let first = shards
        .first()
        .ok_or_else(|| MergeError::Refused("no shard folders given".into()))?;
    let m0 = first.manifest.clone();
    for s in &shards[1..] {
        if s.manifest.sweep_hash != m0.sweep_hash {
            return Err(MergeError::Refused(format!(
                "{} is a shard of another sweep than {} (sweep {} against {}: another base problem or grid)",
                s.dir, first.dir, s.manifest.sweep_hash, m0.sweep_hash
            )));
        }
        if s.manifest.warm_start != m0.warm_start {
            return Err(MergeError::Refused(format!(
                "{} and {} started their points from different base optima (another --start?)",
                s.dir, first.dir
            )));
        }
    }
    let grid = m0.grid.clone();
    let points = Points::new(&m0.base_problem, grid.clone()).map_err(|es| {
        MergeError::Refused(format!(
            "{}/shard.json: the grid does not fit its base problem: {}",
            first.dir,
            es.iter()
                .map(|e| e.to_string())
                .collect::<Vec<_>>()
                .join("; ")
        ))
    })?;
    if points.sweep_hash != m0.sweep_hash || points.base_hash != m0.base_problem_hash {
        return Err(MergeError::Refused(format!(
            "{}/shard.json: its hashes do not match its base problem and grid (edited?)",
            first.dir
        )));
    }
    let hashes = points.hashes();
    let mut pending: Vec<(PointRecord, String)> = Vec::new();
    for s in shards {
        for (r, folder) in s.points.into_iter().zip(s.folders) {
            let at = folder.display().to_string();
            if r.sweep_hash != points.sweep_hash {
                return Err(MergeError::Refused(format!(
                    "{at}: a point of another sweep ({})",
                    r.sweep_hash
                )));
            }
            let Some(expected) = hashes.get(r.index) else {
                return Err(MergeError::Refused(format!(
                    "{at}: point {} is outside the grid of {} points",
                    r.index,
                    hashes.len()
                )));
            };
            let sh = s.manifest.shard;
            if !sh.owns(r.index) {
                return Err(MergeError::Refused(format!(
                    "{at}/point.json: point {} is not shard {}/{}'s (its points are i mod {} = {})",
                    r.index,
                    sh.k,
                    sh.n,
                    sh.n,
                    sh.k - 1
                )));
            }
            let named = format!("p{:04}", r.index);
            if folder
                .file_name()
                .is_none_or(|n| n.to_string_lossy() != named)
            {
                return Err(MergeError::Refused(format!(
                    "{at}/point.json: index {} belongs in {}/points/{named} (moved or edited?)",
                    r.index, s.dir
                )));
            }
            if r.started_from
                .as_ref()
                .is_some_and(|h| *h != start_hash(m0.warm_start.as_ref()))
            {
                return Err(MergeError::Refused(format!(
                    "{at}/point.json: started from another base optimum than its shard's (a point of a \
                     sweep with another --start)"
                )));
            }
            if r.values != grid.values(r.index) {
                return Err(MergeError::Refused(format!(
                    "{at}/point.json: values {:?} are not point {}'s ({})",
                    r.values,
                    r.index,
                    points.describe(r.index)
                )));
            }
            if &r.problem_hash != expected {
                return Err(MergeError::Refused(format!(
                    "{at}: computed from another problem (hash {}; point {} of this sweep, {}, is {})",
                    r.problem_hash,
                    r.index,
                    points.describe(r.index),
                    expected
                )));
            }
            pending.push((r, at));
        }
    }
    // Each record's own checks make its verification slews again: the
    // points in parallel, after every record's identity was checked above,
    // and the first refusal of those in the shards' order.
    let checked: Vec<Result<(), String>> = pending
        .par_iter()
        .map(|(r, _)| check_record(&points, r))
        .collect();
    let mut slot: BTreeMap<usize, (PointRecord, String)> = BTreeMap::new();
    for ((r, at), checked) in pending.into_iter().zip(checked) {
        checked.map_err(|e| MergeError::Refused(format!("{at}/point.json: {e}")))?;
        if let Some((_, other)) = slot.get(&r.index) {
            return Err(MergeError::Refused(format!(
                "point {} ({}) is in two places: {other} and {at}",
                r.index,
                points.describe(r.index)
            )));
        }
        slot.insert(r.index, (r, at));
    }
    let missing: Vec<usize> = (0..grid.len()).filter(|i| !slot.contains_key(i)).collect();
    if !missing.is_empty() {
        let list: Vec<String> = missing
            .iter()
            .take(10)
            .map(|&i| format!("{i} ({})", points.describe(i)))
            .collect();
        return Err(MergeError::Refused(format!(
            "{} of {} points missing: {}{} — run the shards that own them (or resume them) first",
            missing.len(),
            grid.len(),
            list.join(", "),
            if missing.len() > 10 { ", …" } else { "" }
        )));
    }
    let records: Vec<PointRecord> = slot.into_values().map(|(r, _)| r).collect();
    Ok(SweepResult {
        format: SWEEP_FORMAT.into(),
        problem: m0.base_problem.name.clone(),
        base_problem_hash: m0.base_problem_hash,
        sweep_hash: m0.sweep_hash,
        grid,
        warm_start: m0.warm_start,
        all_converged_and_verified: records.iter().all(PointRecord::ok),
        points: records,
    })
}

/// What a point's record claims, checked against its own problem: its
/// cases are the optimised ones, each a design of the point's problem
/// (laws within its rules, G of its shape), with a weighted objective
/// (finite, ≥ 0), the structure's outputs and constraints, a feasibility
/// that follows from its constraints and a verdict that follows from the
/// cases; then each case's verification slew made again ([`reproduce`]).
fn check_record(points: &Points, r: &PointRecord) -> Result<(), String> {
    let PointOutcome::Designed {
        all_converged_and_verified,
        case1_objective,
        outputs,
        cases,
        ..
    } = &r.outcome
    else {
        return Ok(());
    };
    let mut problem = points
        .problem(r.index)
        .map_err(|_| "its point's problem is not valid".to_string())?;
    // The designs are of the nominal plant; its uncertainty's range ends
    // (a study each) are not needed here.
    problem.uncertainty.clear();
    let study = crate::study::Study::new(&problem)
        .map_err(|e| format!("a designed point whose problem makes no study: {e}"))?;
    let (lo, hi) = crate::design::run::OBJECTIVE_RANGE;
    if !(lo..=hi).contains(case1_objective) {
        return Err(format!(
            "outcome.designed.case1_objective: {case1_objective:e}, the normalisation, must lie \
             between {lo:e} and {hi:e} (a run refuses any other)"
        ));
    }
    let labels = study.circular().output_labels();
    if *outputs != labels {
        return Err(format!(
            "outcome.designed.outputs: {outputs:?} are not this plant's outputs {labels:?}"
        ));
    }
    let ids: Vec<u8> = cases.iter().map(|c| c.id).collect();
    if ids != [3, 4, 5] && ids != [3, 4, 5, 6] {
        return Err(format!(
            "outcome.designed.cases: the ids are {ids:?}, a design run's optimised cases are [3, 4, 5] (and 6)"
        ));
    }
    let joints = study.circular().joints();
    let names = crate::design::constraint_names(joints);
    let kkt_tolerance = crate::design::DesignOptions::new(Default::default())
        .optimiser
        .kkt_tolerance;
    for (k, c) in cases.iter().enumerate() {
        let at = format!("outcome.designed.cases[{k}]");
        let spec = problem::DesignFileSpec {
            format: None,
            problem: problem.name.clone(),
            laws: c.laws.clone(),
            gains: c.gains.clone(),
            unconverged: Vec::new(),
        };
        study
            .apply_design(&spec)
            .map_err(|e| format!("{at}: not a design of this point's problem: {e}"))?;
        if !(c.objective.is_finite() && c.objective >= 0.0) {
            return Err(format!(
                "{at}.objective: {:e} is no weighted sum of metrics (finite, ≥ 0)",
                c.objective
            ));
        }
        if c.kkt_residual < 0.0 {
            return Err(format!("{at}.kkt_residual: {:e} < 0", c.kkt_residual));
        }
        // `converged` is a claim about the KKT residual; the counts are
        // ones a run reaches; the variables at a bound are the design's.
        if c.status.is_converged() && !(c.kkt_residual <= kkt_tolerance) {
            return Err(format!(
                "{at}.status: `converged`, but kkt_residual {:e} is above the tolerance {:e}",
                c.kkt_residual, kkt_tolerance
            ));
        }
        crate::opt::counts_within(&[("iterations", c.iterations), ("evaluations", c.evaluations)])
            .map_err(|e| format!("{at}.{e}"))?;
        if c.evaluations < c.iterations {
            return Err(format!(
                "{at}.evaluations: {} for {} iterations",
                c.evaluations, c.iterations
            ));
        }
        let variables = crate::design::SlewDesign::new(&study, GearVariables::of_case(c.id), 1.0)
            .map(|d| d.variable_names())
            .unwrap_or_default();
        if let Some(v) = c.at_bounds.iter().find(|v| !variables.contains(v)) {
            return Err(format!(
                "{at}.at_bounds: `{v}` is no variable of a case-{} design",
                c.id
            ));
        }
        if c.metrics.len() != joints {
            return Err(format!(
                "{at}.metrics: {} entries for {joints} joint(s)",
                c.metrics.len()
            ));
        }
        if !c
            .constraints
            .iter()
            .map(|q| q.name)
            .eq(names.iter().copied())
        {
            return Err(format!(
                "{at}.constraints: not the constraints of a {joints}-joint design"
            ));
        }
        // Case 6 (robust) is judged on its scenarios, not these values.
        if c.id != 6 && c.feasible != c.constraints.iter().all(|q| q.satisfied) {
            return Err(format!(
                "{at}.feasible: does not follow from its constraints"
            ));
        }
    }
    if *all_converged_and_verified != cases.iter().all(CaseRecord::counts) {
        return Err(
            "outcome.designed.all_converged_and_verified: does not follow from the cases"
                .to_string(),
        );
    }
    reproduce(&study, cases)
}

/// Each case's verification slew, made again from its laws and gains (case
/// 5 with the ZVD shaper of case 3's closed loop, as the run made it),
/// gives its record's metrics, objective and constraints to the last bit:
/// a record whose numbers were edited is not a run's. Case 6 is judged on
/// its scenarios, which a record does not hold.
fn reproduce(study: &crate::study::Study, cases: &[CaseRecord]) -> Result<(), String> {
    use crate::design::problem::weighted_objective;
    let dp = crate::design::SlewDesign::new(study, GearVariables::Hyperbolic, 1.0)
        .ok_or("the point's problem has no design section")?;
    let verify =
        crate::design::DesignOptions::new(Default::default()).verification_for(study.problem());
    let gains = |c: &CaseRecord| {
        let spec = problem::DesignFileSpec {
            format: None,
            problem: study.problem().name.clone(),
            laws: c.laws.clone(),
            gains: c.gains.clone(),
            unconverged: Vec::new(),
        };
        study
            .apply_design(&spec)
            .map(|(_, g)| g)
            .map_err(|e| e.to_string())
    };
    for (k, c) in cases.iter().enumerate().filter(|(_, c)| c.id != 6) {
        let at = format!("outcome.designed.cases[{k}]");
        let g = gains(c).map_err(|e| format!("{at}: {e}"))?;
        let laws: Vec<crate::gear::Law> = c.laws.iter().map(crate::gear::law_from_spec).collect();
        let base = if c.id == 4 {
            study.noncircular()
        } else {
            study.circular()
        };
        let mut plant = base.with_laws(&laws);
        if c.id == 5 {
            let case3 = cases
                .iter()
                .find(|c| c.id == 3)
                .ok_or(format!("{at}: case 5 without case 3"))?;
            let g3 = gains(case3).map_err(|e| format!("{at}: case 3: {e}"))?;
            let shaper = match study.zvd_shaper(&plant, &g3, None).mode {
                Some(m) => study.zvd_shaper(&plant, &g, Some(&m)),
                None => crate::model::Shaper::step(),
            };
            plant = plant.with_shaper(shaper);
        }
        let pe = dp
            .evaluate_with(
                &plant,
                &g,
                None,
                problem::TimeMaxima::Peaks,
                Some(&verify),
                crate::design::problem::Record::Histories,
            )
            .map_err(|e| format!("{at}: its verification slew fails with this build ({e})"))?;
        let objective = weighted_objective(&dp.weights, &pe.outcome.metrics);
        for (field, same) in [
            (
                "metrics",
                json(&pe.outcome.metrics.joints) == json(&c.metrics),
            ),
            ("objective", json(&objective) == json(&c.objective)),
            ("constraints", json(&pe.constraints) == json(&c.constraints)),
        ] {
            if !same {
                return Err(format!(
                    "{at}.{field}: not what the case's laws and gains give (its verification \
                     slew made again with this build)"
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axes_parse_and_space_evenly() {
        let a: Axis = "slew.required_time_s=4:8:9".parse().unwrap();
        assert_eq!((a.lo, a.hi, a.n), (4.0, 8.0, 9));
        let v: Vec<f64> = (0..9).map(|k| a.value(k)).collect();
        assert_eq!(v, [4.0, 4.5, 5.0, 5.5, 6.0, 6.5, 7.0, 7.5, 8.0]);
        assert!("x=1:2".parse::<Axis>().is_err());
        assert!("x=1:2:0".parse::<Axis>().is_err());
        assert!("x=1:nan:3".parse::<Axis>().is_err());
        assert!("x=1:1:3".parse::<Axis>().is_err());
        assert!("a..b=1:2:3".parse::<Axis>().is_err());
    }

    #[test]
    fn grid_numbers_points_last_axis_fastest() {
        let g = Grid::new(vec![
            "a=0:1:2".parse().unwrap(),
            "b=10:30:3".parse().unwrap(),
        ])
        .unwrap();
        assert_eq!(g.len(), 6);
        assert_eq!(g.values(0), [0.0, 10.0]);
        assert_eq!(g.values(2), [0.0, 30.0]);
        assert_eq!(g.values(4), [1.0, 20.0]);
    }

    #[test]
    fn point_problems_set_numbers_angles_and_whole_numbers() {
        let base = problem::load(Path::new("problems/one_beam.json")).unwrap();
        let grid = Grid::new(vec![
            "slew.joints[0].target.deg=60:120:3".parse().unwrap(),
            "design.multistart=1:2:2".parse().unwrap(),
        ])
        .unwrap();
        let pts = Points::new(&base, grid).unwrap();
        let p = pts.problem(5).unwrap();
        assert_eq!(p.slew.joints[0].target.rad(), 120f64.to_radians());
        assert_eq!(p.design.as_ref().unwrap().multistart, 2);
        // (90°, multistart 1) is the base problem itself; (90°, 2) is not.
        assert_eq!(problem_hash(&pts.problem(2).unwrap()), pts.base_hash);
        assert_ne!(problem_hash(&pts.problem(3).unwrap()), pts.base_hash);
        let same = Points::new(
            &base,
            Grid::new(vec!["slew.joints[0].target.deg=90:90:1".parse().unwrap()]).unwrap(),
        )
        .unwrap();
        assert_eq!(problem_hash(&same.problem(0).unwrap()), same.base_hash);
        // The sweep's identity changes with the grid, not with the shard.
        assert_ne!(same.sweep_hash, pts.sweep_hash);
    }

    #[test]
    fn shards_partition_the_points() {
        let shards: Vec<Shard> = (1..=3).map(|k| format!("{k}/3").parse().unwrap()).collect();
        for i in 0..20 {
            assert_eq!(shards.iter().filter(|s| s.owns(i)).count(), 1);
        }
        assert!("0/3".parse::<Shard>().is_err());
        assert!("4/3".parse::<Shard>().is_err());
        assert!("1-3".parse::<Shard>().is_err());
    }
}
