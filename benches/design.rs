//! The whole one-beam design run (cases 3 and 4 optimised, four cases
//! verified) on the machine's threads and on one thread.

use criterion::{criterion_group, criterion_main, Criterion};
use slewgear::design::{run_design, DesignOptions};
use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

fn bench(c: &mut Criterion) {
    let p = slewgear::problem::load(Path::new("problems/one_beam.json")).unwrap();
    // The runs' output folder, removed when the guard drops after the
    // benchmarks.
    let tmp = tempfile::Builder::new()
        .prefix("slewgear_bench_design_")
        .tempdir()
        .unwrap();
    let opts = DesignOptions::new(tmp.path().join("out"));
    let mut g = c.benchmark_group("design_run");
    g.sample_size(10).measurement_time(Duration::from_secs(40));
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        g.bench_function(format!("one_beam_{threads}_threads"), |b| {
            b.iter(|| pool.install(|| black_box(run_design(&p, &opts, &mut |_, _| {}).unwrap())))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
