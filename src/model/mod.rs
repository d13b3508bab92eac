//! Structure and actuator models (MODEL.md §2–§4): clamped–free assumed
//! modes, the DC-motor drive through gearbox and noncircular pair, the
//! one-beam and two-beam structures and their sensors. Models know nothing
//! of the optimiser or design runs.

/// Largest number of assumed modes per beam that the fixed-size simulation
/// kernels are instantiated for.
pub const MAX_MODES: usize = 12;

pub mod actuator;
pub mod modes;
pub mod one_beam;
pub mod two_beam;

pub use actuator::{Drive, Motor};
pub use one_beam::{Beam, OneBeam, Sensors};
pub use two_beam::TwoBeam;
