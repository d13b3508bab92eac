//! Simulation (MODEL.md §6): the Dormand–Prince integrator with dense output
//! ([`integrator`]), the slew metrics ([`metrics`]) and the one-beam slew
//! ([`slew`]).

pub mod integrator;
pub mod legs;
pub mod metrics;
pub mod slew;
pub mod two_beam;

pub use metrics::JointMetrics;
pub use slew::{
    simulate_one_beam, RunOptions, RunTrace, SimError, SimSettings, SlewResult, StepPlan,
};
