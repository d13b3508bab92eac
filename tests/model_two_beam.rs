//! The two-beam model of MODEL.md §4 against its consequences: energy
//! conservation, a positive definite M, the Coriolis vector against finite
//! differences of M, and reduction to the one-beam model.

mod common;

use nalgebra::{DMatrix, DVector};
use slewgear::gear::SlewGear;
use slewgear::model::{OneBeam, TwoBeam};
use slewgear::problem::{PlantSpec, ProblemSpec, TwoBeamSpec};
use slewgear::sim::engine::Structure;
use slewgear::sim::two_beam::{integrate_two_beam_from, simulate_two_beam};
use slewgear::sim::SimSettings;

fn spec(p: &ProblemSpec) -> TwoBeamSpec {
    match &p.plant {
        Some(PlantSpec::TwoBeam(t)) => t.clone(),
        _ => unreachable!(),
    }
}

fn plant(p: &ProblemSpec, t: &TwoBeamSpec, circular: bool) -> TwoBeam {
    let gears = [0, 1].map(|k| SlewGear::from_spec(&p.pairs[k], &p.slew.joints[k], circular));
    TwoBeam::new(t, &p.slew, gears)
}

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn sym(&mut self, a: f64) -> f64 {
        a * (2.0 * self.next() - 1.0)
    }
}

/// A random state in the working range: joint angles over the design
/// range, modal coordinates up to 2 cm of tip deflection, rates to 1 rad/s.
fn random_state(p: &TwoBeam, rng: &mut Lcg) -> (Vec<f64>, Vec<f64>) {
    let dof = p.dof();
    let mut xi = vec![0.0; dof];
    let mut v = vec![0.0; dof];
    xi[0] = -0.05 + 1.7 * rng.next();
    xi[1] = -0.05 + 1.7 * rng.next();
    for i in 2..dof {
        xi[i] = rng.sym(0.005 / (i as f64 - 1.0));
        v[i] = rng.sym(0.2);
    }
    v[0] = rng.sym(1.0);
    v[1] = rng.sym(1.0);
    (xi, v)
}

#[test]
fn energy_is_conserved_without_input_or_damping() {
    let p = common::two_beam_problem();
    let mut t = spec(&p);
    for d in &mut t.drives {
        d.motor.viscous_drag_n_m_s_per_rad = 0.0;
        d.motor.back_emf_v_s_per_rad = 0.0;
    }
    let tb = plant(&p, &t, true);
    let dof = tb.dof();
    let mut init = vec![0.0; 2 * dof];
    init[0] = 0.3;
    init[1] = 0.8;
    init[2] = 0.004;
    init[5] = -0.002;
    init[dof] = 0.6;
    init[dof + 1] = -0.9;
    init[dof + 3] = 0.05;
    init[dof + 6] = -0.03;
    let g = DMatrix::zeros(2, tb.cf.nrows());
    let tight = SimSettings {
        rtol: 1e-12,
        atol: 1e-14,
        max_steps: 2_000_000,
        ..SimSettings::default()
    };
    let fin = integrate_two_beam_from(&tb, &g, &init, 5.0, &tight).unwrap();
    let e = |s: &[f64]| {
        let (k, v) = tb.energy(&s[..dof], &s[dof..]);
        k + v
    };
    let (e0, e1) = (e(&init), e(&fin));
    let drift = ((e1 - e0) / e0).abs();
    println!("relative energy drift over 5 s: {drift:e} (E = {e0:e} J)");
    // Tolerance 1e-9 (the issue's): the integrator's error at rtol 1e-12
    // over ~70 000 steps stays well below it.
    assert!(
        drift < 1e-9,
        "relative energy drift {drift:e} ({e0} → {e1})"
    );
    // And the motion is not trivial: the joints moved.
    assert!((fin[0] - init[0]).abs() > 0.1);
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let p = common::two_beam_problem();
    let tb = plant(&p, &spec(&p), false);
    let mut rng = Lcg(3);
    for _ in 0..200 {
        let (xi, _) = random_state(&tb, &mut rng);
        let m = tb.mass(&xi);
        assert!((&m - m.transpose()).norm() < 1e-14 * m.norm());
        let min = m.symmetric_eigenvalues().min();
        assert!(min > 0.0, "λmin = {min} at {xi:?}");
    }
}

#[test]
fn coriolis_vector_matches_finite_differences_of_the_mass_matrix() {
    let p = common::two_beam_problem();
    let tb = plant(&p, &spec(&p), false);
    let dof = tb.dof();
    let mut rng = Lcg(11);
    for _ in 0..50 {
        let (xi, v) = random_state(&tb, &mut rng);
        let vv = DVector::from_column_slice(&v);
        let h = 1e-6;
        let shifted = |dir: &[f64], s: f64| -> DMatrix<f64> {
            let x: Vec<f64> = xi.iter().zip(dir).map(|(a, b)| a + s * b).collect();
            tb.mass(&x)
        };
        // Ṁξ̇ = d/dt M(ξ + tξ̇) at t = 0.
        let mdot = (shifted(&v, h) - shifted(&v, -h)) / (2.0 * h);
        let mut c = &mdot * &vv;
        for k in 0..dof {
            let mut e = vec![0.0; dof];
            e[k] = 1.0;
            let dm = (shifted(&e, h) - shifted(&e, -h)) / (2.0 * h);
            c[k] -= 0.5 * vv.dot(&(&dm * &vv));
        }
        let analytic = tb.coriolis(&xi, &v);
        // Central differences: O(h²) truncation ~1e-12, round-off ~1e-16/h.
        let err = (&analytic - &c).norm();
        assert!(
            err < 1e-7 * c.norm().max(1e-3),
            "‖Δc‖ = {err:e} vs ‖c‖ = {:e}",
            c.norm()
        );
    }
}

#[test]
fn without_link_two_the_model_reduces_to_the_one_beam_blocks() {
    let p2 = common::two_beam_problem();
    let mut t = spec(&p2);
    t.link2.density_kg_m3 = 0.0;
    t.joint_hub.mass_kg = 0.0;
    t.joint_hub.inertia_kg_m2 = 0.0;
    t.payload.mass_kg = 0.0;
    t.payload.inertia_kg_m2 = 0.0;
    let tb = plant(&p2, &t, false);
    // The one-beam plant of link 1 with the same drive and pair.
    let mut p1 = common::one_beam_problem();
    if let Some(PlantSpec::OneBeam(o)) = &mut p1.plant {
        o.beam = t.link1.clone();
        o.hub_inertia_kg_m2 = t.hub_inertia_kg_m2;
        o.drive = t.drives[0].clone();
        o.sensors = t.sensors[0].clone();
    }
    let gear = SlewGear::from_spec(&p2.pairs[0], &p2.slew.joints[0], false);
    let ob = OneBeam::new(
        match &p1.plant {
            Some(PlantSpec::OneBeam(o)) => o,
            _ => unreachable!(),
        },
        &p1.slew,
        gear,
    );
    let n1 = tb.n1();
    // Map one-beam index k to two-beam index: θ → θ1 (0), qᵢ → 2 + i.
    let map = |k: usize| if k == 0 { 0 } else { 1 + k };
    let mut rng = Lcg(5);
    for _ in 0..20 {
        let (xi, v) = random_state(&tb, &mut rng);
        let m2 = tb.mass(&xi);
        let c2 = tb.coriolis(&xi, &v);
        let (n, dn) = ob.drive.ratio(xi[0]);
        let im = ob.drive.motor.im;
        for a in 0..=n1 {
            for b in 0..=n1 {
                let mut m1 = ob.m[(a, b)];
                if a == 0 && b == 0 {
                    m1 += im / (n * n);
                }
                assert!(
                    (m2[(map(a), map(b))] - m1).abs() < 1e-12 * m1.abs().max(1e-6),
                    "M[{a},{b}]"
                );
                assert!(
                    (tb.k[(map(a), map(b))] - ob.k[(a, b)]).abs()
                        < 1e-9 * ob.k[(a, b)].abs().max(1.0)
                );
            }
        }
        // c: the one-beam model's only velocity-quadratic term is the
        // rotor's −Im n′θ̇²/n³ (moved to the left: +Im n′θ̇²/n³ … with sign
        // as in C̃θ̇ = −Im n′θ̇²/n³).
        let c1 = -im * dn * v[0] * v[0] / (n * n * n);
        assert!(
            (c2[0] - c1).abs() < 1e-12 * c1.abs().max(1e-9),
            "c[θ1] {} vs {c1}",
            c2[0]
        );
        for i in 0..n1 {
            assert!(c2[2 + i].abs() < 1e-12, "c[q1{i}] = {}", c2[2 + i]);
        }
    }
    // B: motor 1 acts on θ1 alone with Kt/(Ra n1), as b of the one beam.
    let mut rng = Lcg(8);
    for _ in 0..5 {
        let (xi, _) = random_state(&tb, &mut rng);
        let b2 = tb.input_matrix(&xi);
        let (n, _) = ob.drive.ratio(xi[0]);
        let b1 = ob.drive.motor.kt / (ob.drive.motor.ra * n);
        assert!((b2[(0, 0)] - b1).abs() < 1e-14 * b1);
        for i in 0..n1 {
            assert_eq!(b2[(2 + i, 0)], 0.0);
        }
    }
}

#[test]
fn fixed_size_kernel_agrees_with_the_reference_equations() {
    let p = common::two_beam_problem();
    let tb = plant(&p, &spec(&p), false);
    let dof = tb.dof();
    assert_eq!(dof, 8);
    let g = DMatrix::from_fn(2, tb.cf.nrows(), |i, j| {
        0.1 * (i as f64 + 1.0) + 0.01 * j as f64
    });
    let ode = slewgear::sim::two_beam::TwoBeamOde::<8>::new(&tb, &g);
    let mut rng = Lcg(9);
    for _ in 0..20 {
        let (xi, v) = random_state(&tb, &mut rng);
        let xs = nalgebra::SVector::<f64, 8>::from_column_slice(&xi);
        let vs = nalgebra::SVector::<f64, 8>::from_column_slice(&v);
        let (acc, ea, _) = ode.accelerations(&xs, &vs);
        let reference = tb.accelerations(&xi, &v, ea);
        for i in 0..dof {
            assert!(
                (acc[i] - reference[i]).abs() < 1e-9 * reference.norm().max(1.0),
                "ξ̈[{i}]"
            );
        }
    }
}

#[test]
fn reference_two_beam_slew_with_lqr_gains_settles() {
    let p = common::two_beam_problem();
    let s = slewgear::study::TwoBeamStudy::new(&p).unwrap();
    assert!(s.lqr.care.relative_residual < 1e-9);
    assert_eq!(s.lqr.g0.shape(), (2, 10));
    let r = simulate_two_beam(&s.circular, &s.lqr.g0, &s.q_diag, s.r, &s.settings).unwrap();
    for j in &r.joints {
        assert!(j.settling_time.is_some_and(|t| t < 6.0), "{j:?}");
        assert!(j.gear_range_exit.is_none());
    }
}

/// A study runs only plants of its own structure: a two-beam plant in a
/// one-beam study (other weights, other gain shape) is a typed error, not
/// a panic or a slew with the wrong weights — and the other way round.
#[test]
fn a_study_refuses_a_plant_of_another_structure() {
    use slewgear::sim::{RunOptions, SimError};
    use slewgear::study::Study;
    let one = Study::new(&common::one_beam_problem()).unwrap();
    let two = Study::new(&common::two_beam_problem()).unwrap();
    for (study, plant, g) in [
        (&one, two.circular(), two.lqr().g0.clone()),
        (&two, one.circular(), one.lqr().g0.clone()),
    ] {
        let r = study.run(&plant, &g, RunOptions::default(), None);
        assert!(
            matches!(r, Err(SimError::StructureMismatch(..))),
            "{:?}",
            r.err()
        );
    }
}
