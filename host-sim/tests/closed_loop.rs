//! The closed loop on the thesis scenarios (docs/simulator-defaults.md, thesis Table 15), one orbit each.
//!
//! A single orbit's per-axis RMS scatters by about 2 % (1σ) from seed to seed, while the
//! thesis's star-tracker figures sit within 2–5 % of the Riccati floor (0.0204°), so the
//! comparisons with the thesis are made on the mean over `SEEDS` orbits; every single
//! run must still keep ≥ 95 % of its errors inside the filter's 3σ.

use host_sim::run::{RunOptions, Summary, run};
use host_sim::scenario::{Scenario, thesis_rms_deg};

const SEEDS: u64 = 16;

/// One run of `sc` without logs.
fn fly(sc: &Scenario, seed: u64) -> Summary {
    run(
        sc,
        RunOptions {
            seed,
            log: false,
            series_every: 0,
        },
    )
    .unwrap()
    .summary
}

/// Run `name` for seeds 1..=SEEDS on two threads.
fn runs(name: &str) -> Vec<Summary> {
    let sc = Scenario::built_in(name).unwrap();
    let seeds: Vec<u64> = (1..=SEEDS).collect();
    let mut out: Vec<Summary> = std::thread::scope(|s| {
        let handles: Vec<_> = seeds
            .chunks(seeds.len().div_ceil(2))
            .map(|chunk| {
                let sc = sc.clone();
                s.spawn(move || chunk.iter().map(|&seed| fly(&sc, seed)).collect::<Vec<_>>())
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    out.sort_by_key(|s| s.seed);
    out
}

fn mean_rms(r: &[Summary]) -> [f64; 3] {
    let mut m = [0.0; 3];
    for s in r {
        for i in 0..3 {
            m[i] += s.rms_deg[i] / r.len() as f64;
        }
    }
    m
}

fn report(name: &str, r: &[Summary]) {
    let m = mean_rms(r);
    println!(
        "{name}: mean RMS over {} orbits {:.4} / {:.4} / {:.4} deg (thesis {:?}); seed 1: {:.4} / {:.4} / {:.4}, 1σ {:.4} / {:.4} / {:.4}",
        r.len(),
        m[0],
        m[1],
        m[2],
        thesis_rms_deg(name).unwrap(),
        r[0].rms_deg[0],
        r[0].rms_deg[1],
        r[0].rms_deg[2],
        r[0].sigma_rms_deg[0],
        r[0].sigma_rms_deg[1],
        r[0].sigma_rms_deg[2]
    );
}

fn assert_inside_3sigma(name: &str, r: &[Summary]) {
    for s in r {
        for i in 0..3 {
            assert!(
                s.in_3sigma[i] >= 0.95,
                "{name} seed {}: only {:.3} of axis {i} errors inside 3σ",
                s.seed,
                s.in_3sigma[i]
            );
        }
        // Gating is for outliers: under 1 % of any sensor's measurements.
        for (used, gated, sensor) in [
            (s.used.star, s.gated.star, "star"),
            (s.used.sun1, s.gated.sun1, "sun1"),
            (s.used.sun2, s.gated.sun2, "sun2"),
            (s.used.mag, s.gated.mag, "mag"),
        ] {
            assert!(
                gated * 100 <= used + gated,
                "{name} seed {}: {sensor} gated {gated} of {}",
                s.seed,
                used + gated
            );
        }
    }
}

#[test]
fn star_tracker_scenarios_meet_the_thesis_and_fusion_never_hurts() {
    let t1 = runs("thesis-1");
    let t2 = runs("thesis-2");
    let t4 = runs("thesis-4");
    for (name, r) in [("thesis-1", &t1), ("thesis-2", &t2), ("thesis-4", &t4)] {
        report(name, r);
        assert_inside_3sigma(name, r);
        let m = mean_rms(r);
        let thesis = thesis_rms_deg(name).unwrap();
        for i in 0..3 {
            assert!(
                m[i] <= thesis[i],
                "{name} axis {i}: mean RMS {:.5}° above the thesis's {:.4}°",
                m[i],
                thesis[i]
            );
        }
        // The filter's own 1σ is the floor it should reach: mean RMS within 5 % of it.
        for i in 0..3 {
            let sig = r.iter().map(|s| s.sigma_rms_deg[i]).sum::<f64>() / r.len() as f64;
            assert!(
                (m[i] / sig - 1.0).abs() < 0.05,
                "{name} axis {i}: RMS {:.5} vs own 1σ {sig:.5}",
                m[i]
            );
        }
    }
    // Adding correctly weighted sensors does not lose accuracy: thesis-4's mean RMS is
    // no worse than thesis-1's on any axis (same star-tracker noise, same truth), and no
    // seed is more than 1 % worse. Seed by seed it is not a theorem: the optimal filter
    // lowers the expected error, and a sensor that adds little (the sun sensors carry
    // their 0.1° spatial error as consider states) can cost a realisation 1e-5°.
    let (m1, m4) = (mean_rms(&t1), mean_rms(&t4));
    for i in 0..3 {
        assert!(
            m4[i] <= m1[i],
            "axis {i}: fused mean RMS {:.5} > star-only {:.5}",
            m4[i],
            m1[i]
        );
    }
    for (a, b) in t1.iter().zip(&t4) {
        for i in 0..3 {
            assert!(
                b.rms_deg[i] <= 1.01 * a.rms_deg[i],
                "seed {} axis {i}: fused {:.5} > 1.01 × star-only {:.5}",
                a.seed,
                b.rms_deg[i],
                a.rms_deg[i]
            );
        }
    }
}

#[test]
fn sun_and_magnetometer_scenario_is_consistent() {
    // Through the ~2100 s eclipse only the magnetometer observes attitude, so one run's
    // RMS is set by a few long excursions and swings with the seed; what the filter
    // owes is consistency. Per axis, the RMS of the error normalised by the filter's
    // own 1σ, pooled over the runs, must be within 1.2, and every run must keep 95 % of
    // its errors inside 3σ.
    let r = runs("thesis-3");
    report("thesis-3", &r);
    assert_inside_3sigma("thesis-3", &r);
    for i in 0..3 {
        let pooled = (r.iter().map(|s| s.nees_axis_mean[i]).sum::<f64>() / r.len() as f64).sqrt();
        println!(
            "thesis-3 axis {i}: RMS of error/σ over {} orbits {pooled:.3}",
            r.len()
        );
        assert!(
            pooled <= 1.2,
            "thesis-3 axis {i}: normalised RMS {pooled:.3}"
        );
    }
    let nees = r.iter().map(|s| s.nees_mean).sum::<f64>() / r.len() as f64;
    println!("thesis-3 mean NEES {nees:.2} (6 expected)");
    assert!((nees - 6.0).abs() < 1.0, "thesis-3 mean NEES {nees}");
}

#[test]
fn late_star_solutions_cost_only_the_gyro_drift_over_the_latency() {
    // thesis-1 with the simulator's default 0.2 s latency: the time-tagged solutions
    // are carried forward, so the RMS grows as √(floor² + σv²·0.2 s) rather than by
    // the 0.0127° the orbit-rate rotation would add in 0.2 s if applied as current.
    let mut sc = Scenario::built_in("thesis-1").unwrap();
    sc.star_tracker.latency_s = 0.2;
    let s = fly(&sc, 3);
    let floor = 0.0204f64.to_radians();
    let arw = 0.028f64.to_radians();
    let want = (floor * floor + arw * arw * 0.2).sqrt().to_degrees();
    println!(
        "thesis-1 with 0.2 s latency: RMS {:?}, expected ≈ {want:.4}",
        s.rms_deg
    );
    for i in 0..3 {
        assert!(
            s.rms_deg[i] < 1.1 * want,
            "axis {i}: {} vs {want}",
            s.rms_deg[i]
        );
        assert!(s.in_3sigma[i] >= 0.95);
    }
}

#[test]
fn field_model_mismatch_is_caught_by_the_gate() {
    // Truth field WMM2025, on-board reference a tilted dipole: the references are off
    // by degrees, far beyond the magnetometer's 0.2° noise. The innovation gate must
    // refuse them and the star tracker keep the attitude.
    let mut sc = Scenario::built_in("thesis-4").unwrap();
    sc.field.truth = host_sim::truth::field::FieldModel::Wmm;
    sc.field.flight = host_sim::truth::field::FieldModel::Dipole;
    sc.duration_s = Some(1500.0);
    let s = fly(&sc, 2);
    println!(
        "WMM truth, dipole reference: mag used {} gated {}, RMS {:?}",
        s.used.mag, s.gated.mag, s.rms_deg
    );
    assert!(
        s.gated.mag > 99 * s.used.mag,
        "mag used {} gated {}",
        s.used.mag,
        s.gated.mag
    );
    for i in 0..3 {
        assert!(s.rms_deg[i] < 0.03 && s.in_3sigma[i] > 0.95);
    }
}

#[test]
fn short_monte_carlo_passes_its_consistency_tests() {
    // 20 runs of a 1500 s thesis-4 (metrics from 500 s), every random source varied and
    // the filter started up to 2° off its first fix: the run-averaged attitude NEES stays
    // in its χ² band and the filter's 3σ holds ≥ 97 % of the errors.
    let mut sc = Scenario::built_in("thesis-4").unwrap();
    sc.duration_s = Some(1500.0);
    sc.metrics_from_s = 500.0;
    sc.filter.initial_error_deg = 2.0;
    let mc = host_sim::campaigns::montecarlo::monte_carlo(&sc, 20, 42, 20, false).unwrap();
    let a = &mc.aggregate;
    for t in &a.tests {
        println!(
            "[{}] {}: {:.4} in [{:.4}, {:.4}]",
            if t.pass { "pass" } else { "FAIL" },
            t.name,
            t.value,
            t.band[0],
            t.band[1]
        );
    }
    let (lo, hi) = mc.nees_band;
    assert!(
        a.nees_att_mean > lo && a.nees_att_mean < hi,
        "mean NEES {} outside [{lo}, {hi}]",
        a.nees_att_mean
    );
    assert!(
        a.nees_time_fraction_inside >= 0.9,
        "NEES inside its band at {:.3} of times",
        a.nees_time_fraction_inside
    );
    for i in 0..3 {
        assert!(
            a.in_3sigma[i] >= 0.97,
            "axis {i}: {:.4} inside 3σ",
            a.in_3sigma[i]
        );
    }
    // Deterministic for a master seed; different for another.
    let again = host_sim::campaigns::montecarlo::monte_carlo(&sc, 3, 42, 20, false).unwrap();
    assert_eq!(again.runs[0].rms_deg, mc.runs[0].rms_deg);
    let other = host_sim::campaigns::montecarlo::monte_carlo(&sc, 1, 43, 20, false).unwrap();
    assert_ne!(other.runs[0].rms_deg, mc.runs[0].rms_deg);
}

#[test]
fn faster_gyro_rates_fly_at_the_star_tracker_floor() {
    // 100 Hz and 50 Hz gyro and filter steps (0.01f32 and 0.02f32 are not exact in
    // binary; the filter's clock is absolute µs, so nothing drifts), with the default
    // 0.2 s-late star tracker: the error sits on the filter's own 1σ, which stays at
    // the 1 Hz tracker's floor with that latency, √(0.0204² + σv²·0.2) ≈ 0.0239° (the
    // latency adds the gyro's angle random walk over 0.2 s).
    for step in [0.01, 0.02] {
        let mut sc = Scenario::built_in("thesis-1").unwrap();
        sc.step_s = step;
        sc.star_tracker.latency_s = 0.2;
        sc.duration_s = Some(2500.0);
        let s = fly(&sc, 3);
        println!(
            "step {step} s: RMS {:?}, 1σ {:?}, in 3σ {:?}, star used/gated {}/{}",
            s.rms_deg, s.sigma_rms_deg, s.in_3sigma, s.used.star, s.gated.star
        );
        for i in 0..3 {
            assert!(
                s.sigma_rms_deg[i] < 0.0250,
                "step {step}: 1σ {:?}",
                s.sigma_rms_deg
            );
            assert!(
                s.rms_deg[i] < 1.25 * s.sigma_rms_deg[i],
                "step {step}: {:?}",
                s.rms_deg
            );
            assert!(s.in_3sigma[i] >= 0.95);
        }
        assert!(s.gated.star * 100 < s.used.star);
    }
}

#[test]
fn an_anisotropic_mounted_star_tracker_is_weighted_per_axis() {
    // The simulator's default tracker: 70″ across the boresight and 490″ about it (3σ),
    // mounted 30° about body x, 0.2 s latency. The truth draws the noise in the tracker
    // frame and the filter weights each tracker axis by its own σ: the run stays
    // consistent, the star NIS stays at 3, and the body axes that see the roll error
    // carry a larger 1σ than the one (body x) that does not: the boresight lies 30° from
    // body z towards body y, so z carries most of it (measured 0.035° against 0.024° on x
    // for seed 4; the gyro smooths the 0.045° per-solution roll noise).
    let mut sc = Scenario::built_in("thesis-1").unwrap();
    let d = Scenario::default().star_tracker;
    sc.star_tracker.roll_arcsec_3sigma = d.roll_arcsec_3sigma;
    sc.star_tracker.mount_euler_321_deg = d.mount_euler_321_deg;
    sc.star_tracker.latency_s = d.latency_s;
    sc.duration_s = Some(2500.0);
    let s = fly(&sc, 4);
    println!(
        "70/70/490″ tracker mounted {:?}°: RMS {:?}, 1σ {:?}, in 3σ {:?}, NEES {:.2}, star NIS {:.3}",
        d.mount_euler_321_deg,
        s.rms_deg,
        s.sigma_rms_deg,
        s.in_3sigma,
        s.nees_mean,
        s.nis_mean.star
    );
    for i in 0..3 {
        assert!(s.in_3sigma[i] >= 0.95);
        assert!(s.rms_deg[i] < 1.25 * s.sigma_rms_deg[i]);
    }
    assert!(
        (s.nis_mean.star - 3.0).abs() < 0.3,
        "star NIS {}",
        s.nis_mean.star
    );
    assert!(s.sigma_rms_deg[2] > 1.3 * s.sigma_rms_deg[0]);
    assert!(s.sigma_rms_deg[2] > s.sigma_rms_deg[1] && s.sigma_rms_deg[1] > s.sigma_rms_deg[0]);
}
