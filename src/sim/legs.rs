//! The legs of a slew, shared by both kernels: the integration is split at
//! T_req (where the late windows of §6 start) and at every jump of the
//! reference (a shaped reference, MODEL.md §7a), so no step straddles a
//! discontinuity of the right-hand side. Per leg the accepted steps are
//! recorded, or a recorded sequence is replayed (a frozen discretisation).

use super::integrator::lawson::{lawson5, LinearPart, Rungs, Sampling, SplitSystem};
use super::integrator::{integrate, Control, Dp5, Dp8, IntegrateStats, Method, Step, StepMode};
use super::slew::{SimError, StepPlan};
use crate::model::Shaper;
use nalgebra::SVector;

/// Leg boundaries from 0 to the horizon: T_req and the reference's switch
/// times inside (0, horizon), ascending, without duplicates.
pub fn boundaries(t_req: f64, horizon: f64, shaper: &Shaper) -> Vec<f64> {
    let mut b = vec![0.0, horizon];
    if t_req > 0.0 && t_req < horizon {
        b.push(t_req);
    }
    b.extend(shaper.switch_times(horizon));
    b.sort_by(f64::total_cmp);
    b.dedup();
    b
}

/// Integrates leg by leg over `bounds` with `method`; `enter(t0)` is called before each
/// leg (the kernel sets the reference there), `observe` on every accepted
/// step. Replays `replay`'s legs when given (which must have as many legs),
/// records the steps when `record` is set. The exponential method takes its
/// linear part once, at the system's linearisation point with the last
/// leg's reference (the one the slew settles on), and keeps its
/// propagators for every leg (at least `samples` dense points per step);
/// where that linear part is not diagonalisable to working precision, the
/// slew is integrated by DOPRI5 instead.
#[allow(clippy::too_many_arguments)] // the integration's natural inputs
pub fn integrate_legs<const N: usize, const M: usize, S: SplitSystem<N, M>>(
    sys: &S,
    method: Method,
    samples: usize,
    dp: &mut Control<N>,
    bounds: &[f64],
    replay: Option<&StepPlan>,
    record: bool,
    y0: SVector<f64, N>,
    mut enter: impl FnMut(f64),
    observe: &mut impl FnMut(&Step<'_, N>),
) -> Result<(SVector<f64, N>, IntegrateStats, StepPlan), SimError> {
    let legs = bounds.len().saturating_sub(1);
    if let Some(p) = replay {
        if p.legs.len() != legs {
            return Err(SimError::PlanMismatch(p.legs.len(), legs));
        }
    }
    let kept = if record { legs } else { 0 };
    let mut plan = StepPlan {
        legs: vec![Vec::new(); kept],
        samples: vec![Vec::new(); kept],
    };
    let mut total = IntegrateStats::default();
    let linear = match method {
        Method::Lawson5 if legs > 0 => {
            enter(bounds[legs - 1]);
            total.evaluations += LinearPart::<M>::EVALUATIONS;
            LinearPart::<M>::at(sys, &sys.linearisation_point())
        }
        _ => None,
    };
    let mut rungs = Rungs::<M>::new(samples);
    let mut y = y0;
    for k in 0..legs {
        let (t0, t1) = (bounds[k], bounds[k + 1]);
        enter(t0);
        let mode = match replay {
            Some(p) => StepMode::Replay(&p.legs[k]),
            None => StepMode::Adaptive,
        };
        let rec = plan.legs.get_mut(k);
        let rec_samples = plan.samples.get_mut(k);
        // A plan that lawson5 recorded on its DOPRI5 fallback (an A not
        // diagonalisable there) has steps but no samples: it is replayed
        // the way it was made, whatever this point's A allows.
        let recorded_by_fallback = replay.is_some_and(|p| {
            !p.legs[k].is_empty() && p.samples.get(k).is_none_or(|s| s.is_empty())
        });
        let (y1, s) = match method {
            Method::Dop853 => integrate::<N, Dp8, S>(sys, dp, mode, t0, t1, y, rec, &mut *observe),
            Method::Lawson5 if linear.is_some() && !recorded_by_fallback => {
                let lin = linear.as_ref().expect("checked");
                let sampling = match replay.and_then(|p| p.samples.get(k)) {
                    Some(r) => {
                        if let Some(rs) = rec_samples {
                            rs.clone_from(r);
                        }
                        Sampling::Replay(r)
                    }
                    None => Sampling::Choose(rec_samples),
                };
                lawson5(
                    sys,
                    lin,
                    &mut rungs,
                    dp,
                    mode,
                    sampling,
                    t0,
                    t1,
                    y,
                    rec,
                    &mut *observe,
                )
            }
            Method::Dopri5 | Method::Lawson5 => {
                integrate::<N, Dp5, S>(sys, dp, mode, t0, t1, y, rec, &mut *observe)
            }
        }?;
        if s.h_next > 0.0 {
            dp.h0 = s.h_next;
        }
        total.accepted += s.accepted;
        total.rejected += s.rejected;
        total.evaluations += s.evaluations;
        y = y1;
    }
    Ok((y, total, plan))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::integrator::OdeSystem;
    use nalgebra::Vector2;

    /// An undamped oscillator: diagonalisable, so lawson5 takes it itself.
    struct Osc;
    impl OdeSystem<2> for Osc {
        fn rhs(&self, _t: f64, y: &Vector2<f64>) -> Vector2<f64> {
            Vector2::new(y[1], -100.0 * y[0])
        }
    }
    impl SplitSystem<2, 2> for Osc {
        fn linearisation_point(&self) -> Vector2<f64> {
            Vector2::zeros()
        }
    }

    /// Per leg: whether each observed step was exponential.
    fn replayed(plan: &StepPlan) -> Vec<bool> {
        let mut seen = Vec::new();
        let mut dp = Control::new(1e-8, Vector2::repeat(1e-10));
        integrate_legs::<2, 2, _>(
            &Osc,
            Method::Lawson5,
            4,
            &mut dp,
            &[0.0, 1.0],
            Some(plan),
            false,
            Vector2::new(1.0, 0.0),
            |_| {},
            &mut |st: &Step<'_, 2>| seen.push(st.is_exponential()),
        )
        .unwrap();
        seen
    }

    /// A plan lawson5 recorded on its DOPRI5 fallback (steps, no
    /// samples) is replayed by DOPRI5, as it was made, though this A is
    /// diagonalisable; a plan with its samples by lawson5.
    #[test]
    fn a_replay_takes_the_method_its_plan_was_made_with() {
        let steps = vec![vec![0.25; 4]];
        let fallback = StepPlan {
            legs: steps.clone(),
            samples: vec![vec![]],
        };
        assert_eq!(replayed(&fallback), vec![false; 4]);
        let own = StepPlan {
            legs: steps,
            samples: vec![vec![4; 4]],
        };
        assert_eq!(replayed(&own), vec![true; 4]);
    }

    #[test]
    fn boundaries_are_sorted_and_unique() {
        let s = Shaper::zvd(std::f64::consts::PI, 0.0).unwrap(); // Δ = 1 s
        assert_eq!(boundaries(1.5, 4.0, &s), vec![0.0, 1.0, 1.5, 2.0, 4.0]);
        assert_eq!(boundaries(2.0, 4.0, &s), vec![0.0, 1.0, 2.0, 4.0]);
        assert_eq!(boundaries(1.5, 1.8, &s), vec![0.0, 1.0, 1.5, 1.8]);
        assert_eq!(boundaries(4.0, 4.0, &Shaper::step()), vec![0.0, 4.0]);
        assert_eq!(boundaries(1.0, 4.0, &Shaper::step()), vec![0.0, 1.0, 4.0]);
    }
}
