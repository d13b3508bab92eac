//! slewgear: design of noncircular gear pairs and feedback gains for slewing
//! flexible structures. The pipeline (each a module, arrows downhill):
//! problem file → gear law → plant model → gains → simulation → metrics →
//! optimiser → design run → report. The specification is `MODEL.md`
//! (shared with the project); equation references in the code point there.

pub mod fsutil;
pub mod gear;
pub mod model;
pub mod num;
pub mod plot;
pub mod problem;
