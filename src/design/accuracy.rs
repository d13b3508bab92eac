//! The integrator of a design run's scoring slews (MODEL.md §6): with
//! `simulation.integrator = auto`, each candidate pair is run at the
//! problem's tolerances on the run's two starting designs (the circular
//! plant and the problem's law, both with G₀) and compared with a tight
//! reference; the cheapest candidate (by right-hand-side evaluations, so
//! the choice is deterministic) whose objective and scaled constraints are
//! within [`SCORING_ACCURACY`] of the reference is kept; if none is, the
//! most accurate one.

use super::problem::{evaluate_point, PointEvaluation, Record};
use crate::problem::{ConstraintSpec, IntegratorSpec, TimeMaxima};
use crate::sim::integrator::Method;
use crate::sim::SimSettings;
use crate::study::{Plant, Study};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The accuracy the scoring slews need: a tenth of the 1e-3 within which
/// a constraint counts as active and below the 6e-4 verification slack, as
/// a relative error of the objective and an absolute error of the scaled
/// (O(1)) constraints.
pub const SCORING_ACCURACY: f64 = 1e-4;

/// The scoring settings of a case optimised in `form`: the study's (the
/// problem's integrator, or the one `auto` chose), except that with `auto`
/// the candidate-peak form scores with DOPRI5. Its windowed maxima are read
/// at the candidate samples of the frozen step sequence, and on DOP853's
/// three times longer steps the optimiser crawled: one_beam's case 4 took
/// 34 405 slews in that form against 2 457 with DOPRI5 (the KS form: 833
/// and 813, DOP853 the faster per slew).
pub fn for_form(study: &Study, form: TimeMaxima) -> SimSettings {
    let s = study.settings().clone();
    if study.problem().simulation.integrator == IntegratorSpec::Auto
        && matches!(
            form,
            TimeMaxima::Peaks | TimeMaxima::Both | TimeMaxima::PeaksThenKs
        )
    {
        return s.with_method(Method::Dopri5);
    }
    s
}

/// The candidates, cheapest per step first.
pub(crate) const CANDIDATES: [Method; 2] = [Method::Dopri5, Method::Dop853];

/// One candidate's measurement.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct IntegratorTrial {
    pub method: Method,
    /// Right-hand-side evaluations over the probe slews.
    pub evaluations: usize,
    /// Largest relative error of the objective over the probes.
    pub objective_error: f64,
    /// Largest absolute error of a scaled constraint over the probes.
    pub constraint_error: f64,
    pub meets_accuracy: bool,
}

/// What a design run chose, and why.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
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
    let refs = probes
        .iter()
        .map(|(p, g)| eval(p, g, &reference))
        .collect::<Result<Vec<_>, _>>()?;
    let mut trials = Vec::new();
    for method in CANDIDATES {
        let s = scoring.with_method(method);
        let (mut evaluations, mut fe, mut ce) = (0, 0.0f64, 0.0f64);
        for ((p, g), r) in probes.iter().zip(&refs) {
            let e = eval(p, g, &s)?;
            evaluations += e.outcome.metrics.evaluations;
            fe = fe.max((e.objective - r.objective).abs() / r.objective.abs().max(1e-300));
            for (a, b) in e.constraints.iter().zip(&r.constraints) {
                ce = ce.max((a.g - b.g).abs());
            }
        }
        trials.push(IntegratorTrial {
            method,
            evaluations,
            objective_error: fe,
            constraint_error: ce,
            meets_accuracy: fe <= SCORING_ACCURACY && ce <= SCORING_ACCURACY,
        });
    }
    let chosen = cheapest_accurate(&trials);
    Ok(IntegratorChoice {
        chosen,
        measured: true,
        accuracy: SCORING_ACCURACY,
        reference,
        trials,
        peaks_form: Method::Dopri5,
    })
}

/// The cheapest trial within the accuracy, else the most accurate one.
fn cheapest_accurate(trials: &[IntegratorTrial]) -> Method {
    let error = |t: &IntegratorTrial| t.objective_error.max(t.constraint_error);
    trials
        .iter()
        .filter(|t| t.meets_accuracy)
        .min_by_key(|t| t.evaluations)
        .or_else(|| trials.iter().min_by(|a, b| error(a).total_cmp(&error(b))))
        .map_or(Method::Dop853, |t| t.method)
}

impl IntegratorChoice {
    /// Whether a choice read back from a result is one a run makes: this
    /// build's accuracy, each trial's verdict its errors', the choice the
    /// rule's, a reference that can be run. (A result with the accuracy
    /// edited to 1e308 was reported as "the cheaper one within 1e308".)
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
        if methods != CANDIDATES {
            return Err(format!(
                "trials: {methods:?}, a run measures {CANDIDATES:?}"
            ));
        }
        for (i, t) in self.trials.iter().enumerate() {
            let (fe, ce) = (t.objective_error, t.constraint_error);
            if !(fe >= 0.0 && fe.is_finite() && ce >= 0.0 && ce.is_finite()) {
                return Err(format!(
                    "trials[{i}]: errors must be finite and non-negative"
                ));
            }
            if t.meets_accuracy != (fe <= SCORING_ACCURACY && ce <= SCORING_ACCURACY) {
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
        Ok(())
    }
}
