//! The closed loop's speed: one orbit of `thesis-4` without logs (world, sensor models,
//! wire bytes, the flight application with its drivers, reference models, filter and
//! telemetry, the ground's decoding, the metrics), on one core.
//!
//! `cargo bench -p host-sim --bench closed_loop`; the speed factor is the orbit's
//! simulated duration over the time per iteration, and is printed at the end.

use criterion::{Criterion, criterion_group, criterion_main};
use host_sim::run::{RunOptions, run};
use host_sim::scenario::Scenario;

fn one_orbit(c: &mut Criterion) {
    let sc = Scenario::built_in("thesis-4").expect("built in");
    let opts = RunOptions {
        seed: 1,
        log: false,
        series_every: 0,
    };
    let duration = run(&sc, opts).expect("run").summary.duration_s;
    let mut g = c.benchmark_group("closed_loop");
    g.sample_size(10);
    g.bench_function("thesis-4 one orbit, no logs", |b| {
        b.iter(|| run(&sc, opts).expect("run"))
    });
    g.finish();
    // Criterion keeps its estimate to itself; time a few more orbits for the factor.
    let n = 5;
    let start = std::time::Instant::now();
    for _ in 0..n {
        std::hint::black_box(run(&sc, opts).expect("run"));
    }
    let per = start.elapsed().as_secs_f64() / f64::from(n);
    println!(
        "thesis-4, one orbit ({duration:.0} s simulated): {per:.3} s per orbit, {:.0}× real time",
        duration / per
    );
}

criterion_group!(benches, one_orbit);
criterion_main!(benches);
