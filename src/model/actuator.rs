//! The drive: DC motor (armature inductance neglected), step-down gearbox
//! n_p and the noncircular pair n_g(θs) (MODEL.md §2).

use crate::gear::SlewGear;
use crate::problem::DriveSpec;

/// Motor and gearbox constants, SI units.
#[derive(Clone, Copy, Debug)]
pub struct Motor {
    /// Rotor inertia Im (kg·m²).
    pub im: f64,
    /// Viscous drag of the train at the motor shaft Cv (N·m·s/rad).
    pub cv: f64,
    /// Torque constant Kt (N·m/A).
    pub kt: f64,
    /// Back-EMF constant Kb (V·s/rad).
    pub kb: f64,
    /// Armature resistance Ra (Ω).
    pub ra: f64,
    /// Amplifier limit e_max (V).
    pub e_max: f64,
    /// Gearbox ratio n_p = output/input.
    pub np: f64,
}

impl Motor {
    pub fn from_spec(d: &DriveSpec) -> Self {
        let m = &d.motor;
        Motor {
            im: m.rotor_inertia_kg_m2,
            cv: m.viscous_drag_n_m_s_per_rad,
            kt: m.torque_constant_n_m_per_a,
            kb: m.back_emf_v_s_per_rad,
            ra: m.resistance_ohm,
            e_max: m.max_voltage_v,
            np: 1.0 / d.gearbox_reduction,
        }
    }

    /// Total viscous coefficient at the motor shaft, Cv + Kt Kb / Ra.
    #[inline]
    pub fn damping(&self) -> f64 {
        self.cv + self.kt * self.kb / self.ra
    }

    /// Amplifier saturation |ea| ≤ e_max.
    #[inline]
    pub fn saturate(&self, ea: f64) -> f64 {
        ea.clamp(-self.e_max, self.e_max)
    }

    /// Armature current i = (ea − Kb θ̇m)/Ra.
    #[inline]
    pub fn current(&self, ea: f64, motor_rate: f64) -> f64 {
        (ea - self.kb * motor_rate) / self.ra
    }

    /// Torque delivered to the beam root (MODEL.md §2):
    /// τs = Kt ea/(Ra n) − (Cv + KtKb/Ra) θ̇s/n² − Im θ̈s/n² + Im n′ θ̇s²/n³.
    #[inline]
    pub fn joint_torque(&self, ea: f64, n: f64, dn: f64, rate: f64, accel: f64) -> f64 {
        self.kt * ea / (self.ra * n) - self.damping() * rate / (n * n) - self.im * accel / (n * n)
            + self.im * dn * rate * rate / (n * n * n)
    }
}

/// A motor driving a joint through its gearbox and pair: n = n_p · n_g(θs).
#[derive(Clone, Debug)]
pub struct Drive {
    pub motor: Motor,
    pub gear: SlewGear,
}

impl Drive {
    /// Total ratio n(θs) = n_p n_g(θs) and n′ = dn/dθs.
    #[inline]
    pub fn ratio(&self, theta: f64) -> (f64, f64) {
        let (ng, dng) = self.gear.ratio(theta);
        (self.motor.np * ng, self.motor.np * dng)
    }
}
