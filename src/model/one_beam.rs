//! The flexible one-beam structure (MODEL.md §3): a clamped–free beam on a
//! hub, driven through the drive of §2. Mass, stiffness and damping come from
//! the assumed-mode integrals (Gauss–Legendre), so a tip payload is handled
//! exactly; sensors give the output matrix C_f.

use super::actuator::{Drive, Motor};
use super::modes::{clamped_free_modes, Mode};
use crate::gear::SlewGear;
use crate::num::gauss_legendre;
use crate::problem::{BeamSpec, OneBeamSpec, SensorSpec, SlewSpec};
use nalgebra::{DMatrix, DVector};

/// A uniform beam with its assumed modes.
#[derive(Clone, Debug)]
pub struct Beam {
    /// Length L (m).
    pub length: f64,
    /// Mass per length ρ (kg/m).
    pub rho: f64,
    /// Bending stiffness EI (N·m²).
    pub ei: f64,
    /// Thickness h (m), for the strain gauges.
    pub thickness: f64,
    pub modes: Vec<Mode>,
    /// Modal damping ratios ζᵢ.
    pub zeta: Vec<f64>,
}

impl Beam {
    pub fn from_spec(b: &BeamSpec) -> Self {
        Beam {
            length: b.length_m,
            rho: b.mass_per_length(),
            ei: b.bending_stiffness(),
            thickness: b.thickness_m,
            modes: clamped_free_modes(b.modes, b.length_m),
            zeta: b.damping_ratios.clone().unwrap_or(vec![0.0; b.modes]),
        }
    }

    pub fn n_modes(&self) -> usize {
        self.modes.len()
    }

    /// Cantilever frequencies ωᵢ = (βᵢL)² √(EI/(ρL⁴)) (rad/s).
    pub fn omegas(&self) -> Vec<f64> {
        let l = self.length;
        self.modes
            .iter()
            .map(|m| (m.beta * l).powi(2) * (self.ei / (self.rho * l.powi(4))).sqrt())
            .collect()
    }

    /// Gauss–Legendre nodes and weights over [0, L]: 32 panels × 8 points,
    /// exact to round-off for the mode products up to the 12th mode.
    pub fn quadrature(&self) -> Vec<(f64, f64)> {
        let (x, w) = gauss_legendre(8);
        let panels = 32;
        let h = self.length / panels as f64;
        let mut out = Vec::with_capacity(panels * 8);
        for p in 0..panels {
            let mid = (p as f64 + 0.5) * h;
            for k in 0..8 {
                out.push((mid + 0.5 * h * x[k], 0.5 * h * w[k]));
            }
        }
        out
    }

    /// Modal integrals: (∫ρx²,  ∫ρxφᵢ,  ∫ρφᵢφⱼ,  ∫EIφᵢ″φⱼ″).
    pub fn integrals(&self) -> (f64, DVector<f64>, DMatrix<f64>, DMatrix<f64>) {
        let n = self.n_modes();
        let mut jr = 0.0;
        let mut d = DVector::zeros(n);
        let mut mq = DMatrix::zeros(n, n);
        let mut kq = DMatrix::zeros(n, n);
        for (x, w) in self.quadrature() {
            let ev: Vec<[f64; 4]> = self.modes.iter().map(|m| m.eval(x)).collect();
            jr += w * self.rho * x * x;
            for i in 0..n {
                d[i] += w * self.rho * x * ev[i][0];
                for j in 0..n {
                    mq[(i, j)] += w * self.rho * ev[i][0] * ev[j][0];
                    kq[(i, j)] += w * self.ei * ev[i][2] * ev[j][2];
                }
            }
        }
        (jr, d, mq, kq)
    }

    /// w(L) = Σ φᵢ(L) qᵢ: the tip row.
    pub fn tip_row(&self) -> Vec<f64> {
        self.modes.iter().map(|m| m.eval(self.length)[0]).collect()
    }

    /// Tip slope row φᵢ′(L).
    pub fn tip_slope_row(&self) -> Vec<f64> {
        self.modes.iter().map(|m| m.eval(self.length)[1]).collect()
    }

    /// Strain row at x: (h/2) φᵢ″(x).
    pub fn strain_row(&self, x: f64) -> Vec<f64> {
        self.modes
            .iter()
            .map(|m| 0.5 * self.thickness * m.eval(x)[2])
            .collect()
    }
}

/// Sensor constants of one joint and its link (MODEL.md §3).
#[derive(Clone, Debug)]
pub struct Sensors {
    /// c_p (V/rad).
    pub c_p: f64,
    /// c_t (V·s/rad).
    pub c_t: f64,
    /// c_s (V per unit strain).
    pub c_s: f64,
    /// Gauge positions x_k (m).
    pub gauges: Vec<f64>,
}

impl Sensors {
    pub fn from_spec(s: &SensorSpec, length: f64) -> Self {
        let gauges = match (&s.gauge_positions_m, &s.gauge_positions_fraction) {
            (Some(x), _) => x.clone(),
            (None, Some(f)) => f.iter().map(|v| v * length).collect(),
            (None, None) => Vec::new(),
        };
        Sensors {
            c_p: s.potentiometer_v_per_rad,
            c_t: s.tachometer_v_s_per_rad,
            c_s: s.strain_gauge_v_per_strain,
            gauges,
        }
    }

    pub fn outputs(&self) -> usize {
        2 + self.gauges.len()
    }

    /// Names of the outputs in C_f's row order (MODEL.md §3): the
    /// potentiometer, the tachometer, then each strain gauge with its
    /// position; `joint` suffixes them for two joints.
    pub fn labels(&self, joint: &str) -> Vec<String> {
        let mut v = vec![
            format!("potentiometer θ{joint} (V)"),
            format!("tachometer θ̇{joint} (V)"),
        ];
        v.extend(
            self.gauges
                .iter()
                .map(|x| format!("strain gauge{joint} at x = {x:.3} m (V)")),
        );
        v
    }
}

/// The one-beam plant: ξ = [θs, q1 … qn].
#[derive(Clone, Debug)]
pub struct OneBeam {
    pub beam: Beam,
    pub hub_inertia: f64,
    /// Tip payload (m_p, J_p).
    pub payload: (f64, f64),
    pub drive: Drive,
    pub sensors: Sensors,
    /// Structural mass matrix M (without the rotor term).
    pub m: DMatrix<f64>,
    /// Stiffness K = diag(0, ∫EIφ″φ″).
    pub k: DMatrix<f64>,
    /// Modal damping: 2ζᵢωᵢ ρL on the q̇ᵢ diagonal.
    pub d: DMatrix<f64>,
    /// Output matrix C_f: y = C_f [ξ; ξ̇].
    pub cf: DMatrix<f64>,
    /// Slew start and target θ0, θd (rad), horizon T and T_req (s).
    pub start: f64,
    pub target: f64,
    pub horizon: f64,
    pub required_time: f64,
    /// The reference from start to target: a step, or shaped (MODEL.md §7a).
    pub shaper: super::Shaper,
}

impl OneBeam {
    /// Builds the plant from a validated problem's parts.
    pub fn new(spec: &OneBeamSpec, slew: &SlewSpec, gear: SlewGear) -> Self {
        let beam = Beam::from_spec(&spec.beam);
        let payload = spec
            .payload
            .as_ref()
            .map(|p| (p.mass_kg, p.inertia_kg_m2))
            .unwrap_or((0.0, 0.0));
        let sensors = Sensors::from_spec(&spec.sensors, beam.length);
        let drive = Drive {
            motor: Motor::from_spec(&spec.drive),
            gear,
        };
        let joint = &slew.joints[0];
        let mut plant = OneBeam {
            beam,
            hub_inertia: spec.hub_inertia_kg_m2,
            payload,
            drive,
            sensors,
            m: DMatrix::zeros(0, 0),
            k: DMatrix::zeros(0, 0),
            d: DMatrix::zeros(0, 0),
            cf: DMatrix::zeros(0, 0),
            start: joint.start.rad(),
            target: joint.target.rad(),
            horizon: slew.duration_s.unwrap_or(0.0),
            required_time: slew.required_time_s.unwrap_or(0.0),
            shaper: super::Shaper::step(),
        };
        plant.assemble();
        plant
    }

    /// Degrees of freedom 1 + n.
    pub fn dof(&self) -> usize {
        1 + self.beam.n_modes()
    }

    /// M, K, D and C_f from the modal integrals. With the payload at the tip
    /// (mass m_p at R(θ)[L, w(L)], inertia J_p turning by θ + w′(L)):
    /// M00 = I_h + ∫ρx² + m_p L² + J_p, M0i = ∫ρxφᵢ + m_p L φᵢ(L) + J_p φᵢ′(L),
    /// Mij = ∫ρφᵢφⱼ + m_p φᵢ(L)φⱼ(L) + J_p φᵢ′(L)φⱼ′(L).
    fn assemble(&mut self) {
        let n = self.beam.n_modes();
        let dof = n + 1;
        let (jr, dl, mq, kq) = self.beam.integrals();
        let (mp, jp) = self.payload;
        let l = self.beam.length;
        let tip = self.beam.tip_row();
        let slope = self.beam.tip_slope_row();
        let mut m = DMatrix::zeros(dof, dof);
        m[(0, 0)] = self.hub_inertia + jr + mp * l * l + jp;
        for i in 0..n {
            let c = dl[i] + mp * l * tip[i] + jp * slope[i];
            m[(0, i + 1)] = c;
            m[(i + 1, 0)] = c;
            for j in 0..n {
                m[(i + 1, j + 1)] = mq[(i, j)] + mp * tip[i] * tip[j] + jp * slope[i] * slope[j];
            }
        }
        let mut k = DMatrix::zeros(dof, dof);
        k.view_mut((1, 1), (n, n)).copy_from(&kq);
        let mut d = DMatrix::zeros(dof, dof);
        let om = self.beam.omegas();
        for i in 0..n {
            d[(i + 1, i + 1)] = 2.0 * self.beam.zeta[i] * om[i] * self.beam.rho * l;
        }
        let outs = self.sensors.outputs();
        let mut cf = DMatrix::zeros(outs, 2 * dof);
        cf[(0, 0)] = self.sensors.c_p;
        cf[(1, dof)] = self.sensors.c_t;
        for (g, &x) in self.sensors.gauges.iter().enumerate() {
            let row = self.beam.strain_row(x);
            for i in 0..n {
                cf[(2 + g, 1 + i)] = self.sensors.c_s * row[i];
            }
        }
        self.m = m;
        self.k = k;
        self.d = d;
        self.cf = cf;
    }

    /// δᵢ = M0i (kg·m): the rigid–flexible coupling.
    pub fn delta(&self) -> Vec<f64> {
        (1..self.dof()).map(|i| self.m[(0, i)]).collect()
    }

    /// Joint inertia I = I_h + ρL³/3 (+ payload), i.e. M00.
    pub fn joint_inertia(&self) -> f64 {
        self.m[(0, 0)]
    }

    /// The closed-loop-free plant linearised at the target (θ = θd, q = 0,
    /// rest), ea as input: ẋ = A x + B ea, x = [ξ − ξd; ξ̇] (MODEL.md §5).
    /// At rest the n′θ̇ term and ∂b/∂θ · ea vanish, so only n(θd) enters.
    pub fn linearise(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let (mt, ct, k, b) = self.linear_parts();
        super::state_space(mt, &ct, &k, &b)
    }

    /// M̃, C̃, K and b of the linearisation at the target (see
    /// [`Self::linearise`]).
    pub fn linear_parts(&self) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let dof = self.dof();
        let (n, _) = self.drive.ratio(self.target);
        let mot = &self.drive.motor;
        let mut mt = self.m.clone();
        mt[(0, 0)] += mot.im / (n * n);
        let mut ct = self.d.clone();
        ct[(0, 0)] += mot.damping() / (n * n);
        let mut b = DMatrix::zeros(dof, 1);
        b[(0, 0)] = mot.kt / (mot.ra * n);
        (mt, ct, self.k.clone(), b)
    }

    /// The tip deflection row w(L) = Σ φᵢ(L) qᵢ over ξ.
    pub fn tip_row(&self) -> Vec<f64> {
        let mut r = vec![0.0];
        r.extend(self.beam.tip_row());
        r
    }
}
