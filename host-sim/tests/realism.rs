//! The realism options against independent expectations.

use host_sim::run::{RunOptions, run};
use host_sim::scenario::Scenario;

fn mean_error_deg(series: &[host_sim::run::record::Sample], from: f64) -> [f64; 3] {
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

/// The dispersion draws what it says: epochs uniform over the span, RAAN uniform in
/// its band, attitudes uniform over all rotations (the mean rotation angle of a
/// uniformly random rotation is π/2 + 2/π = 2.2074 rad), rates uniform in their band;
/// and a dispersed Monte Carlo flies.
#[test]
fn dispersion_draws_the_mission_not_one_trajectory() {
    let mut sc = Scenario::built_in("thesis-4")
        .expect("built-in")
        .with_duration(Some(600.0))
        .with_metrics_from(Some(100.0));
    sc.dispersion.epoch_span_days = 365.0;
    sc.dispersion.raan_span_deg = 90.0;
    sc.dispersion.random_attitude = true;
    sc.dispersion.rate_span_deg_s = 0.5;
    sc.validate().expect("valid");
    let e0 = host_sim::truth::astro::Epoch::parse(&sc.epoch_utc)
        .expect("epoch")
        .jd();
    let n = 4000;
    let (mut days, mut angle, mut raan_abs, mut rate_abs) = (0.0, 0.0, 0.0, 0.0);
    for seed in 0..n {
        let d = sc.dispersed(seed).expect("dispersed");
        let jd = host_sim::truth::astro::Epoch::parse(&d.epoch_utc)
            .expect("reads back")
            .jd();
        assert!((0.0..=365.0 + 1e-6).contains(&(jd - e0)));
        days += (jd - e0) / n as f64;
        assert!(d.orbit.raan_deg.abs() <= 90.0);
        raan_abs += d.orbit.raan_deg.abs() / n as f64;
        let [yaw, pitch, roll] = d.attitude.euler_321_deg.map(f64::to_radians);
        let a = host_sim::truth::math::r1(roll)
            * host_sim::truth::math::r2(pitch)
            * host_sim::truth::math::r3(yaw);
        angle += ((a.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos() / n as f64;
        let w = d.attitude.rate_rad_s.expect("rate drawn");
        assert!(w.iter().all(|x| x.abs() <= 0.5f64.to_radians()));
        rate_abs += w[0].abs().to_degrees() / n as f64;
    }
    // Standard errors over 4000 draws: 1.7 days, 0.4°, 0.012 rad, 0.002 °/s.
    assert!((days - 182.5).abs() < 7.0, "mean offset {days} days");
    assert!((raan_abs - 45.0).abs() < 2.0, "mean |ΔRAAN| {raan_abs}");
    let want = std::f64::consts::FRAC_PI_2 + 2.0 / std::f64::consts::PI;
    assert!(
        (angle - want).abs() < 0.05,
        "mean rotation angle {angle} vs {want}"
    );
    assert!((rate_abs - 0.25).abs() < 0.01, "mean |rate| {rate_abs}");
    // Four dispersed runs fly, each with its own geometry in its summary.
    let mc = host_sim::campaigns::montecarlo::monte_carlo(&sc, 4, 9, 20, false).expect("set");
    assert!(
        mc.aggregate.failures.is_empty(),
        "{:?}",
        mc.aggregate.failures
    );
    let epochs: std::collections::BTreeSet<_> =
        mc.runs.iter().map(|r| r.epoch_utc.clone()).collect();
    assert_eq!(epochs.len(), 4);
}

/// truth.csv's eclipse flag against the cylindrical shadow's closed form: with the Sun
/// in the orbit plane (thesis-4 at the March equinox, RAAN 0, so β ≈ 0) a circular
/// orbit spends asin(R/r)/π of its period in the shadow (0.3779 at 500 km); a sun
/// sensor can only see the Sun outside it.
#[test]
fn the_eclipse_column_matches_the_shadow_geometry() {
    let sc = Scenario::built_in("thesis-4").expect("built-in");
    let r = run(
        &sc,
        RunOptions {
            seed: 1,
            log: true,
            series_every: 0,
        },
    )
    .expect("run");
    let logs = r.logs.expect("logs");
    let n = logs.truth.len() as f64;
    let frac = logs.truth.iter().filter(|t| t.eclipse).count() as f64 / n;
    let re = host_sim::truth::orbit::RE;
    let want = (re / (re + 500e3)).asin() / std::f64::consts::PI;
    assert!(
        (frac - want).abs() < 0.002,
        "eclipse fraction {frac} vs {want}"
    );
    assert!(
        logs.truth
            .iter()
            .all(|t| !(t.eclipse && (t.sun_visible[0] || t.sun_visible[1])))
    );
    assert!(logs.truth.iter().any(|t| t.sun_visible[0]));
}

/// The on-board field model's error report: exactly 0 when truth and board fly the
/// same model; with an external perturbation of 1σ 100 nT per axis (τ = 60 s, one
/// orbit ≈ 95 τ) it is √3 × 100 nT RMS, the perturbation's own closed form.
#[test]
fn the_onboard_field_error_is_reported_along_the_orbit() {
    let fly = |sc: &Scenario| {
        run(
            sc,
            RunOptions {
                seed: 2,
                log: false,
                series_every: 0,
            },
        )
        .expect("run")
        .summary
    };
    let sc = Scenario::built_in("thesis-3").expect("built-in");
    assert_eq!(fly(&sc).onboard_field_error_nt, [0.0, 0.0]);
    let mut ext = sc.clone();
    ext.field.external_sigma_t = 100e-9;
    ext.field.external_tau_s = 60.0;
    let s = fly(&ext);
    let want = 3f64.sqrt() * 100.0;
    // 95 correlation times, 3 axes: the sample RMS is within about ±10 % (1σ ≈ 5 %).
    assert!(
        (s.onboard_field_error_nt[0] / want - 1.0).abs() < 0.15,
        "{:?} vs {want}",
        s.onboard_field_error_nt
    );
    // The filter still flies: 100 nT is 0.2° of a 30 µT field.
    assert!(s.rms_deg.iter().all(|x| *x < 2.0), "{:?}", s.rms_deg);
}

/// Earth albedo on the sun sensors (the model itself is checked against a Lambert
/// sphere's closed form in `host_sim::truth::albedo`): off, the sensors see the Sun alone;
/// with ρ = 0.3 at 500 km the Earth, up to ρ(R/r)² ≈ 0.26 of the Sun's light, pulls the
/// readings by degrees, and the sun-and-magnetometer filter of thesis-3 loses accuracy.
#[test]
fn earth_albedo_pulls_the_sun_sensors() {
    let fly = |sc: &Scenario| {
        run(
            sc,
            RunOptions {
                seed: 4,
                log: false,
                series_every: 0,
            },
        )
        .expect("run")
        .summary
    };
    let sc = Scenario::built_in("thesis-3").expect("built-in");
    let off = fly(&sc);
    assert_eq!(off.sun_albedo_error_deg, [0.0, 0.0]);
    let mut on = sc.clone();
    on.sun_sensors.albedo = 0.3;
    let s = fly(&on);
    let [rms, max] = s.sun_albedo_error_deg;
    assert!((0.5..5.0).contains(&rms), "RMS {rms}°");
    assert!(max > rms && max < 30.0, "max {max}°");
    let norm = |r: [f64; 3]| r.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!(
        norm(s.rms_deg) > norm(off.rms_deg),
        "{:?} vs {:?}",
        s.rms_deg,
        off.rms_deg
    );
}

/// The ADIS16405's internal sampling against its closed form: white rate noise of
/// density N sampled at 819.2 SPS (σ = N √fs per sample) through the Bartlett filter
/// the flight software configures (SENS_AVG B = 5: two 32-tap averages, triangular
/// weights with Σw² = (2n² + 1)/(3n³), n = 32) reads σ = N √(fs Σw²) = 0.116 °/s at
/// N = 0.028 °/√s, not the 0.125 °/s of an exact 50 ms mean (N/√Δt), the model
/// without it; the angle over 1 s (20 reads) still walks by N, the filter's 77 ms
/// window covering every internal sample.
#[test]
fn the_gyro_reads_its_bartlett_filter_not_the_tick_mean() {
    let mut sc = Scenario::built_in("thesis-1")
        .expect("built-in")
        .with_duration(Some(3000.0));
    sc.gyro.initial_bias_deg_s = 0.0;
    sc.gyro.rrw_deg_s_sqrt_s = 0.0;
    sc.gyro.scale_factor = 0.0;
    sc.gyro.misalignment = 0.0;
    sc.attitude.rate_rad_s = Some([0.0; 3]);
    // Per axis: σ of one read, °/s, and σ of the angle over 1 s, °.
    let sigma = |sc: &Scenario| -> [(f64, f64); 3] {
        let r = run(
            sc,
            RunOptions {
                seed: 6,
                log: true,
                series_every: 0,
            },
        )
        .expect("run");
        let logs = r.logs.expect("logs");
        let g: Vec<_> = logs.meas.iter().filter(|m| m.sensor == "gyro").collect();
        let sd = |x: &[f64]| {
            let n = x.len() as f64;
            let mean = x.iter().sum::<f64>() / n;
            (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt()
        };
        core::array::from_fn(|k| {
            let reads: Vec<f64> = g.iter().map(|m| m.m[k].to_degrees()).collect();
            let angles: Vec<f64> = reads
                .chunks_exact(20)
                .map(|c| c.iter().sum::<f64>() * 0.05)
                .collect();
            (sd(&reads), sd(&angles))
        })
    };
    let arw = 0.028;
    let mean_model = sigma(&sc);
    sc.gyro.internal_sampling = true;
    let internal = sigma(&sc);
    let taps = 32.0f64;
    let sum_w2 = (2.0 * taps * taps + 1.0) / (3.0 * taps.powi(3));
    let want_internal = arw * (819.2 * sum_w2).sqrt();
    let want_mean = arw / 0.05f64.sqrt();
    for k in 0..3 {
        // 60 000 reads per axis: the sample σ within ±1 % (1σ 0.3 %; the 0.0125 °/s
        // quantisation adds 0.02 %). 3000 one-second angles: ±6 % (1σ 1.3 %).
        let (r_mean, a_mean) = mean_model[k];
        let (r_int, a_int) = internal[k];
        assert!(
            (r_mean / want_mean - 1.0).abs() < 0.01,
            "mean model axis {k}: {r_mean} vs {want_mean}"
        );
        assert!(
            (r_int / want_internal - 1.0).abs() < 0.01,
            "internal axis {k}: {r_int} vs {want_internal}"
        );
        for a in [a_mean, a_int] {
            assert!(
                (a / arw - 1.0).abs() < 0.06,
                "axis {k}: 1 s angle σ {a} vs {arw}"
            );
        }
    }
}

/// A star tracker whose time tags read δ late: the filter places each attitude δ too
/// late on a spacecraft turning at ω, so the estimate trails the truth by ω δ about the
/// rate axis (closed form), the other axes untouched; jitter on the tags spreads the
/// error about the same axis only.
#[test]
fn a_tracker_clock_offset_is_a_lag_of_rate_times_offset() {
    let w = 0.5f64.to_radians();
    let mut sc = Scenario::built_in("thesis-1")
        .expect("built-in")
        .with_duration(Some(1500.0));
    sc.attitude.rate_rad_s = Some([0.0, 0.0, w]);
    // Delivered 0.2 s after the image (the default tracker), so a tag that reads
    // early is still in the past (the filter refuses tags from the future).
    sc.star_tracker.latency_s = 0.2;
    let fly = |sc: &Scenario| {
        run(
            sc,
            RunOptions {
                seed: 8,
                log: false,
                series_every: 20,
            },
        )
        .expect("run")
    };
    let base = mean_error_deg(&fly(&sc).series, 300.0);
    for delta in [0.1f64, -0.1] {
        let mut late = sc.clone();
        late.star_tracker.clock_offset_s = delta;
        let m = mean_error_deg(&fly(&late).series, 300.0);
        let want = (w * delta).to_degrees(); // 0.05°
        assert!(
            ((m[2] - base[2]).abs() / want.abs() - 1.0).abs() < 0.1,
            "δ {delta}: mean z error {} (without {}) vs {want}",
            m[2],
            base[2]
        );
        assert!((m[0] - base[0]).abs() < 0.005 && (m[1] - base[1]).abs() < 0.005);
    }
    let mut jit = sc.clone();
    jit.star_tracker.clock_jitter_s = 0.1;
    let (r0, r1) = (fly(&sc).summary.rms_deg, fly(&jit).summary.rms_deg);
    assert!(r1[2] > 1.5 * r0[2], "z RMS {} vs {}", r1[2], r0[2]);
    assert!((r1[0] / r0[0] - 1.0).abs() < 0.2 && (r1[1] / r0[1] - 1.0).abs() < 0.2);
}

/// Gyro sample instants jittering by σⱼ against the tick: a read is the mean rate over
/// an interval Δt + jₖ − jₖ₋₁, so on an axis turning at ω it carries extra noise
/// ω √2 σⱼ / Δt beside the sensor's N/√Δt (closed form; the other axes see none).
#[test]
fn gyro_sample_jitter_adds_rate_times_interval_noise() {
    let w = 5f64.to_radians();
    let mut sc = Scenario::built_in("thesis-1")
        .expect("built-in")
        .with_duration(Some(1500.0));
    sc.gyro.initial_bias_deg_s = 0.0;
    sc.gyro.rrw_deg_s_sqrt_s = 0.0;
    sc.gyro.scale_factor = 0.0;
    sc.gyro.misalignment = 0.0;
    sc.attitude.rate_rad_s = Some([0.0, 0.0, w]);
    sc.gyro.sample_jitter_s = 1e-3;
    let r = run(
        &sc,
        RunOptions {
            seed: 9,
            log: true,
            series_every: 0,
        },
    )
    .expect("run");
    let logs = r.logs.expect("logs");
    let g: Vec<_> = logs.meas.iter().filter(|m| m.sensor == "gyro").collect();
    let n = g.len() as f64;
    let sd: [f64; 3] = core::array::from_fn(|k| {
        let mean = g.iter().map(|m| m.m[k]).sum::<f64>() / n;
        (g.iter().map(|m| (m.m[k] - mean).powi(2)).sum::<f64>() / n)
            .sqrt()
            .to_degrees()
    });
    let white = 0.028 / 0.05f64.sqrt();
    let extra = 5.0 * 2f64.sqrt() * 1e-3 / 0.05;
    let want_z = (white * white + extra * extra).sqrt();
    // 30 000 reads: ±2 % (1σ 0.4 %; the ±3σ clip of the jitter trims 0.2 % of it).
    assert!(
        (sd[2] / want_z - 1.0).abs() < 0.02,
        "z {} vs {want_z}",
        sd[2]
    );
    for k in 0..2 {
        assert!(
            (sd[k] / white - 1.0).abs() < 0.02,
            "axis {k}: {} vs {white}",
            sd[k]
        );
    }
}

/// thesis-3 (sun sensors and magnetometer) keeps its attitude NEES in band: 100 runs,
/// the run-averaged NEES inside its 95 % χ² band at ≥ 90 % of the 1 Hz times. The
/// sun sensors' spatial error is correlated over minutes; carried as consider states
/// (`sun_sensors.filter_correlated_deg`) the filter's covariance covers it. Told the
/// same error as 2° white instead, 0.855 of times were inside (host-sim/README.md, thesis-3).
#[test]
fn thesis_3_monte_carlo_is_consistent_over_time() {
    let sc = Scenario::built_in("thesis-3").expect("built-in");
    let every = host_sim::campaigns::montecarlo::sample_every(&sc);
    let mc = host_sim::campaigns::montecarlo::monte_carlo(&sc, 100, 1, every, false).expect("set");
    let a = &mc.aggregate;
    assert!(a.failures.is_empty(), "{:?}", a.failures);
    // The band of a mean of 100 runs × 3 dof, as `montecarlo` tests it.
    let (lo, hi) = host_sim::campaigns::montecarlo::chi2_mean_band(300.0);
    let (lo, hi) = (3.0 * lo, 3.0 * hi);
    assert!(
        a.nees_att_mean > lo && a.nees_att_mean < hi,
        "NEES mean {} outside ({lo}, {hi})",
        a.nees_att_mean
    );
    assert!(
        a.nees_time_fraction_inside >= 0.90,
        "fraction of times in band {}",
        a.nees_time_fraction_inside
    );
}
