//! One-beam model against MODEL.md §3 and independent computations.

mod common;

use nalgebra::SVector;
use slewgear::model::modes::{clamped_free_modes, clamped_free_roots};
use slewgear::model::OneBeam;
use slewgear::num::gauss_legendre;
use slewgear::sim::engine::Structure;
use slewgear::sim::slew::OneBeamOde;

#[test]
fn reference_frequencies_and_couplings() {
    let s = common::one_beam_study();
    // MODEL.md §8 values; tolerance 1e-6 absolute on the quoted digits
    // (the quoted values are rounded at ~5e-4 rad/s and 5e-6 kg·m, so we
    // check against the closed forms to 1e-6 and the quoted digits loosely).
    let om = s.circular.beam.omegas();
    let quoted = [10.246, 64.213, 179.798];
    let roots: [f64; 3] = [1.8751040687, 4.6940911330, 7.8547574382];
    let (rho, ei, l): (f64, f64, f64) = (0.785, 200e9 * 0.05 * 0.002f64.powi(3) / 12.0, 1.0);
    for i in 0..3 {
        let closed = roots[i].powi(2) * (ei / (rho * l.powi(4))).sqrt();
        assert!(
            (om[i] - closed).abs() < 1e-6,
            "ω{} = {} vs {closed}",
            i + 1,
            om[i]
        );
        assert!((om[i] - quoted[i]).abs() < 6e-4);
    }
    // δᵢ = 2ρL²/(βᵢL)² from the integral ∫ρxφᵢ.
    let delta = s.circular.delta();
    let quoted = [0.44653, 0.07125, 0.02545];
    for i in 0..3 {
        let closed = 2.0 * rho * l * l / roots[i].powi(2);
        assert!((delta[i] - closed).abs() < 1e-6, "δ{}", i + 1);
        assert!((delta[i] - quoted[i]).abs() < 6e-6);
    }
    // I = I_h + ρL³/3.
    assert!((s.circular.joint_inertia() - (0.02 + rho / 3.0)).abs() < 1e-12);
}

#[test]
fn roots_match_published_values_and_high_modes_are_not_the_asymptote() {
    let r = clamped_free_roots(12);
    let published = [1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349];
    for i in 0..4 {
        assert!((r[i] - published[i]).abs() < 1e-9);
    }
    for (i, &x) in r.iter().enumerate() {
        assert!((1.0 + x.cos() * x.cosh()).abs() < 1e-9 * x.cosh());
        // (2i−1)π/2 is only an approximation: the residual e^{−x} offset.
        let asym = (2.0 * (i as f64) + 1.0) * std::f64::consts::FRAC_PI_2;
        if i < 6 {
            assert!((x - asym).abs() > 1e-12);
        }
    }
}

#[test]
fn ten_modes_are_orthonormal_to_1e_9() {
    let l = 1.3;
    let modes = clamped_free_modes(10, l);
    // Independent quadrature: one 200-point Gauss–Legendre rule over [0, L].
    let (x, w) = gauss_legendre(200);
    for i in 0..10 {
        for j in 0..10 {
            let mut s = 0.0;
            let mut k = 0.0;
            for (xk, wk) in x.iter().zip(&w) {
                let xx = 0.5 * l * (xk + 1.0);
                let (a, b) = (modes[i].eval(xx), modes[j].eval(xx));
                s += 0.5 * l * wk * a[0] * b[0];
                k += 0.5 * l * wk * a[2] * b[2];
            }
            let expect = if i == j { 1.0 } else { 0.0 };
            assert!((s / l - expect).abs() < 1e-9, "∫φ{i}φ{j}/L = {}", s / l);
            // Stiffness orthogonality: ∫φᵢ″φⱼ″ = L β⁴ δᵢⱼ.
            let kexp = if i == j {
                l * modes[i].beta.powi(4)
            } else {
                0.0
            };
            assert!((k - kexp).abs() < 1e-9 * modes[i].beta.powi(2) * modes[j].beta.powi(2) * l);
        }
    }
    // Clamped root, free tip: φ(0) = φ′(0) = 0, φ″(L) = φ‴(L) = 0.
    for m in &modes {
        let r = m.eval(0.0);
        assert!(r[0].abs() < 1e-12 && r[1].abs() < 1e-12 * m.beta);
        let t = m.eval(l);
        assert!(t[2].abs() < 1e-8 * m.beta.powi(2) && t[3].abs() < 1e-8 * m.beta.powi(3));
    }
}

fn with_payload(mp: f64, jp: f64) -> OneBeam {
    let mut p = common::one_beam_problem();
    if let Some(slewgear::problem::PlantSpec::OneBeam(o)) = &mut p.plant {
        o.payload = Some(slewgear::problem::PayloadSpec {
            mass_kg: mp,
            inertia_kg_m2: jp,
        });
    }
    slewgear::study::OneBeamStudy::new(&p).unwrap().circular
}

#[test]
fn payload_enters_the_mass_matrix_from_the_integrals() {
    let (mp, jp) = (0.2, 0.003);
    let p = with_payload(mp, jp);
    let bare = with_payload(0.0, 0.0);
    let l = 1.0;
    let tip: Vec<f64> = p.beam.modes.iter().map(|m| m.eval(l)[0]).collect();
    let slope: Vec<f64> = p.beam.modes.iter().map(|m| m.eval(l)[1]).collect();
    assert!((p.m[(0, 0)] - bare.m[(0, 0)] - (mp * l * l + jp)).abs() < 1e-12);
    for i in 0..3 {
        assert!(
            (p.m[(0, i + 1)] - bare.m[(0, i + 1)] - (mp * l * tip[i] + jp * slope[i])).abs()
                < 1e-12
        );
        for j in 0..3 {
            let add = mp * tip[i] * tip[j] + jp * slope[i] * slope[j];
            assert!((p.m[(i + 1, j + 1)] - bare.m[(i + 1, j + 1)] - add).abs() < 1e-12);
        }
    }
    // φᵢ(L) = ±2 for clamped–free modes (classic result).
    for t in tip {
        assert!((t.abs() - 2.0).abs() < 1e-9);
    }
    // Not diagonal any more.
    assert!(p.m[(1, 2)].abs() > 1e-3);
}

/// The rotor's kinetic energy T_r = ½ Im θ̇²/n(θ)² in Lagrange's equation
/// (derivatives by central differences of T_r itself) must give the same
/// joint torque as the direct torque formula of MODEL.md §2.
#[test]
fn lagrangian_route_matches_the_direct_torque_route() {
    let s = common::one_beam_study();
    let plant = &s.noncircular;
    let m = plant.drive.motor;
    let tr = |th: f64, w: f64| 0.5 * m.im * w * w / plant.drive.ratio(th).0.powi(2);
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..50 {
        let th = -0.05 + 1.65 * rnd();
        let w = 2.0 * rnd() - 1.0;
        let acc = 20.0 * rnd() - 10.0;
        let ea = 48.0 * rnd() - 24.0;
        let (h, hw) = (1e-5, 1e-4);
        // p = ∂T_r/∂θ̇; d/dt p = ∂p/∂θ θ̇ + ∂p/∂θ̇ θ̈.
        let p = |a: f64, b: f64| (tr(a, b + hw) - tr(a, b - hw)) / (2.0 * hw);
        let dp_dth = (p(th + h, w) - p(th - h, w)) / (2.0 * h);
        let dp_dw = (p(th, w + hw) - p(th, w - hw)) / (2.0 * hw);
        let dtr_dth = (tr(th + h, w) - tr(th - h, w)) / (2.0 * h);
        let el = dp_dth * w + dp_dw * acc - dtr_dth;
        let (n, dn) = plant.drive.ratio(th);
        // Generalised force of the motor torque through the train: τm/n.
        let rate_m = w / n;
        let tau_m = m.kt * m.current(ea, rate_m) - m.cv * rate_m;
        let lagrange = tau_m / n - el;
        let direct = m.joint_torque(ea, n, dn, w, acc);
        // FD of a quadratic-in-w energy: errors O(h²)·|T_r‴| ≈ 1e-8 relative.
        assert!(
            (lagrange - direct).abs() < 1e-6 * direct.abs().max(1.0),
            "{lagrange} vs {direct}"
        );
    }
}

/// The simulator's accelerations satisfy the beam-side equations
/// M ξ̈ + D ξ̇ + K ξ = [τs, 0, …] with τs from the direct torque formula.
#[test]
fn simulator_accelerations_satisfy_the_structure_equations() {
    let s = common::one_beam_study();
    let plant = &s.noncircular;
    let g = s.lqr.g0.clone();
    let ode = OneBeamOde::<4>::new(plant, &g);
    let xi = SVector::<f64, 4>::new(0.7, 0.01, -0.002, 0.0005);
    let v = SVector::<f64, 4>::new(0.4, 0.1, 0.05, -0.3);
    let (acc, [ea], [(n, dn)]) = ode.accelerations(&xi, &v);
    let m = nalgebra::SMatrix::<f64, 4, 4>::from_fn(|i, j| plant.m[(i, j)]);
    let k = nalgebra::SMatrix::<f64, 4, 4>::from_fn(|i, j| plant.k[(i, j)]);
    let lhs = m * acc + k * xi;
    let tau = plant.drive.motor.joint_torque(ea, n, dn, v[0], acc[0]);
    assert!((lhs[0] - tau).abs() < 1e-12 * tau.abs().max(1.0));
    for i in 1..4 {
        assert!(
            lhs[i].abs() < 1e-10 * lhs[0].abs().max(1.0),
            "row {i}: {}",
            lhs[i]
        );
    }
}
