//! Design runs (MODEL.md §7): the four cases on one plant — circular gears
//! with the LQR output feedback G₀, the optimal noncircular pair with G₀,
//! circular gears with optimised gains, and the design (c1, c2 and gains
//! together) — optimised with GRG, checkpointed every iteration, verified by
//! a fresh tight-tolerance simulation, and written as `result.json`.

pub mod problem;
pub mod run;

pub use problem::{constraint_names, ConstraintValue, SlewDesign};
pub use run::{run_design, CaseResult, DesignError, DesignOptions, DesignResult};
