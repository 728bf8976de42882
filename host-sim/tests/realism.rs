//! The realism options against independent expectations.

use host_sim::run::{RunOptions, run};
use host_sim::scenario::Scenario;

fn mean_error_deg(series: &[host_sim::record::Sample], from: f64) -> [f64; 3] {
    let s: Vec<_> = series.iter().filter(|x| x.t >= from).collect();
    let n = s.len() as f64;
    core::array::from_fn(|i| {
        s.iter().map(|x| x.err[i]).sum::<f64>() / n * 180.0 / std::f64::consts::PI
    })
}

/// A star tracker mounted off its configured mounting moves the estimate by exactly
/// that rotation (thesis-1: the tracker alone, mounted along the body axes): the mean
/// error over the run is the drawn mounting error, to the noise's average.
#[test]
fn a_star_tracker_mounting_error_is_the_attitude_error() {
    let mut sc = Scenario::built_in("thesis-1")
        .expect("built-in")
        .with_duration(Some(2000.0));
    sc.star_tracker.mount_error_deg = 0.2;
    for seed in [3, 4] {
        let r = run(
            &sc,
            RunOptions {
                seed,
                log: false,
                series_every: 20,
            },
        )
        .expect("run");
        let e = r.summary.mounting["star"].knowledge_error_deg;
        assert!(e.iter().any(|x| x.abs() > 0.05), "drawn: {e:?}");
        let m = mean_error_deg(&r.series, 500.0);
        for i in 0..3 {
            // The filter's 0.02° noise averaged over 1500 samples: far below 0.005°.
            assert!(
                (m[i] + e[i]).abs() < 0.005,
                "axis {i}: mean error {m:?}, mounting {e:?}"
            );
        }
    }
}
