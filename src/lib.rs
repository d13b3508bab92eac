//! slewgear: design of noncircular gear pairs and feedback gains for slewing
//! flexible structures. The pipeline (each a module, arrows downhill):
//! problem file → gear law → plant model → gains → simulation → metrics →
//! optimiser → design run → report; studies over many runs (Monte Carlo in
//! `robust`, grids of design runs in `sweep`) sit on top. The specification is `MODEL.md`
//! (shared with the project); equation references in the code point there.

// Checks are written `!(x <= limit)` on purpose throughout: a NaN must fail
// a check, never pass it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod control;
pub mod design;
pub mod fsutil;
pub mod gear;
pub mod model;
pub mod num;
pub mod opt;
pub mod plot;
pub mod problem;
pub mod report;
pub mod robust;
pub mod sim;
pub mod study;
pub mod sweep;
