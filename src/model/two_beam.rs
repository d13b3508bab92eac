//! The articulated flexible two-beam structure (MODEL.md §4).
//!
//! ξ = [θ1, θ2, q1 (n1), q2 (n2)], θ2 relative to link 1. The kinetic energy
//! of §4 is exactly T = ½ξ̇ᵀM(ξ)ξ̇ with
//!
//!   M = M0 + cos θ2 · Mc + sin θ2 · (W1 · Msw − B2 · Msb) + rotor terms,
//!
//! where W1 = φ1(L1)ᵀq1 = w1(L1) and B2 = b̄ᵀq2 (b̄ = ∫ρ2φ2 + m_p φ2(L2)):
//! M depends on q1 and q2 only through these two scalars, so ∂M/∂q1ᵢ =
//! φ1ᵢ(L1) ∂M/∂W1 and ∂M/∂q2ᵢ = b̄ᵢ ∂M/∂B2, and Lagrange's equations are
//! derived exactly from T: M ξ̈ + c + D ξ̇ + K ξ = Q, c = Ṁξ̇ − ½∂(ξ̇ᵀMξ̇)/∂ξ.
//!
//! Notation (link 2 and what it carries, about the joint): M_J = ρ2L2 +
//! m_p + m_j (the mass the joint carries), S̄ = ρ2L2²/2 + m_p L2,
//! J̄ = ρ2L2³/3 + m_p L2² + J_j + J_p, ā = ∫ρ2xφ2 + m_p L2 φ2(L2),
//! m̄ = ∫ρ2φ2φ2ᵀ + m_p φ2(L2)φ2(L2)ᵀ. As MODEL.md §4 writes T, the payload
//! inertia turns with ω = θ̇1 + θ̇2 only (no tip-slope rotation), unlike the
//! one-beam payload of §3, where we include the slope.

use super::actuator::{Drive, Motor};
use super::one_beam::{Beam, Sensors};
use crate::gear::SlewGear;
use crate::problem::{SlewSpec, TwoBeamSpec};
use nalgebra::{DMatrix, DVector};

/// Largest n1 + n2 the fixed-size two-beam kernel is instantiated for.
pub const MAX_TOTAL_MODES: usize = 12;

/// The two-beam plant.
#[derive(Clone, Debug)]
pub struct TwoBeam {
    pub link1: Beam,
    pub link2: Beam,
    pub hub_inertia: f64,
    /// Joint hub (m_j, J_j) and payload (m_p, J_p).
    pub joint: (f64, f64),
    pub payload: (f64, f64),
    pub drives: [Drive; 2],
    pub sensors: [Sensors; 2],
    /// Constant part M0 and the coefficient matrices Mc, Msw, Msb (D × D).
    pub m0: DMatrix<f64>,
    pub mc: DMatrix<f64>,
    pub msw: DMatrix<f64>,
    pub msb: DMatrix<f64>,
    /// φ1(L1) (n1) and b̄ (n2): W1 = e1ᵀq1, B2 = b̄ᵀq2.
    pub e1: DVector<f64>,
    pub bbar: DVector<f64>,
    /// φ2(L2): the link-2 tip deflection row.
    pub e2: DVector<f64>,
    pub k: DMatrix<f64>,
    /// Modal damping 2ζωρL on the q̇ diagonals.
    pub d: DMatrix<f64>,
    pub cf: DMatrix<f64>,
    pub start: [f64; 2],
    pub target: [f64; 2],
    pub horizon: f64,
    pub required_time: f64,
    /// The reference of both joints: a step, or shaped (MODEL.md §7a).
    pub shaper: super::Shaper,
}

impl TwoBeam {
    pub fn new(spec: &TwoBeamSpec, slew: &SlewSpec, gears: [SlewGear; 2]) -> Self {
        let link1 = Beam::from_spec(&spec.link1);
        let link2 = Beam::from_spec(&spec.link2);
        let [g1, g2] = gears;
        let drives = [
            Drive {
                motor: Motor::from_spec(&spec.drives[0]),
                gear: g1,
            },
            Drive {
                motor: Motor::from_spec(&spec.drives[1]),
                gear: g2,
            },
        ];
        let sensors = [
            Sensors::from_spec(&spec.sensors[0], link1.length),
            Sensors::from_spec(&spec.sensors[1], link2.length),
        ];
        let j = &slew.joints;
        let mut tb = TwoBeam {
            link1,
            link2,
            hub_inertia: spec.hub_inertia_kg_m2,
            joint: (spec.joint_hub.mass_kg, spec.joint_hub.inertia_kg_m2),
            payload: (spec.payload.mass_kg, spec.payload.inertia_kg_m2),
            drives,
            sensors,
            m0: DMatrix::zeros(0, 0),
            mc: DMatrix::zeros(0, 0),
            msw: DMatrix::zeros(0, 0),
            msb: DMatrix::zeros(0, 0),
            e1: DVector::zeros(0),
            bbar: DVector::zeros(0),
            e2: DVector::zeros(0),
            k: DMatrix::zeros(0, 0),
            d: DMatrix::zeros(0, 0),
            cf: DMatrix::zeros(0, 0),
            start: [j[0].start.rad(), j[1].start.rad()],
            target: [j[0].target.rad(), j[1].target.rad()],
            horizon: slew.duration_s.unwrap_or(0.0),
            required_time: slew.required_time_s.unwrap_or(0.0),
            shaper: super::Shaper::step(),
        };
        tb.assemble();
        tb
    }

    pub fn n1(&self) -> usize {
        self.link1.n_modes()
    }
    pub fn n2(&self) -> usize {
        self.link2.n_modes()
    }
    pub fn dof(&self) -> usize {
        2 + self.n1() + self.n2()
    }

    fn assemble(&mut self) {
        let (n1, n2) = (self.n1(), self.n2());
        let dof = 2 + n1 + n2;
        let (q1, q2) = (2, 2 + n1);
        let (j1, a1, m1, k1) = self.link1.integrals();
        let (j2, a2, m2, k2) = self.link2.integrals();
        let (l1, l2) = (self.link1.length, self.link2.length);
        let (rho2, (mj, jj), (mp, jp)) = (self.link2.rho, self.joint, self.payload);
        let e1 = DVector::from_vec(self.link1.tip_row());
        let e2 = DVector::from_vec(self.link2.tip_row());
        // ∫ρ2 φ2 by the link's quadrature.
        let mut b2 = DVector::zeros(n2);
        for (x, w) in self.link2.quadrature() {
            for (i, m) in self.link2.modes.iter().enumerate() {
                b2[i] += w * rho2 * m.eval(x)[0];
            }
        }
        let mass_j = rho2 * l2 + mp + mj;
        let sbar = 0.5 * rho2 * l2 * l2 + mp * l2;
        let jbar = j2 + mp * l2 * l2 + jj + jp;
        let abar = &a2 + &e2 * (mp * l2);
        let bbar = &b2 + &e2 * mp;
        let mbar = &m2 + &e2 * e2.transpose() * mp;
        let sym = |m: &mut DMatrix<f64>, i: usize, j: usize, v: f64| {
            m[(i, j)] += v;
            if i != j {
                m[(j, i)] += v;
            }
        };
        let mut m0 = DMatrix::zeros(dof, dof);
        sym(
            &mut m0,
            0,
            0,
            self.hub_inertia + j1 + mass_j * l1 * l1 + jbar,
        );
        sym(&mut m0, 0, 1, jbar);
        sym(&mut m0, 1, 1, jbar);
        for i in 0..n1 {
            sym(&mut m0, 0, q1 + i, a1[i] + mass_j * l1 * e1[i]);
            for k in 0..n1 {
                m0[(q1 + i, q1 + k)] += m1[(i, k)] + mass_j * e1[i] * e1[k];
            }
        }
        for i in 0..n2 {
            sym(&mut m0, 0, q2 + i, abar[i]);
            sym(&mut m0, 1, q2 + i, abar[i]);
            for k in 0..n2 {
                m0[(q2 + i, q2 + k)] += mbar[(i, k)];
            }
        }
        // cos θ2 terms: V1 cos θ2 (ω S̄ + b̄ᵀq̇2), V1 = L1θ̇1 + e1ᵀq̇1.
        let mut mc = DMatrix::zeros(dof, dof);
        sym(&mut mc, 0, 0, 2.0 * l1 * sbar);
        sym(&mut mc, 0, 1, l1 * sbar);
        for i in 0..n2 {
            sym(&mut mc, 0, q2 + i, l1 * bbar[i]);
        }
        for i in 0..n1 {
            sym(&mut mc, 0, q1 + i, sbar * e1[i]);
            sym(&mut mc, 1, q1 + i, sbar * e1[i]);
            for k in 0..n2 {
                sym(&mut mc, q1 + i, q2 + k, e1[i] * bbar[k]);
            }
        }
        // sin θ2 · W1 terms: θ̇1 W1 sin θ2 (ω S̄ + b̄ᵀq̇2).
        let mut msw = DMatrix::zeros(dof, dof);
        sym(&mut msw, 0, 0, 2.0 * sbar);
        sym(&mut msw, 0, 1, sbar);
        for i in 0..n2 {
            sym(&mut msw, 0, q2 + i, bbar[i]);
        }
        // −sin θ2 · B2 terms: −V1 sin θ2 ω B2.
        let mut msb = DMatrix::zeros(dof, dof);
        sym(&mut msb, 0, 0, 2.0 * l1);
        sym(&mut msb, 0, 1, l1);
        for i in 0..n1 {
            sym(&mut msb, 0, q1 + i, e1[i]);
            sym(&mut msb, 1, q1 + i, e1[i]);
        }
        let mut k = DMatrix::zeros(dof, dof);
        k.view_mut((q1, q1), (n1, n1)).copy_from(&k1);
        k.view_mut((q2, q2), (n2, n2)).copy_from(&k2);
        let mut d = DMatrix::zeros(dof, dof);
        for (link, off) in [(&self.link1, q1), (&self.link2, q2)] {
            for (i, w) in link.omegas().iter().enumerate() {
                d[(off + i, off + i)] = 2.0 * link.zeta[i] * w * link.rho * link.length;
            }
        }
        let outs = self.sensors[0].outputs() + self.sensors[1].outputs();
        let mut cf = DMatrix::zeros(outs, 2 * dof);
        let mut row = 0;
        for (j, (link, off)) in [(&self.link1, q1), (&self.link2, q2)]
            .into_iter()
            .enumerate()
        {
            let s = &self.sensors[j];
            cf[(row, j)] = s.c_p;
            cf[(row + 1, dof + j)] = s.c_t;
            row += 2;
            for &x in &s.gauges {
                for (i, v) in link.strain_row(x).iter().enumerate() {
                    cf[(row, off + i)] = s.c_s * v;
                }
                row += 1;
            }
        }
        self.m0 = m0;
        self.mc = mc;
        self.msw = msw;
        self.msb = msb;
        self.e1 = e1;
        self.bbar = bbar;
        self.e2 = e2;
        self.k = k;
        self.d = d;
        self.cf = cf;
    }

    /// (W1, B2) of a state.
    pub fn shape_scalars(&self, xi: &[f64]) -> (f64, f64) {
        let (n1, n2) = (self.n1(), self.n2());
        let w1 = (0..n1).map(|i| self.e1[i] * xi[2 + i]).sum();
        let b2 = (0..n2).map(|i| self.bbar[i] * xi[2 + n1 + i]).sum();
        (w1, b2)
    }

    /// M(ξ) including the rotor terms Im/n².
    pub fn mass(&self, xi: &[f64]) -> DMatrix<f64> {
        let (s, c) = xi[1].sin_cos();
        let (w1, b2) = self.shape_scalars(xi);
        let mut m = &self.m0 + &self.mc * c + &self.msw * (s * w1) - &self.msb * (s * b2);
        for j in 0..2 {
            let (n, _) = self.drives[j].ratio(xi[j]);
            m[(j, j)] += self.drives[j].motor.im / (n * n);
        }
        m
    }

    /// Kinetic and potential energy at (ξ, ξ̇).
    pub fn energy(&self, xi: &[f64], v: &[f64]) -> (f64, f64) {
        let m = self.mass(xi);
        let vv = DVector::from_column_slice(v);
        let x = DVector::from_column_slice(xi);
        (0.5 * vv.dot(&(&m * &vv)), 0.5 * x.dot(&(&self.k * &x)))
    }

    /// c(ξ, ξ̇) = Ṁξ̇ − ½∂(ξ̇ᵀMξ̇)/∂ξ from the analytic partials of M.
    pub fn coriolis(&self, xi: &[f64], v: &[f64]) -> DVector<f64> {
        let dof = self.dof();
        let (n1, n2) = (self.n1(), self.n2());
        let (s, c) = xi[1].sin_cos();
        let (w1, b2) = self.shape_scalars(xi);
        let vv = DVector::from_column_slice(v);
        let dm_th2 = -&self.mc * s + &self.msw * (c * w1) - &self.msb * (c * b2);
        let dm_w1 = &self.msw * s;
        let dm_b2 = -&self.msb * s;
        let w1dot: f64 = (0..n1).map(|i| self.e1[i] * v[2 + i]).sum();
        let b2dot: f64 = (0..n2).map(|i| self.bbar[i] * v[2 + n1 + i]).sum();
        let mut rotor = [0.0; 2];
        for (j, r) in rotor.iter_mut().enumerate() {
            let (n, dn) = self.drives[j].ratio(xi[j]);
            *r = -2.0 * self.drives[j].motor.im * dn / (n * n * n);
        }
        let p_th2 = &dm_th2 * &vv;
        let p_w1 = &dm_w1 * &vv;
        let p_b2 = &dm_b2 * &vv;
        let mut cvec = &p_th2 * v[1] + &p_w1 * w1dot + &p_b2 * b2dot;
        cvec[0] += rotor[0] * v[0] * v[0];
        cvec[1] += rotor[1] * v[1] * v[1];
        // −½ ∂(ξ̇ᵀMξ̇)/∂ξ.
        cvec[0] -= 0.5 * rotor[0] * v[0] * v[0];
        cvec[1] -= 0.5 * (vv.dot(&p_th2) + rotor[1] * v[1] * v[1]);
        let qw = vv.dot(&p_w1);
        let qb = vv.dot(&p_b2);
        for i in 0..n1 {
            cvec[2 + i] -= 0.5 * self.e1[i] * qw;
        }
        for i in 0..n2 {
            cvec[2 + n1 + i] -= 0.5 * self.bbar[i] * qb;
        }
        debug_assert_eq!(cvec.len(), dof);
        cvec
    }

    /// Generalised motor forces on θ1 and θ2 (MODEL.md §2 terms not in T):
    /// Kt ea/(Ra n) − (Cv + KtKb/Ra) θ̇/n².
    pub fn motor_forces(&self, xi: &[f64], v: &[f64], ea: [f64; 2]) -> [f64; 2] {
        let mut q = [0.0; 2];
        for j in 0..2 {
            let (n, _) = self.drives[j].ratio(xi[j]);
            let m = &self.drives[j].motor;
            q[j] = m.kt * ea[j] / (m.ra * n) - m.damping() * v[j] / (n * n);
        }
        q
    }

    /// ξ̈ at a state for given voltages (direct solve; the simulation
    /// kernel does the same on fixed-size types).
    pub fn accelerations(&self, xi: &[f64], v: &[f64], ea: [f64; 2]) -> DVector<f64> {
        let m = self.mass(xi);
        let x = DVector::from_column_slice(xi);
        let vv = DVector::from_column_slice(v);
        let mut rhs = -self.coriolis(xi, v) - &self.d * &vv - &self.k * &x;
        let q = self.motor_forces(xi, v, ea);
        rhs[0] += q[0];
        rhs[1] += q[1];
        m.lu()
            .solve(&rhs)
            .unwrap_or_else(|| DVector::from_element(xi.len(), f64::NAN))
    }

    /// The input matrix of the second-order equations, b(ξ) (D × 2): motor j
    /// acts on θj with Kt/(Ra nj(θj)) (MODEL.md §2).
    pub fn input_matrix(&self, xi: &[f64]) -> DMatrix<f64> {
        let mut bu = DMatrix::zeros(self.dof(), 2);
        for j in 0..2 {
            let (n, _) = self.drives[j].ratio(xi[j]);
            let mo = &self.drives[j].motor;
            bu[(j, j)] = mo.kt / (mo.ra * n);
        }
        bu
    }

    /// Linearisation at the target (rest, q = 0): ẋ = Ax + B[ea1; ea2].
    pub fn linearise(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let (m, damp, k, b) = self.linear_parts();
        super::state_space(m, &damp, &k, &b)
    }

    /// M̃, C̃, K and B of the linearisation at the target.
    pub fn linear_parts(&self) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let dof = self.dof();
        let mut xi = vec![0.0; dof];
        xi[0] = self.target[0];
        xi[1] = self.target[1];
        let m = self.mass(&xi);
        let mut damp = self.d.clone();
        for j in 0..2 {
            let (n, _) = self.drives[j].ratio(self.target[j]);
            damp[(j, j)] += self.drives[j].motor.damping() / (n * n);
        }
        (m, damp, self.k.clone(), self.input_matrix(&xi))
    }
}
