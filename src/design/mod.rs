//! Design runs (MODEL.md §7): the five cases on one plant — circular gears
//! with the LQR output feedback G₀, the optimal noncircular pair with G₀,
//! the best circular design (ratio and gains), the design (c1, c2 and gains
//! together) and the best circular design with a ZVD-shaped reference —
//! optimised with SQP, checkpointed as they go, verified by a fresh
//! tight-tolerance simulation, and written as `result.json`.

pub mod accuracy;
pub mod problem;
pub mod run;

pub use problem::{constraint_names, ConstraintKind, ConstraintName, ConstraintValue, SlewDesign};
pub use run::{
    check_result, load_result, restore_report_data, run_design, CaseResult, DesignError,
    DesignOptions, DesignResult, StartEnd,
};
