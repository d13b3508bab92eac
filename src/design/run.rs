//! The design run: cases 3, 4 and 5 optimised (checkpointed per iteration,
//! resumable), cases 1 and 2 simulated, all five verified at tight
//! tolerance, and the result written atomically.

use super::problem::{
    weighted_objective, ConstraintName, ConstraintValue, GearVariables, PointEvaluation, Record,
    SlewDesign,
};
use crate::fsutil::write_atomic;
use crate::gear::{GearReport, Law};
use crate::opt::multistart::{best_index, halton, rank, PRIMES};
use crate::opt::{
    Continuation, IterRecord, NlpProblem, OptResult, Sqp, SqpSettings, SqpState, Status,
};
use crate::problem::{Angle, DesignFileSpec, IntegratorSpec, LawSpec, ProblemSpec, TimeMaxima};
use crate::sim::integrator::IntegrateError;
use crate::sim::slew::HistoryRow;
use crate::sim::{RunOptions, SimError, SimSettings};
use crate::study::{matrix_to_rows, Metrics, Plant, Study, StudyError};
use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Options of a design run.
#[derive(Clone, Debug)]
pub struct DesignOptions {
    pub out_dir: PathBuf,
    /// Continue from `checkpoint.json` in `out_dir` if it matches the problem.
    pub resume: bool,
    /// Interrupt after this many optimiser iterations in total (for tests
    /// of resumption: behaves as a kill between two iterations). With
    /// optimisations side by side, each stops after its current iteration
    /// and none begins after the total is reached.
    pub stop_after: Option<usize>,
    /// Interrupt once this is raised (the command line raises it on
    /// SIGINT/SIGTERM): each optimisation under way stops after its current
    /// iteration, the checkpoint written first, and none begins.
    pub interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    pub optimiser: SqpSettings,
    /// Integrator settings of the verification runs.
    pub verify: SimSettings,
    /// Starting points of cases 3 and 4 from another run (a sweep's base
    /// optimum), tried first; see [`WarmStart`].
    pub warm_start: Option<WarmStart>,
}

/// Optimal points of another run of a problem of the same shape (a sweep's
/// base problem), in the variables of case 3 (n0 per pair, gains) and
/// case 4 (c1, c2 per pair, gains). A case starts from its point, clamped
/// to this problem's bounds; if it does not converge and verify from there,
/// it runs again from the problem's own start (and its multistart) and
/// the better result is kept. A point of the wrong length is not used.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WarmStart {
    pub case3: Option<Vec<f64>>,
    pub case4: Option<Vec<f64>>,
}

impl DesignOptions {
    /// The verification settings for `problem`: [`DesignOptions::verify`]
    /// with the problem's `simulation.max_steps` where that is larger (a
    /// plant whose fastest mode needs more steps than the default allows
    /// is verified as far as its file says it may be simulated).
    pub fn verification_for(&self, problem: &ProblemSpec) -> SimSettings {
        SimSettings {
            max_steps: self.verify.max_steps.max(problem.simulation.max_steps),
            ..self.verify.clone()
        }
    }

    pub fn new(out_dir: PathBuf) -> Self {
        DesignOptions {
            out_dir,
            resume: false,
            stop_after: None,
            interrupt: None,
            // Objective and constraints are scaled to O(1); a slew's maxima
            // carry ~1e-6 of integration error between step sequences, so
            // feasibility is judged at that level. A unit of scaled
            // violation (a constraint exceeded by its own limit) costs at
            // least as much as case 1's whole objective in the merit.
            optimiser: SqpSettings {
                max_iterations: 500,
                kkt_tolerance: 1e-5,
                feasibility_tolerance: 1e-6,
                initial_trust: 1.0,
                min_penalty: 1.0,
                // The scoring slews' step sequence is frozen within 0.5 of
                // where it was made (relative, per variable), so the last
                // iterations see one smooth function: a fresh sequence
                // moves the maxima by ~1e-4 of their limits, more than the
                // KKT tolerance.
                context_refresh: 0.5,
                // A converged point's own discretisation is accepted unless
                // it moves f or a constraint by 5 % (a peak the frozen
                // candidates missed); integration differences (~1e-4) are
                // the verification's business.
                context_agreement: 0.05,
                ..SqpSettings::default()
            },
            // DOP853 at rtol 1e-10 with 8 dense samples per step: within
            // ~1e-7 of a converged reference on the one beam and ~5e-6 on
            // the two beam (NOTES.md, Speed), at the cost DOPRI5 had
            // at rtol 1e-9.
            verify: SimSettings {
                integrator: crate::sim::integrator::Method::Dop853,
                rtol: 1e-10,
                atol: 1e-12,
                samples_per_step: 8,
                ..SimSettings::default()
            },
            warm_start: None,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum DesignError {
    #[error(transparent)]
    Study(#[from] StudyError),
    #[error("the problem has no design section")]
    NoDesign,
    #[error("interrupted after {iterations} iterations; checkpoint at {checkpoint} (continue with --resume)")]
    Interrupted {
        iterations: usize,
        checkpoint: String,
    },
    #[error("{0}")]
    Failed(String),
    /// Weights whose case-1 value cannot normalise the objective (bad
    /// input: `design.objective`).
    #[error("design.objective: {0}")]
    Objective(String),
    /// A checkpoint that does not fit the problem or the solver (bad input).
    #[error("{0}")]
    BadCheckpoint(String),
    /// A sample of the robust design's scenario set that is no plant a
    /// design can be run on (bad input: `uncertainty`, `design.robust`).
    #[error("{0} (design.robust: narrow `uncertainty` or choose another seed)")]
    Scenario(String),
    /// Case 1's slew cannot be integrated at the accuracy the run needs
    /// (bad input: the plant or `simulation`), found by a pre-flight slew
    /// before any optimisation.
    #[error("{0}")]
    Unsimulable(String),
    #[error("writing results: {0}")]
    Io(#[from] std::io::Error),
    /// A result.json that is not a finished run of this problem by this
    /// build (bad input: the file and the field path).
    #[error("{0}")]
    BadResult(String),
}

/// Which side of its box a variable sits on (`"lower"`, `"upper"` in JSON).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BoundSide {
    Lower,
    Upper,
}

impl std::fmt::Display for BoundSide {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            BoundSide::Lower => "lower",
            BoundSide::Upper => "upper",
        })
    }
}

/// How one of a case's multistart starts ended, before the best start
/// went on (restarts, refinement rounds): what a user needs to judge
/// whether the starts found one optimum or several.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StartEnd {
    pub status: Status,
    /// Normalised objective (1 = case 1).
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub objective: f64,
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub max_violation: f64,
    pub evaluations: usize,
    /// The start the multistart kept (the best by status, then objective,
    /// or violation where none is feasible; see `rank`): the one the others
    /// are measured against.
    pub kept: bool,
}

impl StartEnd {
    /// The kept start's objective (NaN when none is marked kept).
    pub fn kept_objective(ends: &[StartEnd]) -> f64 {
        ends.iter()
            .find(|e| e.kept)
            .map_or(f64::NAN, |e| e.objective)
    }

    /// Whether this start reached `best`, the kept start's objective
    /// (converged, within 0.1 %: the test of `starts_at_best`).
    pub fn reached(&self, best: f64) -> bool {
        self.status.is_converged()
            && (self.objective - best).abs() <= AT_BEST * best.abs().max(1e-12)
    }

    /// Its objective against `best`: "the best", or the relative
    /// difference ("+1.23 %"; below 0.01 % in two significant digits).
    pub fn against(&self, best: f64) -> String {
        if !(best.is_finite() && self.objective.is_finite()) {
            return "—".to_string();
        }
        if self.kept {
            return "kept".to_string();
        }
        let r = 100.0 * (self.objective - best) / best.abs().max(1e-300);
        if r.abs() < 1e-2 {
            format!("{r:+.1e} %")
        } else {
            format!("{r:+.2} %")
        }
    }

    fn of(r: &OptResult, kept: bool) -> Self {
        StartEnd {
            status: r.status,
            objective: r.f,
            max_violation: r.max_violation,
            evaluations: r.evaluations,
            kept,
        }
    }
}

/// How close (relative) a start's objective must come to the best to have
/// reached it.
const AT_BEST: f64 = 1e-3;

/// How a case's starts ended: how many reached the best objective, and
/// each one's end (empty for a single start).
#[derive(Clone, Debug, Default, PartialEq)]
struct Agreement {
    at_best: usize,
    ends: Vec<StartEnd>,
}

/// The optimiser's account of a case.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptSummary {
    pub status: Status,
    /// Normalised objective (1 = case 1).
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub objective: f64,
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub kkt_residual: f64,
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub max_violation: f64,
    pub iterations: usize,
    pub phase1_iterations: usize,
    pub evaluations: usize,
    pub starts: usize,
    /// Starts that reached the best objective (converged, within 0.1 %).
    pub starts_at_best: usize,
    /// With several starts: how each ended, in start order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub start_ends: Vec<StartEnd>,
    /// Verification-driven refinement rounds (0: the first optimum verified).
    pub refinements: usize,
    /// The extra back-off each constraint got from those rounds (scaled).
    pub extra_backoff: Vec<f64>,
    /// The smooth form of the time maxima this result was found in.
    pub time_maxima: TimeMaxima,
    /// The variables at a bound of their box (name, value, side).
    pub at_bounds: Vec<(String, f64, BoundSide)>,
    pub x: Vec<f64>,
    /// Per constraint (in `constraints` order), the sum of its rows'
    /// multipliers (scaled units: objective/case 1 per unit of g).
    pub constraint_multipliers: Vec<f64>,
    pub lambda_g: Vec<f64>,
    pub bound_multipliers: Vec<f64>,
    /// The whole path to the result: the first run's iterations, then each
    /// restart's and refinement round's that the result went on from,
    /// numbered on.
    pub history: Vec<IterRecord>,
    /// Where in `history` a restart or refinement round began.
    #[serde(default)]
    pub continuations: Vec<(usize, Continuation)>,
}

/// The price of a binding limit at an optimum (first-order sensitivity
/// from the multiplier λ of its scaled constraint g = ±(value − limit)/s:
/// relaxing the limit by δ lowers the objective by λ·f₁·δ/s, f₁ being case
/// 1's objective).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Price {
    pub constraint: ConstraintName,
    /// λ of the scaled constraint (summed over its rows).
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub multiplier: f64,
    /// Objective fall per unit of the limit relaxed (objective units per
    /// the constraint's unit).
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub per_unit: f64,
    /// Objective fall in % per 1 % of the limit relaxed.
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub percent_per_percent: f64,
}

/// Case 1's weighted objective at least and at most: it normalises every
/// design's, and designs many orders better or worse must stay normal
/// floats (a weight of 1e-318 quantised the objective to a few levels).
pub(crate) const OBJECTIVE_RANGE: (f64, f64) = (1e-150, 1e150);

/// Multipliers below this (scaled) are solver noise, not prices.
const MIN_PRICED_MULTIPLIER: f64 = 1e-6;

fn prices(
    opt: Option<&OptSummary>,
    constraints: &[ConstraintValue],
    f_ref: f64,
    f: f64,
) -> Vec<Price> {
    let Some(o) = opt else { return Vec::new() };
    o.constraint_multipliers
        .iter()
        .zip(constraints)
        .filter(|(l, _)| **l > MIN_PRICED_MULTIPLIER)
        .map(|(&l, c)| {
            let per_unit = l * f_ref / c.scale;
            Price {
                constraint: c.name,
                multiplier: l,
                per_unit,
                percent_per_percent: per_unit * c.limit.abs() / f.abs().max(1e-300),
            }
        })
        .collect()
}

/// One case, as verified.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseResult {
    pub id: u8,
    pub name: String,
    pub description: String,
    pub circular: bool,
    /// One law per pair.
    pub laws: Vec<LawSpec>,
    pub gains: Vec<Vec<f64>>,
    /// The weighted objective (unnormalised, units of the metrics).
    pub objective: f64,
    /// Per-joint metrics (MODEL.md §6 names) and the quadratic index.
    pub metrics: Metrics,
    pub constraints: Vec<ConstraintValue>,
    /// What each binding limit costs at an optimised case's optimum: by
    /// the multipliers, how much the objective would fall per unit of the
    /// limit relaxed (first order).
    pub prices: Vec<Price>,
    pub feasible: bool,
    pub max_real_eigenvalue: f64,
    /// The gear checks of each pair.
    pub gears: Vec<GearReport>,
    /// The input shaper of the reference (case 5), absent for the step.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shaper: Option<crate::model::Shaper>,
    /// Case 6: the objective over its scenario set (verification slews).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scenarios: Option<ScenarioSummary>,
    pub optimiser: Option<OptSummary>,
}

/// The objective of the robust design over its scenario set (the nominal
/// plant and the samples), in the objective's units.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSummary {
    /// Scenarios including the nominal plant.
    pub count: usize,
    pub kappa: f64,
    pub objective_mean: f64,
    pub objective_std: f64,
    /// mean + κ·std: what case 6 minimised.
    pub robust_objective: f64,
}

/// What the gears and the gains buy, as ratios of the objective.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Comparison {
    /// Objective of case 4 over case 3: < 1 means the noncircular design
    /// beats the best circular design.
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub design_over_circular_optimised: f64,
    /// Case 2 over case 1 (gears alone, LQR gains).
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub gears_with_lqr_gains: f64,
    /// Case 3 over case 1 (gains alone, circular gears).
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub gains_with_circular_gears: f64,
    /// Case 4 over case 2 (gains on top of the noncircular pair).
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub gains_with_noncircular_gears: f64,
    /// Whether case 4 beats case 3 on the objective — `None` (no verdict)
    /// unless both converged and both verified feasible.
    pub noncircular_beats_circular_optimised: Option<bool>,
    /// Case 5 over case 3 (what input shaping buys the circular design).
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub shaped_over_circular_optimised: f64,
    /// Case 4 over case 5: < 1 means the noncircular design beats shaping.
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub design_over_shaped: f64,
    /// Whether case 4 beats case 5 — `None` unless both converged and
    /// verified.
    pub noncircular_beats_shaped: Option<bool>,
}

/// The run's honest outcome: did every optimised case converge and verify.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunVerdict {
    /// Every optimised case ended `converged` and holds every constraint in
    /// its verification run (`design` exits 0 only then; else 4).
    pub all_converged_and_verified: bool,
    /// What went wrong, one sentence per case, for the first lines of the
    /// console summary and the report (empty when all is well).
    pub problems: Vec<String>,
}

impl Comparison {
    /// The comparisons of a run's cases (1–5 by position); a verdict only
    /// between cases that converged and hold every constraint.
    fn of(results: &[CaseResult]) -> Self {
        let obj: Vec<f64> = results.iter().map(|c| c.objective).collect();
        let counts = |c: &CaseResult| {
            c.feasible
                && c.optimiser
                    .as_ref()
                    .is_some_and(|o| o.status.is_converged())
        };
        Comparison {
            design_over_circular_optimised: obj[3] / obj[2],
            gears_with_lqr_gains: obj[1] / obj[0],
            gains_with_circular_gears: obj[2] / obj[0],
            gains_with_noncircular_gears: obj[3] / obj[1],
            noncircular_beats_circular_optimised: (counts(&results[2]) && counts(&results[3]))
                .then(|| obj[3] < obj[2]),
            shaped_over_circular_optimised: obj[4] / obj[2],
            design_over_shaped: obj[3] / obj[4],
            noncircular_beats_shaped: (counts(&results[3]) && counts(&results[4]))
                .then(|| obj[3] < obj[4]),
        }
    }
}

/// A scaled violation as a percentage to two significant digits.
fn percent(g: f64) -> String {
    let p = 100.0 * g;
    if !p.is_finite() {
        return "an amount that is not finite".into();
    }
    if p >= 10.0 {
        format!("{p:.0} %")
    } else if p >= 1.0 {
        format!("{p:.1} %")
    } else if p >= 0.01 {
        format!("{p:.2} %")
    } else {
        format!("{p:.1e} %")
    }
}

impl RunVerdict {
    fn of(cases: &[CaseResult], verify_rtol: f64) -> Self {
        let mut problems = Vec::new();
        for c in cases {
            let Some(o) = &c.optimiser else { continue };
            if !o.status.is_converged() {
                problems.push(format!(
                    "case {} ({}) did not converge: {}, KKT {} after {} iterations",
                    c.id,
                    c.name,
                    o.status.describe(),
                    crate::num::sci(o.kkt_residual),
                    o.iterations
                ));
            }
            if !c.feasible {
                // Worst first, each by how far it is out in its own scale
                // (the limit's, mostly): an unreachable limit stands out
                // from the rows the optimiser traded against it.
                let mut out: Vec<&ConstraintValue> =
                    c.constraints.iter().filter(|k| !k.satisfied).collect();
                out.sort_by(|a, b| b.g.total_cmp(&a.g));
                let failed: Vec<String> = out
                    .iter()
                    .map(|k| format!("{} (out by {} of its scale)", k.name, percent(k.g)))
                    .collect();
                problems.push(format!(
                    "case {} ({}) failed its verification at rtol {verify_rtol:.0e}: {}",
                    c.id,
                    c.name,
                    failed.join(", ")
                ));
            }
        }
        RunVerdict {
            all_converged_and_verified: problems.is_empty(),
            problems,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    pub optimiser: SqpSettings,
    pub simulation: SimSettings,
    /// How the scoring slews' integrator was chosen.
    pub integrator: super::accuracy::IntegratorChoice,
    pub verification: SimSettings,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timing {
    /// The run's wall time; a resumed run's counts its earlier segments
    /// up to their last checkpoint.
    pub wall_seconds: f64,
    /// Of which the optimisations (likewise over every segment).
    pub optimisation_seconds: f64,
    pub threads: usize,
}

/// `result.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignResult {
    pub format: String,
    pub crate_version: String,
    pub problem: String,
    /// FNV-1a (64-bit) of the problem's canonical JSON, hex.
    pub problem_hash: String,
    /// The design (case 4) in the format `simulate --design` reads.
    pub design: DesignFileSpec,
    pub cases: Vec<CaseResult>,
    pub comparison: Comparison,
    /// Every constraint of case 4 holds in the verification run.
    pub verified: bool,
    pub verdict: RunVerdict,
    pub settings: Settings,
    /// Timings (excluded from reproducibility comparisons).
    pub timing: Timing,
    /// Time histories of the verification runs, per case and joint (for the
    /// report; not written into result.json).
    #[serde(skip)]
    pub histories: Vec<Vec<Vec<HistoryRow>>>,
    /// Names of the outputs, the columns of every G (C_f's row order).
    pub outputs: Vec<String>,
    /// Per joint, the limits the figures draw.
    #[serde(skip)]
    pub marks: Vec<crate::report::Marks>,
    /// The pairs of the circular baseline and of the design (report).
    #[serde(skip)]
    pub circular_gears: Vec<crate::gear::SlewGear>,
    #[serde(skip)]
    pub design_gears: Vec<crate::gear::SlewGear>,
}

/// The checkpoint format this build writes and reads (8: trials whose
/// replay fails are scored by their own slews, and a slew that blows up
/// is a failed one — a run resumed from an earlier build's state would
/// follow neither build's path).
pub const CHECKPOINT_FORMAT: &str = "slewgear-checkpoint-8";

/// The checksum of a checkpoint: FNV-1a of its JSON value (`checksum`
/// empty), so a fuzzer can sign an edited one and reach the validation
/// behind the checksum.
pub fn checkpoint_digest(value: &serde_json::Value) -> String {
    let mut v = value.clone();
    if let Some(c) = v.get_mut("checksum") {
        *c = serde_json::Value::String(String::new());
    }
    format!(
        "{:016x}",
        fnv1a(serde_json::to_string(&v).unwrap_or_default().as_bytes())
    )
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct Checkpoint {
    format: String,
    /// FNV-1a of the checkpoint's JSON with this field empty: an edited
    /// checkpoint is refused rather than continued to another result.
    checksum: String,
    problem_hash: String,
    completed: BTreeMap<String, OptResult>,
    /// Per case key: how many multistart runs reached the best objective.
    #[serde(default)]
    agreement: BTreeMap<String, usize>,
    /// The optimisations under way (several when cases or starts run side
    /// by side), by key.
    in_progress: BTreeMap<String, SqpState>,
    /// Iterations of the finished optimisations.
    iterations: usize,
    /// Wall seconds the run had taken at this save, over every segment
    /// of a run resumed before (so a resumed run's `timing` counts the
    /// whole run). Left out while 0, so a checkpoint from before the
    /// field keeps its checksum.
    #[serde(default, skip_serializing_if = "is_zero")]
    seconds: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Case 1's slew (the circular pair with G₀) at every setting the run
/// simulates it with before optimising: the verification's, and the
/// scoring's (with `auto`, the two Runge–Kutta candidates and the tight
/// reference they are measured against; lawson5 is measured where it
/// runs, and left out of the choice where it does not). A plant that slew cannot be
/// integrated for — a step limit too small for its fastest mode over the
/// slew's duration, or values that make the state blow up — is refused
/// before any optimisation, with what to change: every case would fail
/// the same way, and the optimiser would report it as failed evaluations.
fn preflight(study: &Study, g0: &DMatrix<f64>, verify: &SimSettings) -> Result<(), DesignError> {
    // (lawson5, the third candidate, is measured where it runs: see
    // `accuracy::choose`.)
    use super::accuracy::{reference_settings, CANDIDATES_BEFORE_LAWSON5 as CANDIDATES};
    let scoring = study.settings().clone();
    let own = "simulation.max_steps";
    let mut slews = vec![(
        "the verification's",
        verify.clone(),
        "the verification's limit, the larger of simulation.max_steps and 200 000",
    )];
    match study.problem().simulation.integrator {
        IntegratorSpec::Auto => {
            slews.push((
                "the integrator choice's reference",
                reference_settings(&scoring),
                own,
            ));
            slews.extend(CANDIDATES.map(|m| ("the scoring", scoring.with_method(m), own)));
        }
        spec => slews.push((
            "the scoring",
            scoring.with_method(crate::study::integrator_method(spec)),
            own,
        )),
    }
    let circular = study.circular();
    for (what, set, limit) in &slews {
        let Err(e) = study.run(&circular, g0, RunOptions::default(), Some(set)) else {
            continue;
        };
        // Named by the field to change: the step limit where that was
        // reached, else the plant.
        let (field, why) = match e {
            SimError::Integrate(IntegrateError::MaxSteps(n)) => {
                // |λ|: a fast real pole limits an explicit step as a mode does.
                let fastest = study
                    .closed_loop_eigs(&circular, g0)
                    .iter()
                    .map(|e| e.re.hypot(e.im))
                    .fold(0.0f64, f64::max)
                    / std::f64::consts::TAU;
                let why = format!(
                    "at {what} accuracy ({}, rtol {:e}) it needs more than {n} steps ({limit}): \
                     the closed loop's fastest mode, {fastest:.3e} Hz, is resolved over the \
                     whole {} s slew; raise simulation.max_steps (at most {}), use fewer modes, \
                     or check the plant's values",
                    set.integrator.name(),
                    set.rtol,
                    crate::num::show(study.problem().slew.duration_s.unwrap_or(f64::NAN)),
                    crate::problem::MAX_STEPS
                );
                ("simulation.max_steps", why)
            }
            other => (
                "plant",
                format!("at {what} accuracy: {other} (check the plant's values)"),
            ),
        };
        return Err(DesignError::Unsimulable(format!(
            "{field}: case 1's slew (the circular pair with G₀) cannot be simulated: {why}"
        )));
    }
    Ok(())
}

/// The scoring integrator: measured when the problem says `auto`
/// (see [`super::accuracy`]), else the one it names.
fn choose_integrator(
    study: &mut Study,
    g0: &DMatrix<f64>,
) -> Result<super::accuracy::IntegratorChoice, DesignError> {
    let spec = study.problem().simulation.integrator;
    if spec != IntegratorSpec::Auto {
        study.set_integrator(crate::study::integrator_method(spec));
        return Ok(super::accuracy::IntegratorChoice {
            chosen: crate::study::integrator_method(spec),
            measured: false,
            accuracy: super::accuracy::SCORING_ACCURACY,
            reference: study.settings().clone(),
            trials: Vec::new(),
            peaks_form: crate::study::integrator_method(spec),
        });
    }
    let (weights, limits) = {
        let probe =
            SlewDesign::new(study, GearVariables::Ratio, 1.0).ok_or(DesignError::NoDesign)?;
        (probe.weights, probe.limits)
    };
    let probes = [
        (study.circular(), g0.clone()),
        (study.noncircular(), g0.clone()),
    ];
    let choice = super::accuracy::choose(study, &probes, &weights, &limits)
        .map_err(|e| DesignError::Failed(format!("integrator choice: {e}")))?;
    study.set_integrator(choice.chosen);
    Ok(choice)
}

/// FNV-1a 64-bit hash (stable across platforms and versions).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

pub fn problem_hash(p: &ProblemSpec) -> String {
    format!(
        "{:016x}",
        fnv1a(serde_json::to_string(p).unwrap_or_default().as_bytes())
    )
}

/// A note when `file` is a design run's `result.json` made from another
/// version of problem `p` (the same name, another hash): `simulate` and
/// `gear` use its design as given, on this problem.
pub fn foreign_result_notice(file: &Path, p: &ProblemSpec) -> Option<String> {
    let text = crate::fsutil::read_input_text(file).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    // Another problem's result is refused by its name, not noted.
    if v.get("format")?.as_str()? != crate::problem::RESULT_FORMAT
        || v.get("problem")?.as_str()? != p.name
    {
        return None;
    }
    let hash = v.get("problem_hash")?.as_str()?;
    (hash != problem_hash(p)).then(|| {
        format!(
            "note: {} was made from another version of problem `{}` (its problem hash differs): \
             its design is used as given on this one",
            file.display(),
            p.name
        )
    })
}

impl Checkpoint {
    fn new(problem_hash: String) -> Self {
        Checkpoint {
            format: CHECKPOINT_FORMAT.into(),
            checksum: String::new(),
            problem_hash,
            completed: BTreeMap::new(),
            agreement: BTreeMap::new(),
            in_progress: BTreeMap::new(),
            iterations: 0,
            seconds: 0.0,
        }
    }

    fn digest(&self) -> String {
        let mut plain = self.clone();
        plain.checksum.clear();
        checkpoint_digest(&serde_json::to_value(&plain).unwrap_or_default())
    }

    /// The checkpoint's bytes, checksum filled in.
    /// Iterations of the finished optimisations and of those under way:
    /// what `stop_after` counts.
    fn total_iterations(&self) -> usize {
        self.iterations
            + self
                .in_progress
                .values()
                .map(|s| s.iteration)
                .sum::<usize>()
    }

    fn to_bytes(&self, seconds: f64) -> std::io::Result<Vec<u8>> {
        let mut c = self.clone();
        c.seconds = seconds;
        c.checksum = c.digest();
        serde_json::to_vec(&c).map_err(std::io::Error::other)
    }

    /// Reads a checkpoint: `None` when there is none; an unreadable,
    /// foreign, edited or other-format file is refused.
    fn load(path: &Path, problem_hash: &str) -> Result<Option<Self>, DesignError> {
        let bytes = match crate::fsutil::read_input(path) {
            Ok(b) => b,
            // A link whose target is gone is a checkpoint that cannot be
            // read, not a run that never made one.
            Err(e)
                if e.kind() == std::io::ErrorKind::NotFound && path.symlink_metadata().is_err() =>
            {
                return Ok(None)
            }
            Err(e) => {
                return Err(DesignError::BadCheckpoint(format!(
                    "{}: cannot read: {e}",
                    path.display()
                )))
            }
        };
        let bad = |why: String| {
            DesignError::BadCheckpoint(format!(
                "{}: {why}; remove it or run without --resume",
                path.display()
            ))
        };
        let c: Checkpoint = serde_json::from_slice(&bytes)
            .map_err(|e| bad(format!("not a slewgear checkpoint ({e})")))?;
        if c.format != CHECKPOINT_FORMAT {
            return Err(bad(format!(
                "format `{}`, this build reads `{CHECKPOINT_FORMAT}`",
                c.format
            )));
        }
        if c.checksum != c.digest() {
            return Err(bad(
                "its checksum does not match its content (edited or damaged)".into(),
            ));
        }
        if !(c.seconds >= 0.0 && c.seconds <= crate::opt::MAX_SECONDS) {
            return Err(bad(format!(
                "seconds = {}: the run's wall time so far is a number from 0 to {} (30 years)",
                crate::num::show(c.seconds),
                crate::num::show(crate::opt::MAX_SECONDS)
            )));
        }
        crate::opt::counts_within(&[("iterations", c.iterations)]).map_err(bad)?;
        if c.problem_hash != problem_hash {
            return Err(bad("it is for another problem (hash differs)".into()));
        }
        Ok(Some(c))
    }

    /// What the entries claim, checked even under a valid checksum (a
    /// re-signed file): each finished run's claims against the tolerances
    /// it runs with ([`OptResult::check_claims`]), and each count of starts
    /// at the best at most the problem's starts.
    fn check(
        &self,
        path: &Path,
        multistart: usize,
        settings: &SqpSettings,
    ) -> Result<(), DesignError> {
        let bad = |why: String| {
            DesignError::BadCheckpoint(format!(
                "{}: {why}; remove it or run without --resume",
                path.display()
            ))
        };
        for (key, r) in &self.completed {
            r.check_claims(settings.kkt_tolerance, settings.feasibility_tolerance)
                .map_err(|e| bad(format!("completed ({key}): {e}")))?;
        }
        for (key, a) in &self.agreement {
            if *a > multistart.max(1) {
                return Err(bad(format!(
                    "agreement ({key}): {a} starts at the best, of {} start(s)",
                    multistart.max(1)
                )));
            }
        }
        Ok(())
    }
}

/// A value as the JSON text it is written as: what a file's numbers are
/// compared by (to the last bit, NaN as null).
pub(crate) fn json<T: Serialize + ?Sized>(v: &T) -> Option<String> {
    serde_json::to_string(v).ok()
}

/// Whether `dir`'s checkpoint can be resumed for `problem` (none at all
/// counts): the command checks this before it clears an earlier run's
/// files, so a refused checkpoint leaves the folder as it was.
pub fn check_resumable(
    dir: &Path,
    problem: &ProblemSpec,
    opts: &DesignOptions,
) -> Result<(), DesignError> {
    let path = dir.join("checkpoint.json");
    match Checkpoint::load(&path, &problem_hash(problem))? {
        Some(c) => c.check(
            &path,
            problem.design.as_ref().map_or(1, |d| d.multistart),
            &opts.optimiser,
        ),
        None => Ok(()),
    }
}

fn law_spec(law: &Law) -> LawSpec {
    match law {
        Law::Hyperbolic { c1, c2 } => LawSpec::Hyperbolic {
            c1: Angle(*c1),
            c2: Angle(*c2),
        },
        Law::Constant { n0 } => LawSpec::Constant { ratio: *n0 },
        _ => LawSpec::Constant { ratio: f64::NAN },
    }
}

/// When an optimisation stops early, as if killed: after a number of
/// iterations in total (tests) or once the interrupt flag is raised.
struct Stop<'a> {
    after: Option<usize>,
    flag: Option<&'a std::sync::atomic::AtomicBool>,
}

impl<'a> Stop<'a> {
    fn of(opts: &'a DesignOptions) -> Self {
        Stop {
            after: opts.stop_after,
            flag: opts.interrupt.as_deref(),
        }
    }
    fn now(&self, total: usize) -> bool {
        self.after.is_some_and(|n| total >= n)
            || self
                .flag
                .is_some_and(|f| f.load(std::sync::atomic::Ordering::SeqCst))
    }
}

/// The progress observer of a design run: told every iteration of every
/// optimisation (by its key), from whichever thread runs it.
pub type Observer<'a> = &'a mut (dyn FnMut(&str, &IterRecord) + Send);

/// What every optimisation of a design run shares: the solver, the
/// checkpoint (behind a lock, since cases and multistart starts run
/// concurrently), the options and the progress observer. Each case's
/// arithmetic is its own, so results are the same whatever runs beside
/// it and for any thread count.
struct CaseRun<'a> {
    solver: &'a Sqp,
    ck: Mutex<Checkpoint>,
    ck_path: &'a Path,
    opts: &'a DesignOptions,
    observer: Mutex<Observer<'a>>,
    /// Raised when a concurrent optimisation failed, panicked or was
    /// interrupted: the others stop at their next iteration (or before
    /// they begin) instead of running to their end.
    abort: AtomicBool,
    /// The wall seconds of the run's earlier segments (a resume), and
    /// when this one began.
    earlier_seconds: f64,
    wall: Instant,
    /// When the checkpoint was last written (see [`CHECKPOINT_INTERVAL`]);
    /// taken with `ck` held, never the other way round.
    last_save: Mutex<Option<Instant>>,
}

/// An optimiser iteration writes the checkpoint when this long has passed
/// since the last one was (and always the first, and when the run stops):
/// serialising it every iteration took a tenth of a one-beam run (the
/// state and every finished case, digested, written and renamed ~250
/// times in 2.8 s), and the lock it holds serialised the cases running
/// beside each other. A run killed outright loses at most this much;
/// resuming from any iteration gives the same result.
const CHECKPOINT_INTERVAL: std::time::Duration = std::time::Duration::from_secs(1);

impl DesignError {
    /// Which of two failures of concurrent optimisations to report: bad
    /// input before a failed write before a failed run, and an
    /// interruption (which a sibling's failure also causes) last — so the
    /// reported error does not depend on which branch failed first.
    fn precedence(&self) -> u8 {
        match self {
            DesignError::BadCheckpoint(_)
            | DesignError::BadResult(_)
            | DesignError::Scenario(_)
            | DesignError::Objective(_)
            | DesignError::Unsimulable(_)
            | DesignError::NoDesign => 0,
            DesignError::Io(_) => 1,
            DesignError::Study(_) | DesignError::Failed(_) => 2,
            DesignError::Interrupted { .. } => 3,
        }
    }

    /// The error to report of two.
    fn first_of(self, other: DesignError) -> DesignError {
        if other.precedence() < self.precedence() {
            other
        } else {
            self
        }
    }
}

/// Raises a run's abort flag when dropped while its thread unwinds from a
/// panic, so concurrent optimisations stop instead of running to their end
/// before the panic surfaces.
struct AbortOnPanic<'a>(&'a AtomicBool);

impl Drop for AbortOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.store(true, Ordering::SeqCst);
        }
    }
}

impl CaseRun<'_> {
    fn ck(&self) -> std::sync::MutexGuard<'_, Checkpoint> {
        // A panic elsewhere cannot leave the checkpoint half-written (it is
        // replaced whole), so a poisoned lock is still usable.
        self.ck.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Writes the checkpoint (called with `ck` held) and notes when.
    fn save(&self, ck: &Checkpoint) -> Result<(), DesignError> {
        let seconds = self.earlier_seconds + self.wall.elapsed().as_secs_f64();
        write_atomic(self.ck_path, &ck.to_bytes(seconds)?)?;
        *self.last_save.lock().unwrap_or_else(|e| e.into_inner()) = Some(Instant::now());
        Ok(())
    }

    /// Whether an iteration's checkpoint is due ([`CHECKPOINT_INTERVAL`]).
    fn save_due(&self) -> bool {
        self.last_save
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .is_none_or(|t| t.elapsed() >= CHECKPOINT_INTERVAL)
    }

    /// The error of a run stopped after `iterations` in total.
    fn interrupted(&self, iterations: usize) -> DesignError {
        DesignError::Interrupted {
            iterations,
            checkpoint: self.ck_path.display().to_string(),
        }
    }

    fn feasibility_tolerance(&self) -> f64 {
        self.solver.settings().feasibility_tolerance
    }

    /// `f`, raising the abort flag when it fails or panics.
    fn guarded<T>(&self, f: impl FnOnce() -> Result<T, DesignError>) -> Result<T, DesignError> {
        let _panic = AbortOnPanic(&self.abort);
        let r = f();
        if r.is_err() {
            self.abort.store(true, Ordering::SeqCst);
        }
        r
    }

    /// Two optimisations side by side; of two failures the one of higher
    /// [`DesignError::precedence`] is returned.
    fn join<A: Send, B: Send>(
        &self,
        a: impl FnOnce() -> Result<A, DesignError> + Send,
        b: impl FnOnce() -> Result<B, DesignError> + Send,
    ) -> Result<(A, B), DesignError> {
        let (ra, rb) = rayon::join(|| self.guarded(a), || self.guarded(b));
        match (ra, rb) {
            (Ok(a), Ok(b)) => Ok((a, b)),
            (Err(ea), Err(eb)) => Err(ea.first_of(eb)),
            (Err(e), _) | (_, Err(e)) => Err(e),
        }
    }
}

/// Every value in order, or the failure of highest
/// [`DesignError::precedence`] (the first of those in order).
fn all_or_first_error<T>(results: Vec<Result<T, DesignError>>) -> Result<Vec<T>, DesignError> {
    let mut out = Vec::with_capacity(results.len());
    let mut failure: Option<DesignError> = None;
    for r in results {
        match r {
            Ok(v) => out.push(v),
            Err(e) => {
                failure = Some(match failure {
                    Some(f) => f.first_of(e),
                    None => e,
                })
            }
        }
    }
    failure.map_or(Ok(out), Err)
}

/// Runs one optimisation case with checkpointing.
fn optimise_case(
    run: &CaseRun<'_>,
    key: &str,
    dp: &SlewDesign<'_>,
    x0: &[f64],
    multistarts: usize,
) -> Result<OptResult, DesignError> {
    if let Some(done) = run.ck().completed.get(key) {
        done.validate(dp).map_err(|e| {
            DesignError::BadCheckpoint(format!(
                "{}: completed ({key}): {e}; remove it or run without --resume",
                run.ck_path.display()
            ))
        })?;
        return Ok(done.clone());
    }
    if multistarts > 1 {
        // The starts run concurrently, each checkpointed like a single run
        // (an interrupt loses nothing, a kill at most
        // `CHECKPOINT_INTERVAL` of each); they are gathered in start
        // order, so the result is the same for any thread count.
        let starts = design_starts(dp, x0, multistarts);
        let all = all_or_first_error(
            starts
                .par_iter()
                .enumerate()
                .map(|(k, x)| {
                    run.guarded(|| optimise_case(run, &format!("{key}_start{k}"), dp, x, 1))
                })
                .collect(),
        )?;
        let tol = run.feasibility_tolerance();
        let mut best = all[best_index(&all, tol)].clone();
        // Starts that reached the best objective (converged, within 0.1 %).
        let agree = all
            .iter()
            .filter(|r| {
                rank(r, tol).0 == 0 && (r.f - best.f).abs() <= AT_BEST * best.f.abs().max(1e-12)
            })
            .count();
        // The case's cost is every start's.
        best.iterations = all.iter().map(|r| r.iterations).sum();
        best.evaluations = all.iter().map(|r| r.evaluations).sum();
        let mut ck = run.ck();
        ck.completed.insert(key.to_string(), best.clone());
        ck.agreement.insert(key.to_string(), agree);
        run.save(&ck)?;
        return Ok(best);
    }
    let stop = Stop::of(run.opts);
    // The saved state stays in the checkpoint until this run's first
    // iteration replaces it (a sibling's save in between keeps it). It is
    // checked before the stop below, so a bad checkpoint is refused
    // whether or not a sibling's iterations reached a stop first (under
    // load they did, and such a checkpoint was only interrupted).
    let resumed = run.ck().in_progress.get(key).cloned();
    if let Some(s) = &resumed {
        s.validate(dp)
            .and_then(|()| s.fits(&run.opts.optimiser))
            .and_then(|()| s.reproduces(dp))
            .map_err(|e| {
                DesignError::BadCheckpoint(format!(
                    "{}: in_progress ({key}): {e}; remove it or run without --resume",
                    run.ck_path.display()
                ))
            })?;
    }
    // Stopped (a signal, `stop_after`, a failed sibling) before this one
    // began: it stops here, with nothing of it to save.
    {
        let ck = run.ck();
        let total = ck.total_iterations();
        if stop.now(total) || run.abort.load(Ordering::SeqCst) {
            return Err(run.interrupted(total));
        }
    }
    let state = match resumed {
        Some(s) => s,
        None => run.solver.start(dp, x0).map_err(|r| {
            DesignError::Failed(format!(
                "{key}: the starting point cannot be evaluated ({:?})",
                r.status
            ))
        })?,
    };
    struct Obs<'a, 'b>(&'a str, &'a CaseRun<'b>);
    impl crate::opt::Observer for Obs<'_, '_> {
        fn observe(&mut self, r: &IterRecord) {
            let mut o = self.1.observer.lock().unwrap_or_else(|e| e.into_inner());
            (*o)(self.0, r)
        }
    }
    let mut obs = Obs(key, run);
    let mut write_err = None;
    let mut stopped_at = None;
    let result = {
        let mut checkpoint = |s: &SqpState| {
            let (total, stopping) = {
                let mut ck = run.ck();
                ck.in_progress.insert(key.to_string(), s.clone());
                let total = ck.total_iterations();
                let stopping = stop.now(total) || run.abort.load(Ordering::SeqCst);
                if stopping || run.save_due() {
                    if let Err(e) = run.save(&ck) {
                        write_err = Some(e);
                    }
                }
                (total, stopping)
            };
            // A checkpoint that cannot be written ends the run: going on
            // would make progress an interruption loses.
            if write_err.is_some() {
                run.abort.store(true, Ordering::SeqCst);
                return false;
            }
            if stopping {
                stopped_at = Some(total);
                return false;
            }
            true
        };
        run.solver.run(dp, state, &mut [&mut obs], &mut checkpoint)
    };
    if let Some(e) = write_err {
        return Err(e);
    }
    if result.status == Status::Interrupted {
        return Err(run.interrupted(stopped_at.unwrap_or(0)));
    }
    let mut ck = run.ck();
    ck.iterations += result.iterations;
    ck.completed.insert(key.to_string(), result.clone());
    ck.in_progress.remove(key);
    ck.agreement.insert(key.to_string(), 1);
    run.save(&ck)?;
    Ok(result)
}

/// Restarts after a stall at most this many times per optimisation.
const RESTARTS: usize = 2;

/// [`optimise_case`], restarted from its own end point while it ends
/// `stalled` or `stalled_infeasible` (no acceptable step) and the restart
/// ranks better (`rank`: converged and feasible first, then the objective): a fresh start resets the
/// quasi-Newton matrix and the trust region and freezes a new step
/// sequence there, which is what a stall near an optimum usually lacks.
/// Each restart is its own checkpointed key (`key_restartK`); the cost is
/// every run's.
fn optimise_case_restarting(
    run: &CaseRun<'_>,
    key: &str,
    dp: &SlewDesign<'_>,
    x0: &[f64],
    multistarts: usize,
) -> Result<OptResult, DesignError> {
    let mut r = optimise_case(run, key, dp, x0, multistarts)?;
    let tol = run.feasibility_tolerance();
    for k in 1..=RESTARTS {
        if !matches!(r.status, Status::Stalled | Status::StalledInfeasible) {
            break;
        }
        let x = r.x.clone();
        let mut next = optimise_case(run, &format!("{key}_restart{k}"), dp, &x, 1)?;
        let (it, ev) = (
            r.iterations + next.iterations,
            r.evaluations + next.evaluations,
        );
        let improved = rank(&next, tol) < rank(&r, tol);
        if improved {
            next.continue_from(&r, Continuation::Restart);
            r = next;
        }
        (r.iterations, r.evaluations) = (it, ev);
        if !improved {
            break;
        }
    }
    Ok(r)
}

/// Starting points of a multistart: `x0` first, then Halton points with
/// the gear variables spread over their bounds and each gain at 0.5–1.5
/// times its value in `x0` (a gain drawn across its whole ±20·|G₀ᵢ| box
/// would mostly start from an unstable loop, which costs a run and finds
/// nothing). Deterministic: the same for any thread count.
pub fn design_starts(dp: &SlewDesign<'_>, x0: &[f64], count: usize) -> Vec<Vec<f64>> {
    let (lo, hi) = dp.bounds();
    let ng = dp.n_gear();
    let mut pts = vec![x0.to_vec()];
    for k in 1..count {
        pts.push(
            (0..x0.len())
                .map(|j| {
                    let u = halton(k as u64, PRIMES[j % PRIMES.len()]);
                    if j < ng {
                        // Log-uniform: c1, c2 and n0 are scale quantities.
                        (lo[j].ln() + u * (hi[j].ln() - lo[j].ln())).exp()
                    } else {
                        (x0[j] * (0.5 + u)).clamp(lo[j], hi[j])
                    }
                })
                .collect(),
        );
    }
    pts
}

/// A backed-off constraint whose exact value holds with more slack than
/// this (scaled) is loosened by the slack in the next refinement round
/// (3× the standard back-off: 0.06 % of its limit).
const SLACK_TOLERANCE: f64 = 3.0 * super::problem::SIMULATION_BACKOFF;

/// Rounds of verification-driven refinement at most. Four were too few
/// for two_beam_payload's case 4 once SQP corrected held-back trials: its
/// KS back-off on residual_tip_1 was still 1.45e-4 short after the fourth
/// round, whose optimum is verified only by the run's final check.
const REFINEMENTS: usize = 8;

/// Optimises a case, then refines its back-offs against verification
/// slews ([`refine`]). Returns the result and the rounds used.
fn optimise_verified_form(
    run: &CaseRun<'_>,
    key: &str,
    dp: &mut SlewDesign<'_>,
    multistarts: usize,
    x0: &[f64],
) -> Result<(OptResult, usize, Agreement), DesignError> {
    let r = optimise_case_restarting(run, key, dp, x0, multistarts)?;
    let tol = run.feasibility_tolerance();
    let (r, rounds) = refine(&mut CaseRefinement { run, key, dp }, r, tol)?;
    Ok((r, rounds, agreement(run, key)))
}

/// What the refinement rounds ([`refine`]) need of a case.
trait Refinable {
    /// The constraints' extra back-offs (scaled units), one per constraint.
    fn backoff(&mut self) -> &mut Vec<f64>;
    /// Each constraint's g (≤ 0 holds) in a verification slew of x.
    fn verify(&mut self, x: &[f64]) -> Result<Vec<f64>, DesignError>;
    /// The case optimised again from `from` under the back-offs at hand.
    fn reoptimise(&mut self, round: usize, from: &OptResult) -> Result<OptResult, DesignError>;
}

/// A design case's refinement: its verification slews and optimiser.
struct CaseRefinement<'r, 'a, 'd> {
    run: &'r CaseRun<'a>,
    key: &'r str,
    dp: &'r mut SlewDesign<'d>,
}

impl Refinable for CaseRefinement<'_, '_, '_> {
    fn backoff(&mut self) -> &mut Vec<f64> {
        &mut self.dp.extra_backoff
    }
    fn verify(&mut self, x: &[f64]) -> Result<Vec<f64>, DesignError> {
        let pe = verify_point(self.dp, x, &self.run.opts.verify)
            .map_err(|e| DesignError::Failed(format!("{} verification: {e}", self.key)))?;
        Ok(pe.constraints.iter().map(|c| c.g).collect())
    }
    fn reoptimise(&mut self, round: usize, from: &OptResult) -> Result<OptResult, DesignError> {
        let key = format!("{}_refine{round}", self.key);
        optimise_case_restarting(self.run, &key, self.dp, &from.x, 1)
    }
}

/// Verifies an optimum at the verification settings; where a constraint
/// fails there (the scoring slews were optimistic by more than the
/// back-off), that constraint's back-off grows by the measured excess plus
/// the standard margin, and the optimisation continues from the optimum
/// (at most [`REFINEMENTS`] rounds). Two-sided: a constraint that holds
/// with more slack than [`SLACK_TOLERANCE`] gets the slack taken off again
/// (the KS form sits below the exact maximum by a gap that moves with the
/// design, so its back-off is iterated until the exact maximum meets the
/// limit) — until it is violated a second time: each violation after the
/// first doubles the margin of the last raise, and the constraint is
/// never loosened again (two_beam_payload's
/// case 4 once traded violations of 1e-4 between three constraints for all
/// eight rounds, each raise undone by the next round's loosening). When
/// the rounds run out on an optimum that fails its verification, the last
/// round's optimum that passed stands, with every round's cost. Returns
/// the result and the rounds it took.
fn refine(
    case: &mut impl Refinable,
    mut r: OptResult,
    tol: f64,
) -> Result<(OptResult, usize), DesignError> {
    let sb = super::problem::SIMULATION_BACKOFF;
    let mut violated = vec![0u32; case.backoff().len()];
    // (result, back-offs, rounds before it)
    let mut passed: Option<(OptResult, Vec<f64>, usize)> = None;
    let holds = |g: &[f64]| g.iter().all(|&v| v <= 0.0);
    for round in 1..=REFINEMENTS {
        // A back-off moves the limits of a point the optimiser found
        // feasible; one it could not make feasible is no nearer to a
        // design with tighter limits (an unreachable stability margin
        // went through eleven rounds, 875 iterations, to the same end).
        if !r.is_feasible(tol) {
            return Ok((r, round - 1));
        }
        let g = case.verify(&r.x)?;
        if r.status.is_converged() && holds(&g) {
            passed = Some((r.clone(), case.backoff().clone(), round - 1));
        }
        let backoff = case.backoff();
        let mut changed = false;
        for (i, &gi) in g.iter().enumerate() {
            let b = backoff[i];
            if gi > 0.0 {
                let margin = sb * f64::from(1u32 << violated[i].min(10));
                backoff[i] = b + gi + margin;
                violated[i] += 1;
                changed = true;
            } else if b > 0.0 && gi < -SLACK_TOLERANCE && violated[i] <= 1 {
                backoff[i] = (b + gi + sb).max(0.0);
                changed = true;
            }
        }
        if !changed {
            return Ok((r, round - 1));
        }
        let before = r;
        let mut next = case.reoptimise(round, &before)?;
        next.continue_from(&before, Continuation::Refinement);
        // The case's cost is every round's.
        next.iterations += before.iterations;
        next.evaluations += before.evaluations;
        r = next;
    }
    // Out of rounds: the last optimum has had no verification of its own.
    let last_ok =
        r.status.is_converged() && r.is_feasible(tol) && case.verify(&r.x).is_ok_and(|g| holds(&g));
    if !last_ok {
        if let Some((mut p, backoff, rounds)) = passed {
            (p.iterations, p.evaluations) = (r.iterations, r.evaluations);
            *case.backoff() = backoff;
            return Ok((p, rounds));
        }
    }
    Ok((r, REFINEMENTS))
}

/// A point of `dp` evaluated by a fresh slew at the verification
/// settings (exact maxima; the optimiser's rows are not needed).
fn verify_point(
    dp: &SlewDesign<'_>,
    x: &[f64],
    verify: &SimSettings,
) -> Result<PointEvaluation, crate::opt::EvalError> {
    let (plant, g) = dp.point(x);
    dp.evaluate_with(
        &plant,
        &g,
        None,
        TimeMaxima::Peaks,
        Some(verify),
        Record::Metrics,
    )
}

/// The problem's choice of form for the time maxima (the candidate peaks
/// for a problem without a design section).
fn time_maxima_choice(dp: &SlewDesign<'_>) -> TimeMaxima {
    dp.study
        .problem()
        .design
        .as_ref()
        .map_or(TimeMaxima::Peaks, |d| d.time_maxima)
}

/// Optimises a case in every form of the problem's `time_maxima` (the
/// candidate peaks under `key`, KS under `key_ks`) and keeps the better:
/// converged and verified first, then the lower objective. `dp` is left in
/// the winner's form and back-offs.
fn optimise_verified(
    run: &CaseRun<'_>,
    key: &str,
    dp: &mut SlewDesign<'_>,
    multistarts: usize,
    x0: &[f64],
) -> Result<(OptResult, usize, Agreement), DesignError> {
    let choice = time_maxima_choice(dp);
    let forms = choice.forms();
    let fresh = dp.extra_backoff.clone();
    let tol = run.feasibility_tolerance();
    type Found = (
        (OptResult, usize, Agreement),
        TimeMaxima,
        Vec<f64>,
        (u8, f64),
    );
    let mut best: Option<Found> = None;
    let mut cost = (0, 0);
    for form in forms {
        dp.set_form(form);
        dp.extra_backoff.clone_from(&fresh);
        let k = match form {
            TimeMaxima::Ks { .. } => format!("{key}_ks"),
            _ => key.to_string(),
        };
        let found = optimise_verified_form(run, &k, dp, multistarts, x0)?;
        cost.0 += found.0.iterations;
        cost.1 += found.0.evaluations;
        // Judged as the final report will judge it: converged, and every
        // constraint held in a verification slew.
        let verified = verify_point(dp, &found.0.x, &run.opts.verify)
            .is_ok_and(|pe| pe.constraints.iter().all(|c| c.satisfied));
        let ok = found.0.status.is_converged() && found.0.is_feasible(tol) && verified;
        let score = (u8::from(!ok), found.0.f);
        let better = best
            .as_ref()
            .is_none_or(|b| score.0 < b.3 .0 || (score.0 == b.3 .0 && score.1 < b.3 .1));
        if better {
            best = Some((found, form, dp.extra_backoff.clone(), score));
        }
        if ok && choice.stops_at_success() {
            break;
        }
    }
    let Some(((mut r, refine, agree), form, backoff, _)) = best else {
        return Err(DesignError::Failed(format!(
            "{key}: no form to optimise in"
        )));
    };
    dp.set_form(form);
    dp.extra_backoff = backoff;
    // The case's cost is every form's.
    (r.iterations, r.evaluations) = cost;
    Ok((r, refine, agree))
}

/// Converged, feasible and every constraint held in a verification slew:
/// how the final report judges an optimised case.
fn judged_ok(dp: &SlewDesign<'_>, r: &OptResult, tol: f64, verify: &SimSettings) -> bool {
    r.status.is_converged()
        && r.is_feasible(tol)
        && verify_point(dp, &r.x, verify).is_ok_and(|pe| pe.constraints.iter().all(|c| c.satisfied))
}

/// [`optimise_verified`] from a warm start when one fits (`key`), then,
/// unless that converged and verified, from the problem's own start `x0`
/// (`key_cold`); the better is kept and `dp` left in its form.
fn optimise_started(
    run: &CaseRun<'_>,
    key: &str,
    dp: &mut SlewDesign<'_>,
    multistarts: usize,
    x0: &[f64],
    warm: Option<&Vec<f64>>,
) -> Result<(OptResult, usize, Agreement), DesignError> {
    let Some(w) = warm.filter(|w| w.len() == x0.len() && w.iter().all(|v| v.is_finite())) else {
        return optimise_verified(run, key, dp, multistarts, x0);
    };
    let (lo, hi) = dp.bounds();
    let xw: Vec<f64> = w
        .iter()
        .zip(lo.iter().zip(&hi))
        .map(|(&v, (&l, &h))| v.clamp(l, h))
        .collect();
    let tol = run.feasibility_tolerance();
    let verify = &run.opts.verify;
    let fresh = dp.extra_backoff.clone();
    // A warm start this problem cannot evaluate (a slew that fails there)
    // is no start: the problem's own start runs instead.
    let warm_run = match optimise_verified(run, key, dp, 1, &xw) {
        Ok(r) => r,
        Err(DesignError::Failed(_)) => {
            dp.extra_backoff = fresh;
            return optimise_verified(run, &format!("{key}_cold"), dp, multistarts, x0);
        }
        Err(e) => return Err(e),
    };
    let warm_ok = judged_ok(dp, &warm_run.0, tol, verify);
    // Under `peaks_then_ks` a warm result in the fallback form means the
    // peaks failed from the warm start: the problem's own start gets its
    // chance in the peaks before that result stands (a sweep's heaviest
    // payload point otherwise kept KS's case 3, 0.9 % above the peaks'
    // optimum from the cold start).
    let fell_back = time_maxima_choice(dp).fell_back_to(dp.form);
    if warm_ok && !fell_back {
        return Ok(warm_run);
    }
    let warm_state = (dp.form, dp.extra_backoff.clone());
    dp.extra_backoff = fresh;
    let cold = optimise_verified(run, &format!("{key}_cold"), dp, multistarts, x0)?;
    let cold_ok = judged_ok(dp, &cold.0, tol, verify);
    let (it, ev) = (
        warm_run.0.iterations + cold.0.iterations,
        warm_run.0.evaluations + cold.0.evaluations,
    );
    // Judged as the report judges: converged and verified first, then the
    // lower objective.
    let cold_better = match (cold_ok, warm_ok) {
        (true, false) => true,
        (false, true) => false,
        (true, true) => cold.0.f < warm_run.0.f,
        (false, false) => rank_across(&cold.0, tol) < rank_across(&warm_run.0, tol),
    };
    let (mut r, refine, agree) = if cold_better {
        cold
    } else {
        dp.set_form(warm_state.0);
        dp.extra_backoff = warm_state.1;
        warm_run
    };
    // The case's cost is both starts'.
    (r.iterations, r.evaluations) = (it, ev);
    Ok((r, refine, agree))
}

/// Case 4's account with its second start (from case 3's ratio) as one
/// start more: the first run's starts' ends (or its own result, for a
/// single start) and the second's, the winner kept, and the starts at
/// its objective counted among them all.
/// [`rank`] for two runs on different back-offs (a refinement's warm and
/// cold rounds, case 4's two starts), whose violations include different
/// margins and so do not compare: infeasible ones are ordered by f.
fn rank_across(r: &OptResult, tol: f64) -> (u8, f64) {
    match rank(r, tol) {
        (2, _) => (2, if r.f.is_finite() { r.f } else { f64::INFINITY }),
        other => other,
    }
}

fn with_second_start(first: &Agreement, r4a: &OptResult, r4b: &OptResult, won: bool) -> Agreement {
    let mut ends: Vec<StartEnd> = if first.ends.is_empty() {
        vec![StartEnd::of(r4a, !won)]
    } else {
        first
            .ends
            .iter()
            .map(|e| StartEnd {
                kept: e.kept && !won,
                ..*e
            })
            .collect()
    };
    ends.push(StartEnd::of(r4b, won));
    let kept = StartEnd::kept_objective(&ends);
    Agreement {
        at_best: ends.iter().filter(|e| e.reached(kept)).count(),
        ends,
    }
}

fn agreement(run: &CaseRun<'_>, key: &str) -> Agreement {
    let tol = run.feasibility_tolerance();
    let ck = run.ck();
    // A multistart's starts are kept as `{key}_start{k}` (checkpointed,
    // so a resumed run has them too); the one it kept is the best by
    // `rank`, as when it ran.
    let all: Vec<OptResult> = (0..)
        .map_while(|k| ck.completed.get(&format!("{key}_start{k}")).cloned())
        .collect();
    let kept = best_index(&all, tol);
    Agreement {
        at_best: ck.agreement.get(key).copied().unwrap_or(1),
        ends: if all.len() > 1 {
            all.iter()
                .enumerate()
                .map(|(k, r)| StartEnd::of(r, k == kept))
                .collect()
        } else {
            Vec::new()
        },
    }
}

/// The variables of x on their box (within 1e-9 of its width): name,
/// value, side.
fn at_bounds(dp: &SlewDesign<'_>, x: &[f64]) -> Vec<(String, f64, BoundSide)> {
    let (lo, hi) = dp.bounds();
    let names = dp.variable_names();
    x.iter()
        .enumerate()
        .filter_map(|(j, &x)| {
            let tol = 1e-9 * (hi[j] - lo[j]).abs().max(1.0);
            let side = if x <= lo[j] + tol {
                BoundSide::Lower
            } else if x >= hi[j] - tol {
                BoundSide::Upper
            } else {
                return None;
            };
            Some((names.get(j).cloned().unwrap_or_default(), x, side))
        })
        .collect()
}

/// An optimised case's account against its own design: the variables are
/// as many as its design has, finite, and give its laws and gains; the
/// variables flagged at a bound are the ones x puts there; a back-off and
/// a summed multiplier per constraint (finite, ≥ 0); counts a run reaches.
fn check_account(study: &Study, i: usize, c: &CaseResult) -> Result<(), DesignError> {
    let Some(o) = &c.optimiser else {
        return Ok(());
    };
    let bad = |m: String| Err(DesignError::BadResult(format!("cases[{i}].optimiser.{m}")));
    let gears = GearVariables::of_case(c.id);
    let dp = SlewDesign::new(study, gears, 1.0).ok_or(DesignError::NoDesign)?;
    let n = dp.variable_names().len();
    if o.x.len() != n || !o.x.iter().all(|v| v.is_finite()) {
        return bad(format!(
            "x: {} values, a case-{} design has {n} finite ones",
            o.x.len(),
            c.id
        ));
    }
    let (laws, g) = dp.decode(&o.x);
    let gains_match = g.nrows() == c.gains.len()
        && c.gains.iter().enumerate().all(|(r, row)| {
            row.len() == g.ncols() && row.iter().enumerate().all(|(k, v)| *v == g[(r, k)])
        });
    let laws_match = gears == GearVariables::Fixed
        || json(&laws.iter().map(law_spec).collect::<Vec<_>>()) == json(&c.laws);
    if !(gains_match && laws_match) {
        return bad("x: does not give the case's laws and gains (edited?)".into());
    }
    if json(&at_bounds(&dp, &o.x)) != json(&o.at_bounds) {
        return bad("at_bounds: not the variables x puts on their bounds (edited?)".into());
    }
    let m = c.constraints.len();
    for (field, v) in [
        ("extra_backoff", &o.extra_backoff),
        ("constraint_multipliers", &o.constraint_multipliers),
    ] {
        if v.len() != m || !v.iter().all(|b| *b >= 0.0 && b.is_finite()) {
            return bad(format!(
                "{field}: {} values, one finite value ≥ 0 per constraint ({m})",
                v.len()
            ));
        }
    }
    if o.refinements > REFINEMENTS || o.starts > crate::problem::MAX_MULTISTART {
        return bad(format!(
            "refinements {} or starts {}: a run makes at most {REFINEMENTS} and {}",
            o.refinements,
            o.starts,
            crate::problem::MAX_MULTISTART
        ));
    }
    crate::opt::counts_within(&[
        ("iterations", o.iterations),
        ("phase1_iterations", o.phase1_iterations),
        ("evaluations", o.evaluations),
    ])
    .map_err(|e| DesignError::BadResult(format!("cases[{i}].optimiser.{e}")))
}

fn summary(
    r: &OptResult,
    starts: usize,
    agreement: &Agreement,
    refinements: usize,
    dp: &SlewDesign<'_>,
) -> OptSummary {
    let at_bounds = at_bounds(dp, &r.x);
    let mut rows = r.lambda_g.iter();
    let constraint_multipliers = if dp.row_counts.iter().sum::<usize>() == r.lambda_g.len() {
        dp.row_counts
            .iter()
            .map(|&n| rows.by_ref().take(n).sum())
            .collect()
    } else {
        Vec::new()
    };
    OptSummary {
        at_bounds,
        constraint_multipliers,
        time_maxima: dp.form,
        starts_at_best: agreement.at_best,
        start_ends: agreement.ends.clone(),
        refinements,
        extra_backoff: dp.extra_backoff.clone(),
        status: r.status,
        objective: r.f,
        kkt_residual: r.kkt_residual,
        max_violation: r.max_violation,
        iterations: r.iterations,
        phase1_iterations: r.phase1_iterations,
        evaluations: r.evaluations,
        // Case 4's second start counts as one more.
        starts: if agreement.ends.is_empty() {
            starts
        } else {
            agreement.ends.len()
        },
        x: r.x.clone(),
        lambda_g: r.lambda_g.clone(),
        bound_multipliers: r.bound_multipliers.clone(),
        history: r.history.clone(),
        continuations: r.continuations.clone(),
    }
}

/// Verifies one case by a fresh simulation at the verification settings.
#[allow(clippy::too_many_arguments)] // a case and what it is judged by
fn verify_case(
    dp: &SlewDesign<'_>,
    id: u8,
    name: &str,
    description: &str,
    plant: &Plant,
    g: &DMatrix<f64>,
    opt: Option<OptSummary>,
    verify: &SimSettings,
) -> Result<(CaseResult, Vec<Vec<HistoryRow>>), DesignError> {
    // Cases 1–5 on the nominal plant; case 6 on its whole scenario set
    // (constraints at their worst scenario, metrics of the nominal plant).
    let pe: PointEvaluation = dp
        .evaluate_with(
            plant,
            g,
            None,
            TimeMaxima::Peaks,
            Some(verify),
            Record::Histories,
        )
        .map_err(|e| DesignError::Failed(format!("case {id} verification: {e}")))?;
    let scenarios = pe.spread.map(|(mean, std)| ScenarioSummary {
        count: 1 + dp.scenarios.len(),
        kappa: dp.kappa,
        objective_mean: mean * dp.f_ref,
        objective_std: std * dp.f_ref,
        robust_objective: (mean + dp.kappa * std) * dp.f_ref,
    });
    let feasible = pe.constraints.iter().all(|c| c.satisfied);
    let gears = plant.gears();
    let objective = weighted_objective(&dp.weights, &pe.outcome.metrics);
    let prices = prices(opt.as_ref(), &pe.constraints, dp.f_ref, objective);
    Ok((
        CaseResult {
            id,
            name: name.to_string(),
            description: description.to_string(),
            circular: gears
                .iter()
                .all(|g| matches!(g.pair.law, Law::Constant { .. })),
            laws: gears.iter().map(|g| law_spec(&g.pair.law)).collect(),
            gains: matrix_to_rows(g),
            objective,
            metrics: pe.outcome.metrics,
            constraints: pe.constraints,
            prices,
            feasible,
            max_real_eigenvalue: pe.max_real_eig,
            gears: gears.iter().map(|g| g.check()).collect(),
            shaper: (!plant.shaper().is_step()).then(|| plant.shaper().clone()),
            scenarios,
            optimiser: opt,
        },
        pe.outcome.histories,
    ))
}

/// The studies of the robust design's scenario set: the problem with each
/// of `scenarios` Sobol samples of its uncertainty in place, on the
/// nominal study's integrator.
fn scenario_studies(
    problem: &ProblemSpec,
    rs: &crate::problem::RobustDesignSpec,
    method: crate::sim::integrator::Method,
) -> Result<Vec<Study>, DesignError> {
    let names: Vec<&str> = problem
        .uncertainty
        .iter()
        .map(|u| u.path.as_str())
        .collect();
    crate::problem::uncertainty::sample_parameters(problem, rs.scenarios, rs.seed)
        .iter()
        .enumerate()
        .map(|(k, v)| {
            let at = || {
                names
                    .iter()
                    .zip(v)
                    .map(|(n, x)| format!("{n} = {x:.6}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let q = crate::problem::uncertainty::perturbed(problem, v).map_err(|e| {
                DesignError::Scenario(format!("robust scenario {} ({}): {e}", k + 1, at()))
            })?;
            let mut s = Study::new(&q).map_err(|e| {
                DesignError::Scenario(format!("robust scenario {} ({}): {e}", k + 1, at()))
            })?;
            s.set_integrator(method);
            Ok(s)
        })
        .collect()
}

/// Runs the design of a problem; `observer` sees every iteration of the
/// optimised cases ("case4", "case3").
pub fn run_design(
    problem: &ProblemSpec,
    opts: &DesignOptions,
    observer: Observer<'_>,
) -> Result<DesignResult, DesignError> {
    let wall = Instant::now();
    let design = problem.design.as_ref().ok_or(DesignError::NoDesign)?;
    let mut study = Study::new(problem)?;
    // Case 1 and the optimiser's start are G₀: a loop it does not settle
    // is no design to start from.
    study.check_g0()?;
    let hash = problem_hash(problem);
    std::fs::create_dir_all(&opts.out_dir)
        .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", opts.out_dir.display())))?;
    let ck_path = opts.out_dir.join("checkpoint.json");
    let mut ck = Checkpoint::new(hash.clone());
    if opts.resume {
        if let Some(c) = Checkpoint::load(&ck_path, &hash)? {
            c.check(&ck_path, design.multistart, &opts.optimiser)?;
            ck = c;
        }
    }
    let earlier_seconds = ck.seconds;
    let g0 = study.lqr().g0.clone();
    let circular = study.circular();
    let opts = &DesignOptions {
        verify: opts.verification_for(problem),
        ..opts.clone()
    };
    preflight(&study, &g0, &opts.verify)?;
    let integrator = choose_integrator(&mut study, &g0)?;
    // Case 1 fixes the objective's normalisation.
    let probe = SlewDesign::new(&study, GearVariables::Ratio, 1.0).ok_or(DesignError::NoDesign)?;
    let case1 = probe
        .evaluate_design(&circular, &g0, None)
        .map_err(|e| DesignError::Failed(format!("case 1: {e}")))?;
    let f_ref = weighted_objective(&probe.weights, &case1.outcome.metrics);
    if !(OBJECTIVE_RANGE.0..=OBJECTIVE_RANGE.1).contains(&f_ref) {
        return Err(DesignError::Objective(format!(
            "case 1's weighted objective is {}: every design's objective is normalised by it, so \
             it must lie between {} and {} (weigh a metric that the slew makes positive, with \
             weights of ordinary size)",
            crate::num::show(f_ref),
            crate::num::show(OBJECTIVE_RANGE.0),
            crate::num::show(OBJECTIVE_RANGE.1)
        )));
    }
    // The robust design's scenarios are built first: one that cannot be
    // (no stabilising LQR there, an invalid sample) is bad input, found
    // before any optimisation.
    let scenario_studies = match &design.robust {
        Some(rs) => scenario_studies(problem, rs, study.settings().integrator)?,
        None => Vec::new(),
    };
    let solver = Sqp::new(opts.optimiser.clone())
        .map_err(|e| DesignError::Failed(format!("optimiser settings: {e}")))?;
    let run = CaseRun {
        solver: &solver,
        ck: Mutex::new(ck),
        ck_path: &ck_path,
        opts,
        observer: Mutex::new(observer),
        abort: AtomicBool::new(false),
        earlier_seconds,
        wall,
        last_save: Mutex::new(None),
    };
    let opt_start = Instant::now();
    let starts = design.multistart;
    let warm = opts.warm_start.clone().unwrap_or_default();
    let tol = opts.optimiser.feasibility_tolerance;
    // Case 3, the best circular design (n0 and the gains), and case 4 from
    // the problem's laws with G₀ run side by side.
    let mut dp3 =
        SlewDesign::new(&study, GearVariables::Ratio, f_ref).ok_or(DesignError::NoDesign)?;
    let x3 = dp3.start_point();
    let mut dp4 =
        SlewDesign::new(&study, GearVariables::Hyperbolic, f_ref).ok_or(DesignError::NoDesign)?;
    let x4a = dp4.start_point();
    // Case 5: case 3's circular pairs with the ZVD-shaped reference, the
    // gains re-optimised from case 3's with the shaper in the loop. It
    // needs only case 3, so it follows case 3 beside case 4 (case 4 takes
    // about twice case 3's slews).
    let case3_then_5 = || {
        let r3 = optimise_started(&run, "case3", &mut dp3, starts, &x3, warm.case3.as_ref())?;
        let (plant3, g3) = dp3.point(&r3.0.x);
        let mut dp5 = SlewDesign::gains_only(&study, plant3, f_ref, Some(&g3))
            .ok_or(DesignError::NoDesign)?;
        let x5 = r3.0.x[dp3.n_gear()..].to_vec();
        let r5 = optimise_verified(&run, "case5", &mut dp5, starts, &x5)?;
        Ok((r3, dp5, r5))
    };
    let (((r3, refine3, agree3), dp5, (r5, refine5, agree5)), (r4a, refine4a, agree4a)) = run
        .join(case3_then_5, || {
            optimise_started(&run, "case4", &mut dp4, starts, &x4a, warm.case4.as_ref())
        })?;
    let (plant3, g3) = dp3.point(&r3.x);
    // If case 4's optimum loses to case 3, case 4 again from a nearly
    // circular hyperbolic pair at case 3's ratio (c1 at the upper bound,
    // c2 = n0·c1: n_g = n0 at the slew start, falling as 1/(1 + θ/c1)) with
    // case 3's gains; the better one is kept — a local
    // optimiser should not report gears that lose to the circular design
    // when a start near it is at hand.
    let case4_done = rank(&r4a, tol).0 == 0 && r4a.f <= r3.f;
    let n3 = dp3.n_gear();
    let case4_again = || -> Result<(OptResult, usize, Agreement), DesignError> {
        if case4_done {
            return Ok((r4a.clone(), refine4a, agree4a.clone()));
        }
        let mut dp4b = SlewDesign::new(&study, GearVariables::Hyperbolic, f_ref)
            .ok_or(DesignError::NoDesign)?;
        let (c1_hi, c2_hi) = (dp4b.c_bounds[0].1, dp4b.c_bounds[1].1);
        let mut gear = Vec::new();
        for &n0 in &r3.x[..n3] {
            let c1 = c1_hi.min(c2_hi / n0.max(1e-9));
            gear.extend([c1, n0 * c1]);
        }
        let x4b = dp4b.with_gains_of(&gear, &r3.x, n3);
        let (r4b, refine4b, _) = optimise_verified(&run, "case4_warm", &mut dp4b, 1, &x4b)?;
        // The case's cost is both starts'.
        let (it, ev) = (
            r4a.iterations + r4b.iterations,
            r4a.evaluations + r4b.evaluations,
        );
        let won = rank_across(&r4b, tol) < rank_across(&r4a, tol);
        let agree = with_second_start(&agree4a, &r4a, &r4b, won);
        let (mut r, refine) = if won {
            dp4.extra_backoff = dp4b.extra_backoff.clone();
            dp4.set_form(dp4b.form);
            (r4b, refine4b)
        } else {
            (r4a.clone(), refine4a)
        };
        (r.iterations, r.evaluations) = (it, ev);
        Ok((r, refine, agree))
    };
    let (r4, refine4, agree4) = run.guarded(case4_again)?;
    let (plant4, g4) = dp4.point(&r4.x);
    let (plant5, g5) = dp5.point(&r5.x);
    // Case 6, the robust design (MODEL.md §9), from case 4's optimum.
    let case6 = match &design.robust {
        None => None,
        Some(rs) => {
            let mut dp6 = SlewDesign::robust(&study, &scenario_studies, rs.kappa, f_ref)
                .ok_or(DesignError::NoDesign)?;
            let x6 = dp6.start_point();
            let (r6, refine6, agree6) =
                optimise_started(&run, "case6", &mut dp6, 1, &x6, Some(&r4.x))?;
            Some((dp6, r6, refine6, agree6))
        }
    };
    // A resumed run counts its earlier segments (to their last checkpoint)
    // in both figures.
    let optimisation_seconds = earlier_seconds + opt_start.elapsed().as_secs_f64();
    let v = &opts.verify;
    let cases = [
        (1u8, CASES[0].0, CASES[0].1, &circular, &g0, None),
        (2, CASES[1].0, CASES[1].1, &plant4, &g0, None),
        (
            3,
            CASES[2].0,
            CASES[2].1,
            &plant3,
            &g3,
            Some(summary(&r3, starts, &agree3, refine3, &dp3)),
        ),
        (
            4,
            CASES[3].0,
            CASES[3].1,
            &plant4,
            &g4,
            Some(summary(&r4, starts, &agree4, refine4, &dp4)),
        ),
        (
            5,
            CASES[4].0,
            CASES[4].1,
            &plant5,
            &g5,
            Some(summary(&r5, starts, &agree5, refine5, &dp5)),
        ),
    ];
    // The verification slews are independent: side by side, gathered in
    // case order (the same results for any thread count).
    let verified_cases = all_or_first_error(
        cases
            .into_par_iter()
            .map(|(id, name, desc, plant, g, opt)| {
                verify_case(&dp4, id, name, desc, plant, g, opt, v)
            })
            .collect(),
    )?;
    let (mut results, mut histories): (Vec<_>, Vec<_>) = verified_cases.into_iter().unzip();
    if let Some((dp6, r6, refine6, agree6)) = &case6 {
        let (plant6, g6) = dp6.point(&r6.x);
        let (c, h) = verify_case(
            dp6,
            6,
            CASES[5].0,
            CASES[5].1,
            &plant6,
            &g6,
            Some(summary(r6, 1, agree6, *refine6, dp6)),
            v,
        )?;
        results.push(c);
        histories.push(h);
    }
    let comparison = Comparison::of(&results);
    let verdict = RunVerdict::of(&results, v.rtol);
    let verified = results[3].feasible;
    let result = DesignResult {
        format: "slewgear-result-1".into(),
        crate_version: env!("CARGO_PKG_VERSION").into(),
        problem: problem.name.clone(),
        problem_hash: hash,
        design: DesignFileSpec {
            format: None,
            problem: problem.name.clone(),
            laws: results[3].laws.clone(),
            gains: results[3].gains.clone(),
            unconverged: verdict.problems.clone(),
        },
        cases: results,
        comparison,
        verified,
        verdict,
        settings: Settings {
            optimiser: opts.optimiser.clone(),
            simulation: study.settings().clone(),
            integrator,
            verification: v.clone(),
        },
        timing: Timing {
            wall_seconds: earlier_seconds + wall.elapsed().as_secs_f64(),
            optimisation_seconds,
            threads: rayon::current_num_threads(),
        },
        histories,
        outputs: circular.output_labels(),
        marks: (0..circular.joints())
            .map(|j| circular.marks(j, Some(design.constraints.max_residual_tip_m)))
            .collect(),
        circular_gears: circular.gears().into_iter().cloned().collect(),
        design_gears: plant4.gears().into_iter().cloned().collect(),
    };
    Ok(result)
}

/// The cases a run writes, by id − 1: name and description.
pub const CASES: [(&str, &str); 6] = [
    ("circular_lqr", "circular gears, LQR output feedback G₀"),
    ("noncircular_lqr", "the optimal noncircular pairs (case 4) with G₀"),
    ("circular_optimised", "the best circular design: ratio n0 and gains optimised"),
    ("design", "noncircular pairs and gains optimised together"),
    ("circular_shaped", "case 3's circular pairs, ZVD-shaped reference, gains re-optimised"),
    ("robust_design", "noncircular pairs and gains for mean + κ·std over the scenario set, every constraint on every scenario"),
];

/// The cases a report reads by position: ids 1 to 5 in order (and 6, the
/// robust design, exactly when the problem has one), an optimiser summary
/// on the optimised ones, and per joint one law, one gear check and one
/// set of metrics, every case with case 1's constraints.
fn check_result_shape(r: &DesignResult, joints: usize, robust: bool) -> Result<(), DesignError> {
    let bad = |m: String| Err(DesignError::BadResult(m));
    let ids: Vec<u8> = r.cases.iter().map(|c| c.id).collect();
    let want: Vec<u8> = if robust {
        (1..=6).collect()
    } else {
        (1..=5).collect()
    };
    if ids != want {
        return bad(format!(
            "cases: the ids are {ids:?}, a run of this problem writes {want:?}"
        ));
    }
    for (i, c) in r.cases.iter().enumerate() {
        let (name, description) = CASES[i];
        if c.name != name {
            return bad(format!(
                "cases[{i}].name: `{}`: case {} is `{name}`",
                c.name, c.id
            ));
        }
        if c.description != description {
            return bad(format!(
                "cases[{i}].description: `{}`: case {} is \"{description}\"",
                c.description, c.id
            ));
        }
    }
    r.settings
        .integrator
        .check()
        .map_err(|e| DesignError::BadResult(format!("settings.integrator.{e}")))?;
    let names = super::constraint_names(joints);
    let set = &r.settings.optimiser;
    for (field, v) in [
        ("wall_seconds", r.timing.wall_seconds),
        ("optimisation_seconds", r.timing.optimisation_seconds),
    ] {
        if !(0.0..=crate::opt::MAX_SECONDS).contains(&v) {
            return bad(format!(
                "timing.{field}: {} is not a duration (0 to {} s, as a checkpoint's)",
                crate::num::show(v),
                crate::num::show(crate::opt::MAX_SECONDS)
            ));
        }
    }
    // The optimisations run inside the run's wall time (a resumed run
    // counts both in its segments alike).
    if r.timing.optimisation_seconds > r.timing.wall_seconds {
        return bad(format!(
            "timing.optimisation_seconds: {} exceeds the run's wall_seconds {}",
            crate::num::show(r.timing.optimisation_seconds),
            crate::num::show(r.timing.wall_seconds)
        ));
    }
    for (i, c) in r.cases.iter().enumerate() {
        // `converged` is a claim about the stored KKT residual and
        // violation; a file whose numbers contradict it is not a run's.
        if let Some(o) = c.optimiser.as_ref().filter(|o| o.status.is_converged()) {
            if !(o.kkt_residual <= set.kkt_tolerance
                && o.max_violation <= set.feasibility_tolerance)
            {
                return bad(format!(
                    "cases[{i}].optimiser.status: `converged`, but kkt_residual {:e} and \
                     max_violation {:e} against the tolerances {:e} and {:e}",
                    o.kkt_residual, o.max_violation, set.kkt_tolerance, set.feasibility_tolerance
                ));
            }
        }
        if let Some(o) = &c.optimiser {
            // None at the best only where the starts' ends (checked
            // below) say that none converged; a single start is its own
            // best.
            let least = usize::from(o.start_ends.is_empty());
            if !(o.starts >= 1 && (least..=o.starts).contains(&o.starts_at_best)) {
                return bad(format!(
                    "cases[{i}].optimiser: {} of {} starts at the best",
                    o.starts_at_best, o.starts
                ));
            }
            if !o.start_ends.is_empty() {
                let kept = StartEnd::kept_objective(&o.start_ends);
                let reached = o.start_ends.iter().filter(|e| e.reached(kept)).count();
                let marked = o.start_ends.iter().filter(|e| e.kept).count();
                if o.start_ends.len() != o.starts || marked != 1 || reached != o.starts_at_best {
                    return bad(format!(
                        "cases[{i}].optimiser.start_ends: {} ends ({marked} kept, {reached} at the kept \
                         one's objective) for {} starts, {} at the best",
                        o.start_ends.len(),
                        o.starts,
                        o.starts_at_best
                    ));
                }
            }
            for (field, v) in [
                ("lambda_g", &o.lambda_g),
                ("constraint_multipliers", &o.constraint_multipliers),
            ] {
                if let Some(k) = v.iter().position(|l| !(*l >= 0.0 && l.is_finite())) {
                    return bad(format!(
                        "cases[{i}].optimiser.{field}[{k}] = {}: an inequality's multiplier is \
                         finite and never negative",
                        v[k]
                    ));
                }
            }
            // Each count within what a run can count first, so that an
            // impossible one is named by its own field.
            crate::opt::counts_within(&[
                ("iterations", o.iterations),
                ("phase1_iterations", o.phase1_iterations),
                ("evaluations", o.evaluations),
            ])
            .map_err(|e| DesignError::BadResult(format!("cases[{i}].optimiser.{e}")))?;
            if o.evaluations < o.iterations {
                return bad(format!(
                    "cases[{i}].optimiser.evaluations: {} for {} iterations",
                    o.evaluations, o.iterations
                ));
            }
            // What a run writes: residuals ≥ 0 (NaN where none was
            // measured), phase 1 within the iterations, one multiplier per
            // constraint, and continuations in order within the history.
            for (field, v) in [
                ("kkt_residual", o.kkt_residual),
                ("max_violation", o.max_violation),
            ] {
                if v < 0.0 {
                    return bad(format!(
                        "cases[{i}].optimiser.{field} = {v:e}: a residual is never negative"
                    ));
                }
            }
            if o.phase1_iterations > o.iterations {
                return bad(format!(
                    "cases[{i}].optimiser.phase1_iterations: {} of {} iterations",
                    o.phase1_iterations, o.iterations
                ));
            }
            if o.constraint_multipliers.len() != c.constraints.len() {
                return bad(format!(
                    "cases[{i}].optimiser.constraint_multipliers: {} for {} constraints",
                    o.constraint_multipliers.len(),
                    c.constraints.len()
                ));
            }
            let mut after = 0;
            for (k, (at, _)) in o.continuations.iter().enumerate() {
                if *at < after || *at > o.history.len() {
                    return bad(format!(
                        "cases[{i}].optimiser.continuations[{k}]: at {at}, not in order within \
                         the history's {} records",
                        o.history.len()
                    ));
                }
                after = *at + 1;
            }
        }
        let optimised = c.id >= 3;
        if c.optimiser.is_some() != optimised {
            return bad(format!(
                "cases[{i}].optimiser: {} for case {}",
                if optimised { "missing" } else { "present" },
                c.id
            ));
        }
        for (field, n) in [
            ("laws", c.laws.len()),
            ("gears", c.gears.len()),
            ("metrics.joints", c.metrics.joints.len()),
        ] {
            if n != joints {
                return bad(format!(
                    "cases[{i}].{field}: {n} entries for {joints} joint(s)"
                ));
            }
        }
        if !c
            .constraints
            .iter()
            .map(|c| c.name)
            .eq(names.iter().copied())
        {
            let names: Vec<String> = names.iter().map(|n| n.to_string()).collect();
            return bad(format!(
                "cases[{i}].constraints: not the constraints of a {joints}-joint design ({})",
                names.join(", ")
            ));
        }
    }
    // G's shape first, so that a case 4 of the wrong shape is named as
    // that, not as a design that is not case 4's.
    let outputs = r.outputs.len();
    if outputs == 0 {
        return bad("outputs: none (a run names every column of G)".into());
    }
    for (i, c) in r.cases.iter().enumerate() {
        if c.gains.len() != joints || c.gains.iter().any(|row| row.len() != outputs) {
            return bad(format!(
                "cases[{i}].gains: G must be {joints} × {outputs} (motors × outputs)"
            ));
        }
    }
    // Laws compared as they are written (LawSpec has no equality).
    let laws = |l: &[LawSpec]| serde_json::to_string(l).ok();
    if laws(&r.design.laws) != laws(&r.cases[3].laws) || r.design.gains != r.cases[3].gains {
        return bad("design: not case 4's laws and gains".into());
    }
    if r.design.unconverged != r.verdict.problems {
        return bad("design.unconverged: not the verdict's problems".into());
    }
    Ok(())
}

/// A result.json read for its designs alone (`slewgear robust`), held to
/// what a run writes as `report` holds it before its slews: the cases in
/// order, their optimiser summaries, prices, shapes and the design; the
/// problem it was made from need not be at hand.
pub fn check_result(r: &DesignResult) -> Result<(), DesignError> {
    check_result_shape(r, r.design.laws.len(), r.cases.len() == 6)?;
    check_prices(r)
}

/// Every case's prices are what its multipliers, constraints and
/// objective give (see [`prices`]): the constraints whose multiplier
/// exceeds [`MIN_PRICED_MULTIPLIER`], in order, each with its multiplier;
/// per_unit = λ·f₁/s with one case-1 objective f₁ (the scoring slews',
/// which the file does not hold) for every price of the run, within
/// OBJECTIVE_RANGE; percent_per_percent = per_unit·|limit|/|f|, to the bit.
fn check_prices(r: &DesignResult) -> Result<(), DesignError> {
    // The case-1 objective most prices imply (the first of those on a
    // tie): an edited price is named against it, not the prices after an
    // edited first one.
    let implied: Vec<f64> = r
        .cases
        .iter()
        .flat_map(|c| {
            c.prices.iter().filter_map(|p| {
                let con = c.constraints.iter().find(|q| q.name == p.constraint)?;
                Some(p.per_unit * con.scale / p.multiplier)
            })
        })
        .collect();
    let agreeing = |v: f64| {
        implied
            .iter()
            .filter(|w| (*w - v).abs() <= 1e-9 * v.abs())
            .count()
    };
    let f1 = implied
        .iter()
        .fold(None::<(f64, usize)>, |best, &v| {
            let n = agreeing(v);
            match best {
                Some((_, m)) if m >= n => best,
                _ => Some((v, n)),
            }
        })
        .map(|(v, _)| v);
    for (i, c) in r.cases.iter().enumerate() {
        check_case_prices(i, c, f1).map_err(DesignError::BadResult)?;
    }
    Ok(())
}

fn check_case_prices(i: usize, c: &CaseResult, f1: Option<f64>) -> Result<(), String> {
    let want: Vec<(ConstraintName, f64)> = c
        .optimiser
        .iter()
        .flat_map(|o| o.constraint_multipliers.iter().zip(&c.constraints))
        .filter(|(l, _)| **l > MIN_PRICED_MULTIPLIER)
        .map(|(l, k)| (k.name, *l))
        .collect();
    let got: Vec<(ConstraintName, f64)> = c
        .prices
        .iter()
        .map(|p| (p.constraint, p.multiplier))
        .collect();
    if json(&want) != json(&got) {
        return Err(format!(
            "cases[{i}].prices: not the constraints whose multiplier \
             (optimiser.constraint_multipliers) exceeds {MIN_PRICED_MULTIPLIER:e}, each with it"
        ));
    }
    for (k, p) in c.prices.iter().enumerate() {
        let Some(con) = c.constraints.iter().find(|q| q.name == p.constraint) else {
            return Err(format!("cases[{i}].prices[{k}]: no such constraint"));
        };
        let implied = p.per_unit * con.scale / p.multiplier;
        let same_run = f1.is_none_or(|f| (implied - f).abs() <= 1e-9 * f);
        if !(OBJECTIVE_RANGE.0..=OBJECTIVE_RANGE.1).contains(&implied) || !same_run {
            return Err(format!(
                "cases[{i}].prices[{k}].per_unit = {:e}: not λ·f₁/s for the run's one case-1 \
                 objective f₁ > 0",
                p.per_unit
            ));
        }
        let percent = p.per_unit * con.limit.abs() / c.objective.abs().max(1e-300);
        if json(&percent) != json(&p.percent_per_percent) {
            return Err(format!(
                "cases[{i}].prices[{k}].percent_per_percent = {:e}: not per_unit·|limit|/objective",
                p.percent_per_percent
            ));
        }
    }
    Ok(())
}

/// Reads a design run's `result.json` back (for `slewgear report`): a
/// file that is not JSON, not of this format or not of this version's
/// fields is bad input, named by file and field path.
pub fn load_result(path: &Path) -> Result<DesignResult, crate::problem::ProblemError> {
    use crate::problem::{FieldError, ProblemError, RESULT_FORMAT};
    let file = path.display().to_string();
    let text = crate::fsutil::read_input_text(path).map_err(|source| ProblemError::Io {
        file: file.clone(),
        source,
    })?;
    let invalid = |path: String, reason: String| ProblemError::Invalid {
        file: file.clone(),
        errors: vec![FieldError { path, reason }],
    };
    let value: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| invalid(String::new(), format!("not JSON: {e}")))?;
    if !value.is_object() {
        return Err(invalid(
            String::new(),
            "not a JSON object (a result.json holds one `{…}`)".into(),
        ));
    }
    match value.get("format").and_then(|f| f.as_str()) {
        Some(RESULT_FORMAT) => {}
        Some(other) => {
            return Err(invalid(
                "format".into(),
                format!("`{other}` is not a design run's result (`{RESULT_FORMAT}`)"),
            ))
        }
        None => {
            return Err(invalid(
                "format".into(),
                format!("missing: a design run's result.json says `{RESULT_FORMAT}`"),
            ))
        }
    }
    // The typed read from the text, so that errors carry line and column.
    crate::problem::read_object(&text).map_err(|e| invalid(e.path, e.reason))
}

/// Rebuilds what `result.json` leaves out of a finished run — the
/// verification slews' histories, the figures' limit marks, the circular
/// and designed pairs — from `problem` and each case's laws, gains and
/// shaper: the same slews the run verified, so the report drawn from it is
/// the one the run wrote. The problem must be the run's (same hash).
pub fn restore_report_data(problem: &ProblemSpec, r: &mut DesignResult) -> Result<(), DesignError> {
    let hash = problem_hash(problem);
    if hash != r.problem_hash {
        return Err(DesignError::BadResult(format!(
            "the result is of problem `{}` (hash {}), not of this problem file (hash {hash}): \
             the problem changed since the run, or it is another problem's result",
            r.problem, r.problem_hash
        )));
    }
    let design = problem.design.as_ref().ok_or(DesignError::NoDesign)?;
    let study = Study::new(problem)?;
    let dp =
        SlewDesign::new(&study, GearVariables::Hyperbolic, 1.0).ok_or(DesignError::NoDesign)?;
    let (circular, noncircular) = (study.circular(), study.noncircular());
    // The outputs first: G's shape is checked against them.
    if r.outputs != circular.output_labels() {
        return Err(DesignError::BadResult(format!(
            "outputs: {:?} are not this plant's outputs {:?}",
            r.outputs,
            circular.output_labels()
        )));
    }
    check_result_shape(r, circular.joints(), design.robust.is_some())?;
    // What the report prints from the problem must be the problem's.
    if r.problem != problem.name {
        return Err(DesignError::BadResult(format!(
            "problem: `{}` is not this problem's name `{}`",
            r.problem, problem.name
        )));
    }
    // Only what `design` writes: another setting would be a result of
    // another build (or an edited one), and could make the slews run for
    // ever.
    // The step limit is the default's or the problem's larger one (a run
    // before session 24 verified with the default's; the slews it
    // verified completed within it, so they are the same slews).
    let build = DesignOptions::new(PathBuf::new());
    let verify = build.verification_for(problem);
    let same_but_limit = SimSettings {
        max_steps: verify.max_steps,
        ..r.settings.verification.clone()
    } == verify;
    let limit = r.settings.verification.max_steps;
    if !(same_but_limit && (limit == build.verify.max_steps || limit == verify.max_steps)) {
        let show = |s: &SimSettings| {
            format!(
                "{:?}, rtol {:e}, atol {:e}, max_steps {}, {} samples a step",
                s.integrator, s.rtol, s.atol, s.max_steps, s.samples_per_step
            )
        };
        return Err(DesignError::BadResult(format!(
            "settings.verification: {} is not what this build verifies with ({}; or max_steps \
             {} as before session 24)",
            show(&r.settings.verification),
            show(&verify),
            build.verify.max_steps
        )));
    }
    let verify = r.settings.verification.clone();
    // Valid settings always; this build's own when this build wrote the
    // file (another version's defaults may differ, and report never
    // optimises).
    if let Err(e) = r.settings.optimiser.clone().validated() {
        return Err(DesignError::BadResult(format!("settings.optimiser: {e}")));
    }
    let build = build.optimiser;
    if r.crate_version == env!("CARGO_PKG_VERSION") && r.settings.optimiser != build {
        return Err(DesignError::BadResult(format!(
            "settings.optimiser: {:?} is not what this build (slewgear {}) optimises with \
             ({build:?})",
            r.settings.optimiser,
            env!("CARGO_PKG_VERSION")
        )));
    }
    let (s, want) = (&r.settings.simulation, &problem.simulation);
    let choice = &r.settings.integrator;
    if s.integrator != choice.chosen || s.samples_per_step != choice.chosen.samples_per_step() {
        return Err(DesignError::BadResult(format!(
            "settings.simulation: {} with {} samples a step is not the integrator chosen \
             (settings.integrator.chosen: {})",
            s.integrator.name(),
            s.samples_per_step,
            choice.chosen.name()
        )));
    }
    if choice.measured != (want.integrator == IntegratorSpec::Auto) {
        return Err(DesignError::BadResult(format!(
            "settings.integrator.measured: {}, where the problem's simulation.integrator is {:?}",
            choice.measured, want.integrator
        )));
    }
    if s.rtol != want.rtol || s.atol != want.atol || s.max_steps != want.max_steps {
        return Err(DesignError::BadResult(format!(
            "settings.simulation: rtol {:e}, atol {:e}, max_steps {} are not the problem's \
             simulation section's ({:e}, {:e}, {})",
            s.rtol, s.atol, s.max_steps, want.rtol, want.atol, want.max_steps
        )));
    }
    // Compared as written (NaN is null in JSON, and compares equal there).
    if r.timing.threads == 0 {
        return Err(DesignError::BadResult(
            "timing.threads: 0 (a run has at least one)".into(),
        ));
    }
    let mut histories = Vec::new();
    let mut design_gears = Vec::new();
    for (i, c) in r.cases.iter().enumerate() {
        let spec = DesignFileSpec {
            format: None,
            problem: problem.name.clone(),
            laws: c.laws.clone(),
            gains: c.gains.clone(),
            unconverged: Vec::new(),
        };
        // Checked as a design file would be (shapes, laws within the
        // problem's rules), then built on the base the run used.
        let (_, g) = study.apply_design(&spec).map_err(|e| match e {
            StudyError::Invalid(errs) => DesignError::BadResult(
                errs.iter()
                    .map(|f| format!("cases[{i}].{}: {}", f.path, f.reason))
                    .collect::<Vec<_>>()
                    .join("; "),
            ),
            e => DesignError::BadResult(format!("cases[{i}]: {e}")),
        })?;
        check_account(&study, i, c)?;
        let laws: Vec<Law> = c.laws.iter().map(crate::gear::law_from_spec).collect();
        let base = if c.circular { &circular } else { &noncircular };
        let mut plant = base.with_laws(&laws);
        if let Some(shaper) = &c.shaper {
            shaper
                .check()
                .map_err(|e| DesignError::BadResult(format!("cases[{i}].shaper: {e}")))?;
            plant = plant.with_shaper(shaper.clone());
        }
        let pe = dp
            .evaluate_with(
                &plant,
                &g,
                None,
                TimeMaxima::Peaks,
                Some(&verify),
                Record::Histories,
            )
            .map_err(|e| {
                DesignError::BadResult(format!(
                    "cases[{i}]: its verification slew fails with this build ({e})"
                ))
            })?;
        // The figures must show the slew the tables describe: the same
        // metrics to the last bit (serialised: NaN compares as null).
        let same = json(&pe.outcome.metrics) == json(&c.metrics);
        if !same {
            return Err(DesignError::BadResult(format!(
                "cases[{i}].metrics: the case's slew does not reproduce with this build \
                 (written by slewgear {}, or edited): run `design` again",
                r.crate_version
            )));
        }
        // What follows from the slew must be what the file says: the
        // objective, and (on the nominal plant, cases 1–5) the constraints
        // and feasibility; case 6 is judged on its scenarios.
        let objective = weighted_objective(&dp.weights, &pe.outcome.metrics);
        let gears: Vec<GearReport> = plant.gears().iter().map(|g| g.check()).collect();
        let circular_laws = laws.iter().all(|l| matches!(l, Law::Constant { .. }));
        let mut derived = vec![
            ("objective", json(&objective) == json(&c.objective)),
            ("gears", json(&gears) == json(&c.gears)),
            // Prices are priced with the scoring slews' case-1 objective,
            // which the file does not hold: `check_prices` held them to
            // their multipliers and to one such objective for the run.
            (
                "prices",
                c.prices
                    .iter()
                    .all(|p| pe.constraints.iter().any(|q| q.name == p.constraint)),
            ),
            ("circular", circular_laws == c.circular),
        ];
        if c.id != 6 {
            let feasible = pe.constraints.iter().all(|k| k.satisfied);
            derived.push(("constraints", json(&pe.constraints) == json(&c.constraints)));
            derived.push(("feasible", feasible == c.feasible));
            derived.push((
                "max_real_eigenvalue",
                json(&pe.max_real_eig) == json(&c.max_real_eigenvalue),
            ));
        }
        if let Some((field, _)) = derived.iter().find(|(_, ok)| !ok) {
            return Err(DesignError::BadResult(format!(
                "cases[{i}].{field}: does not follow from the case's laws, gains and slew (edited?): run `design` again"
            )));
        }
        histories.push(pe.outcome.histories);
        if c.id == 4 {
            design_gears = plant.gears().into_iter().cloned().collect();
        }
    }
    // After the objectives and constraints were found to follow from the
    // slews: an edited one is named as that, not as its prices.
    check_prices(r)?;
    for (field, ok) in [
        (
            "comparison",
            json(&Comparison::of(&r.cases)) == json(&r.comparison),
        ),
        (
            "verdict",
            json(&RunVerdict::of(&r.cases, verify.rtol)) == json(&r.verdict),
        ),
        ("verified", r.verified == r.cases[3].feasible),
    ] {
        if !ok {
            return Err(DesignError::BadResult(format!(
                "{field}: does not follow from the cases (edited?): run `design` again"
            )));
        }
    }
    r.histories = histories;
    r.marks = (0..circular.joints())
        .map(|j| circular.marks(j, Some(design.constraints.max_residual_tip_m)))
        .collect();
    r.circular_gears = circular.gears().into_iter().cloned().collect();
    r.design_gears = design_gears;
    Ok(())
}

/// Writes `result.json` and the standalone `design.json` (atomically)
/// and removes the checkpoint.
pub fn write_result(result: &DesignResult, dir: &Path) -> Result<(), DesignError> {
    let text = serde_json::to_string_pretty(result).map_err(std::io::Error::other)?;
    write_atomic(&dir.join("result.json"), text.as_bytes())?;
    let design = DesignFileSpec {
        format: Some(crate::problem::DESIGN_FORMAT.into()),
        ..result.design.clone()
    };
    let text = serde_json::to_string_pretty(&design).map_err(std::io::Error::other)?;
    write_atomic(&dir.join("design.json"), text.as_bytes())?;
    if let Some(c6) = result.cases.iter().find(|c| c.id == 6) {
        let robust = DesignFileSpec {
            laws: c6.laws.clone(),
            gains: c6.gains.clone(),
            ..design
        };
        let text = serde_json::to_string_pretty(&robust).map_err(std::io::Error::other)?;
        write_atomic(&dir.join("design_robust.json"), text.as_bytes())?;
    }
    let ck = dir.join("checkpoint.json");
    if ck.exists() {
        std::fs::remove_file(&ck)
            .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", ck.display())))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scripted case for [`refine`]: x holds the back-offs it was
    /// optimised under and its round, and the verification's g is
    /// `g(round, back-offs)`.
    struct Scripted {
        backoff: Vec<f64>,
        g: fn(usize, &[f64]) -> Vec<f64>,
    }

    fn optimum(x: Vec<f64>) -> OptResult {
        let mut r = OptResult::failed(x, 1, 0.0);
        (r.status, r.max_violation, r.iterations, r.f) = (Status::Converged, 0.0, 1, 0.0);
        r
    }

    fn ended(status: Status, f: f64) -> OptResult {
        let mut r = OptResult::failed(vec![0.0], 7, 0.0);
        (r.status, r.f, r.max_violation) = (status, f, 0.0);
        r
    }

    /// Case 4's second start (from case 3's ratio) is one start more in
    /// its account: kept when it won, the first run's pick otherwise, and
    /// the starts at the kept one's objective counted among all of them.
    #[test]
    fn a_second_start_of_case_4_is_one_start_more() {
        let first = Agreement {
            at_best: 2,
            ends: vec![
                StartEnd::of(&ended(Status::Converged, 0.5), false),
                StartEnd::of(&ended(Status::Converged, 0.4), true),
                StartEnd::of(&ended(Status::Stalled, 0.3), false),
                StartEnd::of(&ended(Status::Converged, 0.4002), false),
            ],
        };
        let (r4a, r4b) = (
            ended(Status::Converged, 0.4),
            ended(Status::Converged, 0.35),
        );
        let won = with_second_start(&first, &r4a, &r4b, true);
        assert_eq!(won.ends.len(), 5);
        assert_eq!(won.ends.iter().filter(|e| e.kept).count(), 1);
        assert!(won.ends[4].kept && won.at_best == 1);
        let lost = with_second_start(&first, &r4a, &ended(Status::Converged, 0.4001), false);
        assert!(lost.ends[1].kept && !lost.ends[4].kept);
        assert_eq!(lost.at_best, 3);
        // A single first start counts its own result.
        let single = Agreement {
            at_best: 1,
            ends: Vec::new(),
        };
        let two = with_second_start(&single, &ended(Status::Stalled, 0.6), &r4b, true);
        assert_eq!((two.ends.len(), two.at_best), (2, 1));
        assert!(!two.ends[0].kept && two.ends[1].kept);
    }

    impl Refinable for Scripted {
        fn backoff(&mut self) -> &mut Vec<f64> {
            &mut self.backoff
        }
        fn verify(&mut self, x: &[f64]) -> Result<Vec<f64>, DesignError> {
            let n = self.backoff.len();
            Ok((self.g)(x[n] as usize, &x[..n]))
        }
        fn reoptimise(&mut self, round: usize, _: &OptResult) -> Result<OptResult, DesignError> {
            let mut x = self.backoff.clone();
            x.push(round as f64);
            Ok(optimum(x))
        }
    }

    #[test]
    fn a_constraint_violated_again_is_no_longer_loosened() {
        // A KS gap of 0.02 that moves by ±4e-4 from round to round: raised
        // by its excess plus 2e-4, the back-off leaves 1e-3 of slack a
        // round later (above the loosening tolerance), and loosened it is
        // violated again — for ever under a rule that loosens every time.
        // The second violation stops the loosening, with twice the
        // margin, and the rounds end on a verified optimum.
        let mut case = Scripted {
            backoff: vec![0.0],
            g: |round, b| {
                let wobble = if round % 2 == 0 { 4e-4 } else { -4e-4 };
                vec![0.02 + wobble - b[0]]
            },
        };
        let (r, rounds) = refine(&mut case, optimum(vec![0.0, 0.0]), 1e-6).unwrap();
        assert!(rounds < REFINEMENTS, "{rounds} rounds");
        let g = case.verify(&r.x).unwrap();
        assert!(g[0] <= 0.0, "the optimum kept fails by {}", g[0]);
        assert!(
            g[0] > -4.0 * SLACK_TOLERANCE,
            "the back-off ran away: g = {}",
            g[0]
        );
        // Every round's cost is counted.
        assert_eq!(r.iterations, rounds + 1);
    }

    #[test]
    fn a_last_optimum_that_fails_verification_gives_way_to_the_last_that_passed() {
        // Violated once (g = 0.1), then 1e-3 of slack whatever the
        // back-off, so it is loosened every round and every round changes
        // a back-off; the eighth optimum, which no round verifies, fails.
        let mut case = Scripted {
            backoff: vec![0.0],
            g: |round, _| match round {
                0 => vec![0.1],
                REFINEMENTS => vec![1e-5],
                _ => vec![-1e-3],
            },
        };
        let (r, rounds) = refine(&mut case, optimum(vec![0.0, 0.0]), 1e-6).unwrap();
        assert_eq!(
            rounds,
            REFINEMENTS - 1,
            "the seventh round's optimum stands"
        );
        assert_eq!(r.x[1] as usize, REFINEMENTS - 1, "{:?}", r.x);
        assert_eq!(case.backoff[..], r.x[..1], "its back-offs are restored");
        assert_eq!(r.iterations, REFINEMENTS + 1, "every round's cost");
    }

    fn interrupted() -> DesignError {
        DesignError::Interrupted {
            iterations: 3,
            checkpoint: "ck".into(),
        }
    }

    #[test]
    fn verification_takes_a_problems_larger_step_limit_only() {
        let mut p = crate::problem::load(Path::new("problems/one_beam.json")).unwrap();
        let opts = DesignOptions::new(PathBuf::new());
        assert_eq!(opts.verification_for(&p), opts.verify);
        p.simulation.max_steps = 3_000_000;
        let v = opts.verification_for(&p);
        assert_eq!(v.max_steps, 3_000_000);
        assert_eq!(
            SimSettings {
                max_steps: opts.verify.max_steps,
                ..v
            },
            opts.verify
        );
        p.simulation.max_steps = 1000;
        assert_eq!(opts.verification_for(&p), opts.verify);
    }

    #[test]
    fn a_kkt_residual_reads_back_to_the_same_sentence() {
        // inf is written as null, and null reads back as NaN.
        assert_eq!(crate::num::sci(f64::INFINITY), crate::num::sci(f64::NAN));
        let text = serde_json::to_string(&f64::INFINITY).unwrap();
        let back: f64 =
            crate::num::f64_or_nan(&mut serde_json::Deserializer::from_str(&text)).unwrap();
        assert_eq!(crate::num::sci(back), crate::num::sci(f64::INFINITY));
        assert_eq!(crate::num::sci(1.9e-3), "1.90e-3");
    }

    #[test]
    fn concurrent_failures_report_the_same_error_whichever_came_first() {
        let bad = || DesignError::BadCheckpoint("bad".into());
        let failed = || DesignError::Failed("failed".into());
        for (a, b) in [(bad(), failed()), (failed(), bad())] {
            assert!(matches!(a.first_of(b), DesignError::BadCheckpoint(_)));
        }
        for (a, b) in [(interrupted(), failed()), (failed(), interrupted())] {
            assert!(matches!(a.first_of(b), DesignError::Failed(_)));
        }
        let all = all_or_first_error::<()>(vec![Err(interrupted()), Err(failed()), Err(bad())]);
        assert!(matches!(all, Err(DesignError::BadCheckpoint(_))));
        let ok = all_or_first_error(vec![Ok(1), Ok(2)]).unwrap();
        assert_eq!(ok, vec![1, 2]);
    }

    #[test]
    fn a_panic_raises_the_abort_flag() {
        let flag = AtomicBool::new(false);
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let _guard = AbortOnPanic(&flag);
            panic!("an optimisation panicked");
        }));
        assert!(r.is_err());
        assert!(flag.load(Ordering::SeqCst));
        let calm = AtomicBool::new(false);
        drop(AbortOnPanic(&calm));
        assert!(!calm.load(Ordering::SeqCst));
    }
}
