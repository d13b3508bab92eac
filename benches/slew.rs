//! One reference slew (T = 10 s, optimisation accuracy rtol 1e-7) of the
//! one-beam problem: noncircular pair c1 = 1.2, c2 = 1.2 + π/4 with G₀, and
//! the scaling with 3, 6 and 12 modes, with each integrator; the
//! verification slew before (DOPRI5, 1e-9) and now (DOP853 or the
//! exponential Lawson5, 1e-10); one two-beam reference slew with each
//! integrator.

use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, BenchmarkGroup, Criterion};
use slewgear::problem::{self, PlantSpec};
use slewgear::sim::integrator::Method;
use slewgear::sim::two_beam::{simulate_two_beam, simulate_two_beam_with};
use slewgear::sim::{simulate_one_beam, RunOptions, SimSettings};
use slewgear::study::OneBeamStudy;
use std::hint::black_box;
use std::path::Path;

fn study(modes: usize) -> OneBeamStudy {
    let mut p = problem::load(Path::new("problems/one_beam.json")).unwrap();
    if let Some(PlantSpec::OneBeam(o)) = &mut p.plant {
        o.beam.modes = modes;
    }
    let dof = 1 + modes;
    if let Some(c) = &mut p.control {
        let mut q = vec![1.0];
        q.extend(std::iter::repeat_n(100.0, modes));
        q.extend(std::iter::repeat_n(1.0, dof));
        c.lqr.q_diag = q;
    }
    OneBeamStudy::new(&p).unwrap()
}

/// The study's settings with another integrator (and its dense sampling)
/// or tolerance.
fn with(base: &SimSettings, method: Method, rtol: f64) -> SimSettings {
    SimSettings {
        integrator: method,
        samples_per_step: method.samples_per_step(),
        rtol,
        atol: base.atol * rtol / base.rtol,
        ..base.clone()
    }
}

/// Benchmarks one slew of the study's noncircular plant with G₀.
fn bench_one(
    group: &mut BenchmarkGroup<'_, WallTime>,
    name: String,
    s: &OneBeamStudy,
    set: &SimSettings,
) {
    let g = s.lqr.g0.clone();
    group.bench_function(name, |b| {
        b.iter(|| {
            black_box(
                simulate_one_beam(
                    &s.noncircular,
                    &g,
                    &s.q_diag,
                    s.r,
                    set,
                    RunOptions::default(),
                )
                .unwrap(),
            )
        })
    });
}

fn bench_slew(c: &mut Criterion) {
    let mut group = c.benchmark_group("one_beam_slew");
    for modes in [3, 6, 12] {
        let s = study(modes);
        for method in [Method::Dopri5, Method::Dop853, Method::Lawson5] {
            let set = with(&s.settings, method, 1e-7);
            let name = format!("noncircular_{modes}_modes_{}", method.name());
            bench_one(&mut group, name, &s, &set);
        }
    }
    let s = study(3);
    let g = s.lqr.g0.clone();
    group.bench_function("circular_3_modes", |b| {
        b.iter(|| black_box(s.simulate(&s.circular, &g, RunOptions::default()).unwrap()))
    });
    // Verification slews: DOPRI5 at rtol 1e-9 (before) and DOP853 at 1e-10.
    for (method, rtol) in [
        (Method::Dopri5, 1e-9),
        (Method::Dop853, 1e-10),
        (Method::Lawson5, 1e-10),
    ] {
        let set = with(&s.settings, method, rtol);
        let name = format!("verification_3_modes_{}_{rtol:.0e}", method.name());
        bench_one(&mut group, name, &s, &set);
    }
    // Replays of a recorded run's steps: what a design run's difference
    // columns and trials run. With the study's default integrator (DOPRI5):
    // the plain replay, the one that also reads the windowed maxima at the
    // base run's candidate peaks, and that one without the motion signals
    // (since session 27; the objective weighs no motion peak). With lawson5
    // (what `auto` chooses for one_beam since session 29): the scoring slew
    // adaptive (a base point, a fresh trial) and as a replay reading the
    // candidate peaks.
    let l5 = with(&s.settings, Method::Lawson5, 1e-7);
    let record = |set: &SimSettings| {
        let opts = RunOptions {
            record_steps: true,
            ..RunOptions::default()
        };
        let (base, trace) =
            simulate_one_beam(&s.noncircular, &g, &s.q_diag, s.r, set, opts).unwrap();
        (trace.steps, [base.joint.windows.probes.clone()])
    };
    let (steps, probes) = record(&s.settings);
    let (l5_steps, l5_probes) = record(&l5);
    for (name, set, replay, probes, without_motion) in [
        (
            "noncircular_3_modes_replay",
            &s.settings,
            Some(&steps),
            None,
            false,
        ),
        (
            "noncircular_3_modes_replay_probes",
            &s.settings,
            Some(&steps),
            Some(&probes[..]),
            false,
        ),
        (
            "noncircular_3_modes_scoring_replay",
            &s.settings,
            Some(&steps),
            Some(&probes[..]),
            true,
        ),
        ("noncircular_3_modes_lawson5_scoring", &l5, None, None, true),
        (
            "noncircular_3_modes_lawson5_scoring_replay",
            &l5,
            Some(&l5_steps),
            Some(&l5_probes[..]),
            true,
        ),
    ] {
        group.bench_function(name, |b| {
            b.iter(|| {
                let opts = RunOptions {
                    replay,
                    probes,
                    without_motion,
                    ..RunOptions::default()
                };
                black_box(simulate_one_beam(&s.noncircular, &g, &s.q_diag, s.r, set, opts).unwrap())
            })
        });
    }
    group.finish();
    let p2 = problem::load(Path::new("problems/two_beam.json")).unwrap();
    let s2 = slewgear::study::TwoBeamStudy::new(&p2).unwrap();
    let mut g2 = c.benchmark_group("two_beam_slew");
    g2.sample_size(20);
    for method in [Method::Dopri5, Method::Dop853, Method::Lawson5] {
        let set = with(&s2.settings, method, 1e-7);
        g2.bench_function(
            format!("noncircular_3_plus_3_modes_{}", method.name()),
            |b| {
                b.iter(|| {
                    black_box(
                        simulate_two_beam(&s2.noncircular, &s2.lqr.g0, &s2.q_diag, s2.r, &set)
                            .unwrap(),
                    )
                })
            },
        );
    }
    // What a design run's slews are (two_beam's objective weighs no motion
    // peak): lawson5 without the motion signals.
    let set = with(&s2.settings, Method::Lawson5, 1e-7);
    g2.bench_function("noncircular_3_plus_3_modes_lawson5_scoring", |b| {
        let opts = RunOptions {
            without_motion: true,
            ..RunOptions::default()
        };
        b.iter(|| {
            black_box(
                simulate_two_beam_with(&s2.noncircular, &s2.lqr.g0, &s2.q_diag, s2.r, &set, opts)
                    .unwrap(),
            )
        })
    });
    g2.finish();
}

criterion_group!(benches, bench_slew);
criterion_main!(benches);
