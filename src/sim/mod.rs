//! Simulation (MODEL.md §6): Runge–Kutta pairs with dense output behind one
//! trait ([`integrator`]), the legs of a slew ([`legs`]), one slew engine
//! for every structure ([`engine`], over the [`engine::Structure`] kernel
//! trait), the metrics ([`metrics`]) and the two kernels: the one beam
//! ([`slew`]) and the two beam ([`two_beam`]).

pub mod engine;
pub mod integrator;
pub mod legs;
pub mod metrics;
pub mod slew;
pub mod two_beam;

pub use metrics::JointMetrics;
pub use slew::{
    simulate_one_beam, RunOptions, RunTrace, SimError, SimSettings, SlewResult, StepPlan,
};
