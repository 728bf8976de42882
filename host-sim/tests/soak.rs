//! The soak's bookkeeping on a short flight: "days" of 400 s.

use host_sim::campaigns::soak::soak_periods;
use host_sim::scenario::Scenario;

#[test]
fn daily_figures_add_up_to_the_run_and_the_filter_stays_sound() {
    let sc = Scenario::built_in("thesis-4")
        .expect("built-in")
        .with_metrics_from(Some(100.0));
    let r = soak_periods(&sc, 3, 3.0, 400.0, false).expect("soak");
    // Scored from 100 s: days 0 (100–400 s), 1 and 2.
    assert_eq!(r.days.len(), 3, "{:?}", r.days);
    assert_eq!(r.days.iter().map(|d| d.day).collect::<Vec<_>>(), [0, 1, 2]);
    // 20 Hz: 6000 steps from 100 s to 400 s, then 8000 a day.
    assert_eq!(
        r.days.iter().map(|d| d.steps).collect::<Vec<_>>(),
        [6000, 8000, 8001]
    );
    // The days' mean squares, weighted by their steps, are the run's.
    let n: u64 = r.days.iter().map(|d| d.steps).sum();
    for i in 0..3 {
        let ms: f64 = r
            .days
            .iter()
            .map(|d| d.rms_deg[i].powi(2) * d.steps as f64)
            .sum::<f64>()
            / n as f64;
        let whole = r.summary.rms_deg[i];
        assert!(
            (ms.sqrt() - whole).abs() < 1e-9 * whole,
            "axis {i}: {} vs {whole}",
            ms.sqrt()
        );
    }
    let worst = r.days.iter().map(|d| d.max_error_deg).fold(0.0, f64::max);
    assert!((worst - r.summary.max_error_deg).abs() < 1e-12);
    // Positive definite and finite throughout; the smallest eigenvalue is positive and
    // no larger than the smallest attitude variance the filter reports (1σ² ≥ λ_min).
    assert!(r.sound(1.0), "{:?}", r.days);
    for d in &r.days {
        let s = r
            .summary
            .sigma_rms_deg
            .iter()
            .fold(f64::INFINITY, |a, &b| a.min(b));
        assert!(d.min_eig_p > 0.0 && d.min_eig_p < (2.0 * s.to_radians()).powi(2));
    }
}
