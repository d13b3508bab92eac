//! Structure and actuator models (MODEL.md §2–§4): clamped–free assumed
//! modes, the DC-motor drive through gearbox and noncircular pair, the
//! one-beam and two-beam structures and their sensors. Models know nothing
//! of the optimiser or design runs.

/// Largest number of assumed modes per beam that the fixed-size simulation
/// kernels are instantiated for.
pub const MAX_MODES: usize = 12;

/// First-order form of M ξ̈ + C ξ̇ + K ξ = B u about an equilibrium:
/// ẋ = [[0, I], [−M⁻¹K, −M⁻¹C]] x + [0; M⁻¹B] u, x = [ξ − ξd; ξ̇]
/// (a singular M gives zero blocks, which the CARE then rejects).
pub fn state_space(
    m: nalgebra::DMatrix<f64>,
    c: &nalgebra::DMatrix<f64>,
    k: &nalgebra::DMatrix<f64>,
    b: &nalgebra::DMatrix<f64>,
) -> (nalgebra::DMatrix<f64>, nalgebra::DMatrix<f64>) {
    use nalgebra::DMatrix;
    let dof = m.nrows();
    let inputs = b.ncols();
    let minv = m.try_inverse().unwrap_or_else(|| DMatrix::zeros(dof, dof));
    let mut a = DMatrix::zeros(2 * dof, 2 * dof);
    a.view_mut((0, dof), (dof, dof))
        .copy_from(&DMatrix::identity(dof, dof));
    a.view_mut((dof, 0), (dof, dof)).copy_from(&(-&minv * k));
    a.view_mut((dof, dof), (dof, dof)).copy_from(&(-&minv * c));
    let mut bb = DMatrix::zeros(2 * dof, inputs);
    bb.view_mut((dof, 0), (dof, inputs)).copy_from(&(&minv * b));
    (a, bb)
}

pub mod actuator;
pub mod modes;
pub mod one_beam;
pub mod shaper;
pub mod two_beam;

pub use actuator::{Drive, Motor};
pub use one_beam::{Beam, OneBeam, Sensors};
pub use shaper::Shaper;
pub use two_beam::TwoBeam;
