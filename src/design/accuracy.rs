//! The integrator of a design run's scoring slews (MODEL.md §6): with
//! `simulation.integrator = auto`, each candidate pair is run at the
//! problem's tolerances on the run's two starting designs (the circular
//! plant and the problem's law, both with G₀) and compared with a tight
//! reference; the cheapest candidate (by its counted work, so the choice
//! is deterministic: see [`IntegratorTrial::work`]) whose objective and
//! scaled constraints are within [`SCORING_ACCURACY`] of the reference is
//! kept; if none is, the most accurate one.

use super::problem::{evaluate_point, PointEvaluation, Record};
use crate::problem::{ConstraintSpec, IntegratorSpec, TimeMaxima};
use crate::sim::integrator::Method;
use crate::sim::SimSettings;
use crate::study::{Plant, Study};
use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The accuracy the scoring slews need: a tenth of the 1e-3 within which
/// a constraint counts as active and below the 6e-4 verification slack, as
/// a relative error of the objective and an absolute error of the scaled
/// (O(1)) constraints.
pub const SCORING_ACCURACY: f64 = 1e-4;

/// The scoring settings of a case optimised in `form`: the study's (the
/// problem's integrator, or the one `auto` chose), except that with `auto`
/// the candidate-peak form scores with [`peaks_method`] of the choice.
pub fn for_form(study: &Study, form: TimeMaxima) -> SimSettings {
    let s = study.settings().clone();
    if study.problem().simulation.integrator == IntegratorSpec::Auto
        && matches!(
            form,
            TimeMaxima::Peaks | TimeMaxima::Both | TimeMaxima::PeaksThenKs
        )
    {
        let m = peaks_method(s.integrator);
        return s.with_method(m);
    }
    s
}

/// The integrator of `auto`'s candidate-peak form when `chosen` is the
/// measured choice: DOPRI5 in place of DOP853. That form reads its
/// windowed maxima at the candidate samples of the frozen step sequence,
/// and on DOP853's three times longer steps (8 samples each) the
/// optimiser crawled: one_beam's case 4 took 34 405 slews in that form
/// against 2 457 with DOPRI5 (the KS form: 833 and 813). lawson5 samples
/// 16 times a period of the fastest mode however long its steps, and
/// keeps its samples on a replay: it stays.
pub fn peaks_method(chosen: Method) -> Method {
    match chosen {
        Method::Dop853 => Method::Dopri5,
        m => m,
    }
}

/// The candidates, cheapest per step first.
pub(crate) const CANDIDATES: [Method; 3] = [Method::Dopri5, Method::Dop853, Method::Lawson5];
/// The Runge–Kutta candidates: those of results written before lawson5
/// was one, and those a design run's preflight runs (they run wherever
/// the reference does).
pub(crate) const CANDIDATES_BEFORE_LAWSON5: [Method; 2] = [Method::Dopri5, Method::Dop853];

/// The work of a sample or right-hand-side evaluation of lawson5 in units
/// of a Runge–Kutta pair's, halved (so work stays an integer): measured on
/// the benches' slews (`benches/slew.rs`, rtol 1e-7), lawson5's time per
/// evaluation-plus-sample is 2.5× DOPRI5's and DOP853's at 3 modes, 2.6×
/// at 6, 4.2× at 12 and 1.5× on the two beam (its per-step exponentials
/// and the map of every sample through the linear part). 2.5 ranks the
/// three as their times do on all four (3 modes: lawson5 1.49 ms, DOP853
/// 1.84, DOPRI5 1.93; 6: 7.1, 10.3, 9.3; 12: 55, 23, 48; two beam: 19,
/// 41, 38).
pub const LAWSON5_WORK_HALVES: u64 = 5;

/// One candidate's measurement.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct IntegratorTrial {
    pub method: Method,
    /// Right-hand-side evaluations over the probe slews.
    pub evaluations: usize,
    /// Dense samples over the probe slews (absent from results written
    /// before they were counted, and from a failed trial's).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub samples: usize,
    /// Why the candidate could not run a probe slew, where it could not
    /// (its counts and errors are then 0 and it does not meet the
    /// accuracy).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// Largest relative error of the objective over the probes.
    pub objective_error: f64,
    /// Largest absolute error of a scaled constraint over the probes.
    pub constraint_error: f64,
    pub meets_accuracy: bool,
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

impl IntegratorTrial {
    /// Whether it could not run a probe slew.
    pub fn failed(&self) -> bool {
        self.reason.is_some()
    }

    /// The trial's work, in halves of a Runge–Kutta pair's evaluation:
    /// every right-hand-side evaluation and every dense sample (each maps
    /// the state and feeds the metrics) counts one, lawson5's
    /// [`LAWSON5_WORK_HALVES`]/2.
    pub fn work(&self) -> u64 {
        let per = match self.method {
            Method::Lawson5 => LAWSON5_WORK_HALVES,
            Method::Dopri5 | Method::Dop853 => 2,
        };
        (self.evaluations as u64)
            .saturating_add(self.samples as u64)
            .saturating_mul(per)
    }
}

/// What a design run chose, and why.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct IntegratorChoice {
    pub chosen: Method,
    /// `auto` measured the candidates; otherwise the problem named one.
    pub measured: bool,
    pub accuracy: f64,
    pub reference: SimSettings,
    pub trials: Vec<IntegratorTrial>,
    /// The integrator of the candidate-peak form's scoring slews (see
    /// [`for_form`]).
    pub peaks_form: Method,
}

/// The reference: DOP853 four decades tighter than the scoring rtol (at
/// most 1e-11), 8 samples per step for the maxima.
pub(crate) fn reference_settings(scoring: &SimSettings) -> SimSettings {
    let rtol = (scoring.rtol * 1e-4).clamp(1e-13, 1e-11);
    SimSettings {
        integrator: Method::Dop853,
        rtol,
        atol: scoring.atol * rtol / scoring.rtol,
        samples_per_step: 8,
        ..scoring.clone()
    }
}

/// Measures the candidates on `probes` and returns the choice. `scoring`
/// is the problem's settings (its tolerances are kept).
pub fn choose(
    study: &Study,
    probes: &[(Plant, DMatrix<f64>)],
    weights: &BTreeMap<crate::problem::Metric, f64>,
    limits: &ConstraintSpec,
) -> Result<IntegratorChoice, crate::opt::EvalError> {
    let scoring = study.settings().clone();
    let reference = reference_settings(&scoring);
    let eval = |plant: &Plant, g: &DMatrix<f64>, s: &SimSettings| -> Result<PointEvaluation, _> {
        evaluate_point(
            study,
            plant,
            g,
            weights,
            limits,
            1.0,
            None,
            TimeMaxima::Peaks,
            Some(s),
            Record::Scoring,
        )
    };
    // Every slew of the measurement is independent: the references and
    // each candidate on each probe run side by side, and are read below
    // in order (the same choice for any thread count).
    let refs = probes
        .par_iter()
        .map(|(p, g)| eval(p, g, &reference))
        .collect::<Vec<_>>()
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    let settings: Vec<SimSettings> = CANDIDATES.iter().map(|&m| scoring.with_method(m)).collect();
    let pairs: Vec<(&SimSettings, &(Plant, DMatrix<f64>))> = settings
        .iter()
        .flat_map(|s| probes.iter().map(move |pg| (s, pg)))
        .collect();
    let runs: Vec<Result<PointEvaluation, _>> =
        pairs.par_iter().map(|(s, (p, g))| eval(p, g, s)).collect();
    let mut runs = runs.into_iter();
    let mut trials = Vec::new();
    for method in CANDIDATES {
        let (mut evaluations, mut samples, mut fe, mut ce) = (0, 0, 0.0f64, 0.0f64);
        let mut reason = None;
        let of_method: Vec<_> = runs.by_ref().take(probes.len()).collect();
        for (run, r) in of_method.into_iter().zip(&refs) {
            // The Runge–Kutta pairs run wherever the reference does;
            // lawson5 (its step capped on a fast real pole) may not, and
            // is then no candidate.
            let e = match run {
                Ok(e) => e,
                Err(e) if method == Method::Lawson5 => {
                    reason = Some(e.to_string());
                    break;
                }
                Err(e) => return Err(e),
            };
            evaluations += e.outcome.metrics.evaluations;
            samples += e.outcome.metrics.samples;
            fe = fe.max((e.objective - r.objective).abs() / r.objective.abs().max(1e-300));
            for (a, b) in e.constraints.iter().zip(&r.constraints) {
                ce = ce.max((a.g - b.g).abs());
            }
        }
        let failed = reason.is_some();
        if failed {
            (evaluations, samples, fe, ce) = (0, 0, 0.0, 0.0);
        }
        trials.push(IntegratorTrial {
            method,
            evaluations,
            samples,
            reason,
            objective_error: fe,
            constraint_error: ce,
            meets_accuracy: !failed && fe <= SCORING_ACCURACY && ce <= SCORING_ACCURACY,
        });
    }
    let chosen = cheapest_accurate(&trials);
    Ok(IntegratorChoice {
        chosen,
        measured: true,
        accuracy: SCORING_ACCURACY,
        reference,
        trials,
        peaks_form: peaks_method(chosen),
    })
}

/// The cheapest trial within the accuracy, else the most accurate one
/// that ran.
fn cheapest_accurate(trials: &[IntegratorTrial]) -> Method {
    let error = |t: &IntegratorTrial| t.objective_error.max(t.constraint_error);
    trials
        .iter()
        .filter(|t| t.meets_accuracy)
        .min_by_key(|t| t.work())
        .or_else(|| {
            trials
                .iter()
                .filter(|t| !t.failed())
                .min_by(|a, b| error(a).total_cmp(&error(b)))
        })
        .map_or(Method::Dop853, |t| t.method)
}

impl IntegratorChoice {
    /// Whether a choice read back from a result is one a run makes: this
    /// build's accuracy, the candidates (the two of results written before
    /// lawson5 was one, with no samples counted), counts a run can reach,
    /// each trial's verdict its errors', a failed trial only lawson5's
    /// (no work, no error, its reason), the choice the rule's, the
    /// candidate-peak form's integrator the choice's, a reference that can
    /// be run. (A result with the accuracy edited to 1e308 was reported as
    /// "the cheaper one within 1e308".)
    pub fn check(&self) -> Result<(), String> {
        if self.accuracy != SCORING_ACCURACY {
            return Err(format!(
                "accuracy: {} is not the scoring accuracy {SCORING_ACCURACY:e}",
                crate::num::show(self.accuracy)
            ));
        }
        let r = &self.reference;
        if !(r.rtol > 0.0 && r.rtol < 1.0 && r.atol > 0.0 && r.atol.is_finite())
            || r.samples_per_step == 0
            || r.max_steps == 0
        {
            return Err("reference: not settings a slew runs with".into());
        }
        if !self.measured {
            return if self.trials.is_empty() && self.peaks_form == self.chosen {
                Ok(())
            } else {
                Err("trials: an integrator the problem names is not measured".into())
            };
        }
        let methods: Vec<Method> = self.trials.iter().map(|t| t.method).collect();
        // Results written before lawson5 was a candidate counted no
        // samples; since, every trial that ran counts them.
        let before = methods == CANDIDATES_BEFORE_LAWSON5;
        if methods != CANDIDATES && !before {
            return Err(format!(
                "trials: {methods:?}, a run measures {CANDIDATES:?}"
            ));
        }
        for (i, t) in self.trials.iter().enumerate() {
            let (ev, sa) = (
                format!("trials[{i}].evaluations"),
                format!("trials[{i}].samples"),
            );
            crate::opt::counts_within(&[(ev.as_str(), t.evaluations), (sa.as_str(), t.samples)])?;
            if before && (t.samples > 0 || t.failed()) {
                return Err(format!(
                    "trials[{i}]: samples or a failure in a two-candidate measurement \
                     (written before lawson5 was a candidate, which counted neither)"
                ));
            }
            if !before && !t.failed() && (t.samples == 0 || t.evaluations == 0) {
                return Err(format!(
                    "trials[{i}]: a trial that ran counts its evaluations and samples"
                ));
            }
            let (fe, ce) = (t.objective_error, t.constraint_error);
            if !(fe >= 0.0 && fe.is_finite() && ce >= 0.0 && ce.is_finite()) {
                return Err(format!(
                    "trials[{i}]: errors must be finite and non-negative"
                ));
            }
            if t.failed()
                && (t.method != Method::Lawson5
                    || t.evaluations > 0
                    || t.samples > 0
                    || t.objective_error != 0.0
                    || t.constraint_error != 0.0)
            {
                return Err(format!(
                    "trials[{i}].reason: only lawson5 may have failed a probe, and then counts no \
                     work and no error"
                ));
            }
            let meets = !t.failed() && fe <= SCORING_ACCURACY && ce <= SCORING_ACCURACY;
            if t.meets_accuracy != meets {
                return Err(format!(
                    "trials[{i}].meets_accuracy: {} against errors {} and {}",
                    t.meets_accuracy,
                    crate::num::show(fe),
                    crate::num::show(ce)
                ));
            }
        }
        if self.chosen != cheapest_accurate(&self.trials) {
            return Err(format!(
                "chosen: {:?} is not the cheapest trial within the accuracy",
                self.chosen
            ));
        }
        // (Results before lawson5 was a candidate scored that form with
        // DOPRI5 whatever the choice.)
        let peaks = if !before {
            peaks_method(self.chosen)
        } else {
            Method::Dopri5
        };
        if self.peaks_form != peaks {
            return Err(format!(
                "peaks_form: {:?}, where a run choosing {:?} scores that form with {peaks:?}",
                self.peaks_form, self.chosen
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(method: Method, evaluations: usize, samples: usize, error: f64) -> IntegratorTrial {
        IntegratorTrial {
            method,
            evaluations,
            samples,
            reason: None,
            objective_error: error,
            constraint_error: 0.0,
            meets_accuracy: error <= SCORING_ACCURACY,
        }
    }

    fn choice(trials: Vec<IntegratorTrial>) -> IntegratorChoice {
        let chosen = cheapest_accurate(&trials);
        IntegratorChoice {
            chosen,
            measured: true,
            accuracy: SCORING_ACCURACY,
            reference: SimSettings::default(),
            trials,
            peaks_form: peaks_method(chosen),
        }
    }

    /// lawson5's evaluations and samples weigh 2.5 of a pair's: at the
    /// benches' 3-mode counts it is the cheapest, at 12 modes' DOP853 is
    /// (their measured times rank the same way).
    #[test]
    fn the_choice_ranks_by_weighted_work() {
        let three = [
            trial(Method::Dopri5, 21_249, 12_536, 1e-5),
            trial(Method::Dop853, 22_540, 9_104, 1e-5),
            trial(Method::Lawson5, 5_023, 5_402, 1e-5),
        ];
        assert_eq!(cheapest_accurate(&three), Method::Lawson5);
        let twelve = [
            trial(Method::Dopri5, 270_561, 149_920, 1e-5),
            trial(Method::Dop853, 129_542, 58_064, 1e-5),
            trial(Method::Lawson5, 13_501, 97_464, 1e-5),
        ];
        assert_eq!(cheapest_accurate(&twelve), Method::Dop853);
        // Work only among the accurate ones; none accurate: the most
        // accurate that ran.
        let mut off = three.clone();
        off[2] = trial(Method::Lawson5, 5_023, 5_402, 2e-4);
        assert_eq!(cheapest_accurate(&off), Method::Dop853);
        let mut none = [
            trial(Method::Dopri5, 1, 1, 3e-4),
            trial(Method::Dop853, 1, 1, 2e-4),
            trial(Method::Lawson5, 0, 0, 0.0),
        ];
        none[2].reason = Some("the step limit".into());
        none[2].meets_accuracy = false;
        assert_eq!(cheapest_accurate(&none), Method::Dop853);
    }

    #[test]
    fn a_choice_read_back_must_be_one_a_run_makes() {
        let good = choice(vec![
            trial(Method::Dopri5, 21_249, 12_536, 1e-5),
            trial(Method::Dop853, 22_540, 9_104, 1e-5),
            trial(Method::Lawson5, 5_023, 5_402, 1e-5),
        ]);
        assert_eq!(good.check(), Ok(()));
        assert_eq!(good.peaks_form, Method::Lawson5);
        let mut peaks = good.clone();
        peaks.peaks_form = Method::Dopri5;
        assert!(peaks.check().unwrap_err().starts_with("peaks_form"));
        // A failed trial counts no work, and only lawson5 may fail.
        let mut failed = good.clone();
        failed.trials[0].reason = Some("the step limit".into());
        failed.trials[0].meets_accuracy = false;
        assert!(failed.check().unwrap_err().contains("failed"));
        // Counts no run reaches are refused, not summed past u64.
        let mut huge = good.clone();
        huge.trials[1].evaluations = usize::MAX;
        huge.trials[1].samples = 1;
        assert!(huge.check().unwrap_err().contains("trials[1].evaluations"));
        // A trial that ran counts samples (only results from before
        // lawson5 was a candidate have none).
        let mut unsampled = good.clone();
        unsampled.trials[2].samples = 0;
        assert!(unsampled.check().unwrap_err().contains("trials[2]"));
        // A result from before lawson5 was a candidate: two trials ranked
        // by evaluations (no samples), the peaks form DOPRI5.
        let mut before = choice(vec![
            trial(Method::Dopri5, 43_794, 0, 4e-4),
            trial(Method::Dop853, 46_297, 0, 5e-5),
        ]);
        before.peaks_form = Method::Dopri5;
        assert_eq!(before.check(), Ok(()));
        assert_eq!(before.chosen, Method::Dop853);
    }
}
