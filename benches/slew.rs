//! One reference slew (T = 10 s, optimisation accuracy rtol 1e-7) of the
//! one-beam problem: noncircular pair c1 = 1.2, c2 = 1.2 + π/4 with G₀, and
//! the scaling with 3, 6 and 12 modes; one two-beam reference slew.

use criterion::{criterion_group, criterion_main, Criterion};
use slewgear::problem::{self, PlantSpec};
use slewgear::sim::RunOptions;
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

fn bench_slew(c: &mut Criterion) {
    let mut group = c.benchmark_group("one_beam_slew");
    for modes in [3, 6, 12] {
        let s = study(modes);
        let g = s.lqr.g0.clone();
        group.bench_function(format!("noncircular_{modes}_modes"), |b| {
            b.iter(|| {
                black_box(
                    s.simulate(&s.noncircular, &g, RunOptions::default())
                        .unwrap(),
                )
            })
        });
    }
    let s = study(3);
    let g = s.lqr.g0.clone();
    group.bench_function("circular_3_modes", |b| {
        b.iter(|| black_box(s.simulate(&s.circular, &g, RunOptions::default()).unwrap()))
    });
    let (_, trace) = s
        .simulate(
            &s.noncircular,
            &g,
            RunOptions {
                record_steps: true,
                ..RunOptions::default()
            },
        )
        .unwrap();
    group.bench_function("noncircular_3_modes_replay", |b| {
        b.iter(|| {
            black_box(
                s.simulate(
                    &s.noncircular,
                    &g,
                    RunOptions {
                        replay: Some(&trace.steps),
                        ..RunOptions::default()
                    },
                )
                .unwrap(),
            )
        })
    });
    group.finish();
    let p2 = problem::load(Path::new("problems/two_beam.json")).unwrap();
    let s2 = slewgear::study::TwoBeamStudy::new(&p2).unwrap();
    let mut g2 = c.benchmark_group("two_beam_slew");
    g2.sample_size(20);
    g2.bench_function("noncircular_3_plus_3_modes", |b| {
        b.iter(|| black_box(s2.simulate(&s2.noncircular, &s2.lqr.g0).unwrap()))
    });
    g2.finish();
}

criterion_group!(benches, bench_slew);
criterion_main!(benches);
