//! The two-beam slew (MODEL.md §4, §6): the exact Lagrange equations of
//! [`TwoBeam`] on fixed-size types (M assembled from its four constant
//! coefficient matrices, Cholesky per evaluation, no allocation), with
//! saturated two-input output feedback and per-joint metrics.

use super::engine::{Slew, SlewMetrics, SlewTrace, Structure};
use super::slew::{RunOptions, SimError, SimSettings};
use crate::gear::SlewGear;
use crate::model::{Motor, TwoBeam};
use nalgebra::{DMatrix, SMatrix, SVector};

/// Augmented integrals: tip ISE ×2, quadratic index, electrical energy ×2,
/// motor angles ×2, driving-gear angles ×2.
pub const AUG2: usize = 9;

/// The closed loop on fixed-size types.
pub struct TwoBeamOde<const D: usize> {
    m0: SMatrix<f64, D, D>,
    mc: SMatrix<f64, D, D>,
    msw: SMatrix<f64, D, D>,
    msb: SMatrix<f64, D, D>,
    /// e1 and b̄ placed at the q1 and q2 positions of ξ.
    e1: SVector<f64, D>,
    bb: SVector<f64, D>,
    /// Tip rows of link 1 and link 2 over ξ.
    tips: [SVector<f64, D>; 2],
    /// Rows of ξ of link 1's and link 2's modal coordinates.
    links: [std::ops::Range<usize>; 2],
    k: SVector<f64, D>,
    damp: SVector<f64, D>,
    f_pos: SMatrix<f64, 2, D>,
    f_vel: SMatrix<f64, 2, D>,
    /// The references the feedback follows on the current leg.
    reference: std::cell::Cell<[f64; 2]>,
    motors: [Motor; 2],
    gears: [SlewGear; 2],
}

impl<const D: usize> TwoBeamOde<D> {
    pub fn new(p: &TwoBeam, g: &DMatrix<f64>) -> Self {
        let (n1, n2) = (p.n1(), p.n2());
        let f = g * &p.cf;
        let mut e1 = SVector::zeros();
        let mut bb = SVector::zeros();
        let mut tip1 = SVector::zeros();
        let mut tip2 = SVector::zeros();
        for i in 0..n1 {
            e1[2 + i] = p.e1[i];
            tip1[2 + i] = p.e1[i];
        }
        for i in 0..n2 {
            bb[2 + n1 + i] = p.bbar[i];
            tip2[2 + n1 + i] = p.e2[i];
        }
        TwoBeamOde {
            m0: SMatrix::from_fn(|i, j| p.m0[(i, j)]),
            mc: SMatrix::from_fn(|i, j| p.mc[(i, j)]),
            msw: SMatrix::from_fn(|i, j| p.msw[(i, j)]),
            msb: SMatrix::from_fn(|i, j| p.msb[(i, j)]),
            e1,
            bb,
            tips: [tip1, tip2],
            links: [2..2 + n1, 2 + n1..2 + n1 + n2],
            k: SVector::from_fn(|i, _| p.k[(i, i)]),
            damp: SVector::from_fn(|i, _| p.d[(i, i)]),
            f_pos: SMatrix::from_fn(|r, i| f[(r, i)]),
            f_vel: SMatrix::from_fn(|r, i| f[(r, D + i)]),
            reference: std::cell::Cell::new(
                [0, 1].map(|j| p.shaper.reference(p.start[j], p.target[j], 0.0)),
            ),
            motors: [p.drives[0].motor, p.drives[1].motor],
            gears: [p.drives[0].gear.clone(), p.drives[1].gear.clone()],
        }
    }
}

impl<const D: usize> Structure<D, 2> for TwoBeamOde<D> {
    #[inline]
    fn ratios(&self, xi: &SVector<f64, D>) -> [(f64, f64); 2] {
        let mut out = [(0.0, 0.0); 2];
        for j in 0..2 {
            let (ng, dng) = self.gears[j].ratio(xi[j]);
            out[j] = (self.motors[j].np * ng, self.motors[j].np * dng);
        }
        out
    }

    #[inline]
    fn voltages(&self, xi: &SVector<f64, D>, v: &SVector<f64, D>) -> [f64; 2] {
        let mut e = *xi;
        let r = self.reference.get();
        e[0] -= r[0];
        e[1] -= r[1];
        let u = -(self.f_pos * e + self.f_vel * v);
        [self.motors[0].saturate(u[0]), self.motors[1].saturate(u[1])]
    }

    /// ξ̈, voltages and ratios at a state (MODEL.md §4 equations).
    #[inline]
    fn accelerations(
        &self,
        xi: &SVector<f64, D>,
        v: &SVector<f64, D>,
    ) -> (SVector<f64, D>, [f64; 2], [(f64, f64); 2]) {
        let (s, c) = xi[1].sin_cos();
        let w1 = self.e1.dot(xi);
        let b2 = self.bb.dot(xi);
        let rat = self.ratios(xi);
        let ea = self.voltages(xi, v);
        // Only the lower triangle: the solve reads no more (same sums, in
        // the same order, as the whole matrix expression).
        let (sw, sb) = (s * w1, s * b2);
        let mut m = SMatrix::<f64, D, D>::zeros();
        for j in 0..D {
            for i in j..D {
                m[(i, j)] = self.m0[(i, j)] + self.mc[(i, j)] * c + self.msw[(i, j)] * sw
                    - self.msb[(i, j)] * sb;
            }
        }
        let mcv = self.mc * v;
        let mswv = self.msw * v;
        let msbv = self.msb * v;
        // (∂M/∂θ2) ξ̇, (∂M/∂W1) ξ̇, (∂M/∂B2) ξ̇.
        let p_th2 = mcv * (-s) + mswv * (c * w1) - msbv * (c * b2);
        let p_w1 = mswv * s;
        let p_b2 = msbv * (-s);
        let (w1dot, b2dot) = (self.e1.dot(v), self.bb.dot(v));
        let mut cv = p_th2 * v[1] + p_w1 * w1dot + p_b2 * b2dot;
        cv -= (self.e1 * v.dot(&p_w1) + self.bb * v.dot(&p_b2)) * 0.5;
        cv[1] -= 0.5 * v.dot(&p_th2);
        let mut f = -(cv + self.k.component_mul(xi) + self.damp.component_mul(v));
        for j in 0..2 {
            let (n, dn) = rat[j];
            let mo = &self.motors[j];
            m[(j, j)] += mo.im / (n * n);
            // Rotor: Ṁ term −2Im n′θ̇²/n³ minus ½ of the same ⇒ −Im n′θ̇²/n³.
            f[j] += mo.im * dn * v[j] * v[j] / (n * n * n);
            f[j] += mo.kt * ea[j] / (mo.ra * n) - mo.damping() * v[j] / (n * n);
        }
        let acc = crate::num::spd_solve(&m, &f).unwrap_or(SVector::from_element(f64::NAN));
        (acc, ea, rat)
    }

    fn tip_rows(&self) -> &[SVector<f64, D>; 2] {
        &self.tips
    }
    fn motors(&self) -> &[Motor; 2] {
        &self.motors
    }
    fn set_reference(&self, reference: [f64; 2]) {
        self.reference.set(reference);
    }
    fn link_modes(&self, j: usize) -> std::ops::Range<usize> {
        self.links[j].clone()
    }
}

/// One run from the rest start (or `init`, a given [ξ; ξ̇]) over the
/// horizon (or `horizon`).
#[allow(clippy::too_many_arguments)] // the run's inputs
fn run_fixed<const D: usize, const M: usize, const N: usize>(
    p: &TwoBeam,
    g: &DMatrix<f64>,
    q_diag: &[f64],
    r: [f64; 2],
    settings: &SimSettings,
    opts: RunOptions<'_>,
    init: Option<&[f64]>,
    horizon: Option<f64>,
) -> Result<(SlewMetrics, SlewTrace), SimError> {
    let ode = TwoBeamOde::<D>::new(p, g);
    let horizon = horizon.unwrap_or(p.horizon);
    let (q_pos, q_vel) = Slew::<D, 2>::weights(q_diag);
    let slew = Slew {
        start: p.start,
        target: p.target,
        required_time: p.required_time,
        horizon,
        shaper: &p.shaper,
        joint_ranges: [0, 1].map(|j| p.drives[j].gear.joint_range()),
        q_pos,
        q_vel,
        r,
        tip_limits: [p.link1.length, p.link2.length],
    };
    Ok(super::engine::run::<_, D, 2, M, N>(&ode, &slew, settings, opts, init)?.into_parts())
}

macro_rules! dispatch_dof {
    ($dof:expr, $f:ident, $($arg:expr),*) => {
        match $dof {
            4 => $f::<4, { 2 * 4 }, { 2 * 4 + AUG2 }>($($arg),*),
            5 => $f::<5, { 2 * 5 }, { 2 * 5 + AUG2 }>($($arg),*),
            6 => $f::<6, { 2 * 6 }, { 2 * 6 + AUG2 }>($($arg),*),
            7 => $f::<7, { 2 * 7 }, { 2 * 7 + AUG2 }>($($arg),*),
            8 => $f::<8, { 2 * 8 }, { 2 * 8 + AUG2 }>($($arg),*),
            9 => $f::<9, { 2 * 9 }, { 2 * 9 + AUG2 }>($($arg),*),
            10 => $f::<10, { 2 * 10 }, { 2 * 10 + AUG2 }>($($arg),*),
            11 => $f::<11, { 2 * 11 }, { 2 * 11 + AUG2 }>($($arg),*),
            12 => $f::<12, { 2 * 12 }, { 2 * 12 + AUG2 }>($($arg),*),
            13 => $f::<13, { 2 * 13 }, { 2 * 13 + AUG2 }>($($arg),*),
            14 => $f::<14, { 2 * 14 }, { 2 * 14 + AUG2 }>($($arg),*),
            d => Err(SimError::TooManyModes(d - 2)),
        }
    };
}

/// The reference slew of a two-beam plant with gains G (2 × outputs).
pub fn simulate_two_beam(
    p: &TwoBeam,
    g: &DMatrix<f64>,
    q_diag: &[f64],
    r: [f64; 2],
    settings: &SimSettings,
) -> Result<SlewMetrics, SimError> {
    simulate_two_beam_with(p, g, q_diag, r, settings, RunOptions::default()).map(|(r, _)| r)
}

/// As [`simulate_two_beam`], with replay, step recording and histories.
pub fn simulate_two_beam_with(
    p: &TwoBeam,
    g: &DMatrix<f64>,
    q_diag: &[f64],
    r: [f64; 2],
    settings: &SimSettings,
    opts: RunOptions<'_>,
) -> Result<(SlewMetrics, SlewTrace), SimError> {
    if g.nrows() != 2 || g.ncols() != p.cf.nrows() {
        return Err(SimError::GainShape(g.nrows(), g.ncols(), p.cf.nrows()));
    }
    for j in 0..2 {
        super::slew::check_ratio(&p.drives[j], p.start[j], p.target[j])?;
    }
    dispatch_dof!(
        p.dof(),
        run_fixed,
        p,
        g,
        q_diag,
        r,
        settings,
        opts,
        None,
        None
    )
}

/// Integrates from a given [ξ; ξ̇] over `horizon` (for energy tests);
/// returns the final [ξ; ξ̇].
pub fn integrate_two_beam_from(
    p: &TwoBeam,
    g: &DMatrix<f64>,
    init: &[f64],
    horizon: f64,
    settings: &SimSettings,
) -> Result<Vec<f64>, SimError> {
    let q = vec![0.0; 2 * p.dof()];
    dispatch_dof!(
        p.dof(),
        run_fixed,
        p,
        g,
        &q,
        [0.0, 0.0],
        settings,
        RunOptions::default(),
        Some(init),
        Some(horizon)
    )
    .map(|(_, t)| t.final_state)
}
