//! Time-tagged measurements: a star-tracker solution delivered 0.3 s after the image
//! was taken, on a spacecraft turning at 2 °/s, must be applied at its own epoch.

mod common;

use common::truth::{self, Truth, TruthConfig};
use common::{LateStars, V3, att_error, q32, q64, us, v32};
use ekf_core::{
    FilterConfig, FilterError, Measurement, Mekf, Outcome, StarMeasurement, VectorMeasurement,
};

fn slew(_t: f64) -> V3 {
    V3::new(0.6, -0.8, 0.0) * 2f64.to_radians()
}

/// RMS attitude error (rad, after 100 s) with the solution `delay_steps` late, tagged
/// with its true epoch (`tagged`) or as if current.
fn run(delay_steps: usize, tagged: bool) -> f64 {
    let tc = TruthConfig {
        omega: slew,
        ..truth::thesis_like(21)
    };
    let mut truth = Truth::new(tc.clone(), 21);
    let mut cfg = FilterConfig::thesis_default();
    cfg.initial_sigma.attitude_rad = 1e-3;
    cfg.initial_sigma.bias_rad_s = 1e-3;
    let mut f = Mekf::new(cfg).unwrap();
    f.init(q32(&truth.q()), v32(&tc.bias0), 0).unwrap();
    let mut stars = LateStars::new(20, delay_steps);
    let (mut sum, mut n) = (0.0, 0);
    for k in 1..=6000 {
        let s = truth.step();
        f.propagate(v32(&s.gyro), us(s.t)).unwrap();
        for mut m in stars.step(k, &s) {
            if !tagged {
                m.t_us = us(s.t);
            }
            f.update(&[Measurement::Star(m)]).unwrap();
        }
        if s.t > 100.0 {
            sum += att_error(&s.q, &q64(f.estimate().unwrap().q_eci_to_body)).norm_squared();
            n += 1;
        }
    }
    (sum / n as f64).sqrt()
}

#[test]
fn late_star_solutions_are_applied_at_their_epoch() {
    let current = run(0, true);
    let tagged = run(6, true);
    let untagged = run(6, false);
    println!(
        "RMS error: on time {:.5}°, 0.3 s late tagged {:.5}°, 0.3 s late untagged {:.5}°",
        current.to_degrees(),
        tagged.to_degrees(),
        untagged.to_degrees()
    );
    // Carried forward, the late solution is as good as an on-time one, but its
    // information arrives 0.3 s later, so the gyro coasts 1.3 s between fixes instead
    // of 1 s: some growth is expected (measured ×1.27), not a 0.6° stale offset.
    assert!(
        tagged < 1.5 * current,
        "tagged {tagged} vs on-time {current}"
    );
    // Applied as current it is 2 °/s × 0.3 s = 0.6° stale.
    assert!(
        untagged > 20.0 * current,
        "untagged {untagged} vs on-time {current}"
    );
}

#[test]
fn time_tags_outside_the_window_are_refused_one_by_one() {
    let mut f = Mekf::new(FilterConfig::thesis_default()).unwrap();
    let t0 = 10_000_000;
    f.init([0.0, 0.0, 0.0, 1.0], [0.0; 3], t0).unwrap();
    for k in 1..=10 {
        f.propagate([0.01, 0.0, 0.0], t0 + k * 50_000).unwrap();
    }
    let now = f.estimate().unwrap().t_us;
    let before = (f.estimate(), f.covariance());
    let star = |t_us| {
        Measurement::Star(StarMeasurement {
            q_eci_to_tracker: [0.0, 0.0, 0.0, 1.0],
            t_us,
        })
    };
    let bad_slot = Measurement::Vector(VectorMeasurement {
        slot: 3,
        dir_sensor: [0.0, 0.0, 1.0],
        ref_eci: [0.0, 0.0, 1.0],
        t_us: now,
        sigma_rad: None,
    });
    // 20 ms ahead (more than a quarter step), older than the 0.75 s limit, and within
    // it but before the filter started (beyond the gyro history).
    let rep = f
        .update(&[
            star(now + 20_000),
            star(now - 1_500_000),
            star(now - 600_000),
            bad_slot,
        ])
        .unwrap();
    let outcomes: Vec<Outcome> = rep.statuses().iter().map(|s| s.outcome).collect();
    assert_eq!(
        outcomes,
        vec![
            Outcome::Invalid(FilterError::FromTheFuture),
            Outcome::Invalid(FilterError::TooOld),
            Outcome::Invalid(FilterError::BeyondHistory),
            Outcome::Invalid(FilterError::UnknownSensor { slot: 3 }),
        ]
    );
    assert_eq!((rep.fused, rep.gated, rep.invalid), (0, 0, 4));
    assert_eq!(
        before,
        (f.estimate(), f.covariance()),
        "refused measurements must change nothing"
    );
    assert_eq!(f.health().star.invalid, 3);
    assert_eq!(f.health().vector[3].invalid, 1);
    // A tag a few µs ahead (well inside a quarter step) is on time.
    let rep = f.update(&[star(now + 3)]).unwrap();
    assert_eq!(rep.fused, 1);
    assert_eq!(rep.statuses()[0].age_s, 0.0);
}

#[test]
fn carried_vector_measurement_matches_current_geometry() {
    // A noiseless magnetometer reading taken 0.25 s ago, carried forward by the gyro
    // history, predicts the current direction: the update leaves the state on truth.
    let tc = TruthConfig {
        omega: slew,
        arw: 0.0,
        rrw: 0.0,
        mag_sigma: 0.0,
        ..truth::thesis_like(5)
    };
    let mut truth = Truth::new(tc.clone(), 5);
    let mut f = Mekf::new(FilterConfig::thesis_default()).unwrap();
    f.init(q32(&truth.q()), v32(&tc.bias0), 0).unwrap();
    let mut old = None;
    for k in 1..=20 {
        let s = truth.step();
        f.propagate(v32(&s.gyro), us(s.t)).unwrap();
        if k == 15 {
            old = Some(s.clone());
        }
    }
    let o = old.unwrap();
    let m = VectorMeasurement {
        slot: 2,
        dir_sensor: v32(&o.mag),
        ref_eci: v32(&o.mag_ref),
        t_us: us(o.t),
        sigma_rad: None,
    };
    let rep = f.update(&[Measurement::Vector(m)]).unwrap();
    assert_eq!(rep.fused, 1);
    let err = att_error(&truth.q(), &q64(f.estimate().unwrap().q_eci_to_body)).norm();
    // f32 resolution of a unit quaternion after 20 steps, ~1e-6 rad.
    assert!(
        err < 5e-6,
        "error {err} rad after a carried noiseless update"
    );
}

#[test]
fn late_solutions_teach_the_bias_too() {
    // From an unknown 3 °/s-class bias, 0.3 s-late solutions must still converge: a late
    // solution observes the attitude error of its epoch, δα(now) + δβ·age, so the bias
    // error shows in it. (Modelled as H = [I 0] the 0.3 s × bias mismatch is gated out
    // and the filter diverges.)
    let tc = TruthConfig {
        omega: slew,
        ..truth::thesis_like(8)
    };
    let mut truth = Truth::new(tc.clone(), 8);
    let mut f = Mekf::new(FilterConfig::thesis_default()).unwrap();
    f.init(q32(&truth.q()), [0.0; 3], 0).unwrap();
    let mut stars = LateStars::new(20, 6);
    let (mut inside, mut n) = (0, 0);
    for k in 1..=12_000 {
        let s = truth.step();
        f.propagate(v32(&s.gyro), us(s.t)).unwrap();
        for m in stars.step(k, &s) {
            f.update(&[Measurement::Star(m)]).unwrap();
        }
        if s.t > 100.0 {
            let e = f.estimate().unwrap();
            let err = att_error(&s.q, &q64(e.q_eci_to_body));
            for i in 0..3 {
                inside += usize::from(err[i].abs() < 3.0 * e.sigma[i] as f64);
                n += 1;
            }
        }
    }
    let h = f.health().star;
    println!(
        "late solutions, unknown bias: used {} gated {}, inside 3σ {:.4}",
        h.fused,
        h.gated,
        inside as f64 / n as f64
    );
    assert!(
        h.gated < h.fused / 100,
        "gated {} of {}",
        h.gated,
        h.fused + h.gated
    );
    assert!(inside as f64 / n as f64 > 0.97);
}

/// A star solution tagged `t_us`, at the identity attitude.
fn star_at(t_us: u64) -> Measurement {
    Measurement::Star(StarMeasurement {
        q_eci_to_tracker: [0.0, 0.0, 0.0, 1.0],
        t_us,
    })
}

#[test]
fn a_history_too_short_for_the_latency_limit_is_refused() {
    use ekf_core::ConfigError;
    // The thesis's 20 Hz: 0.75 s is 15 samples, inside the default 16.
    assert!(Mekf::new(FilterConfig::thesis_default()).is_ok());
    let mut cfg = FilterConfig::thesis_default();
    cfg.gyro_period_s = 0.01;
    assert_eq!(
        Mekf::new(cfg).err(),
        Some(ConfigError::HistoryTooShort { needed: 75 })
    );
    assert!(Mekf::<74>::with_history(cfg).is_err());
    assert!(Mekf::<75>::with_history(cfg).is_ok());
    cfg.max_latency_s = 0.15;
    assert!(Mekf::new(cfg).is_ok());
    cfg.gyro_period_s = 0.0;
    assert_eq!(Mekf::new(cfg).err(), Some(ConfigError::Limits));
}

#[test]
fn a_late_star_over_a_100_hz_gyro_is_fused_and_each_refusal_has_its_own_name() {
    let mut cfg = FilterConfig::thesis_default();
    cfg.gyro_period_s = 0.01;
    let mut f = Mekf::<75>::with_history(cfg).unwrap();
    f.init([0.0, 0.0, 0.0, 1.0], [0.0; 3], 0).unwrap();
    for k in 1..=100u64 {
        f.propagate([0.0; 3], k * 10_000).unwrap();
    }
    // 0.3 s late at 100 Hz: inside both the limit and the 75-sample history.
    let s = f.update(&[star_at(700_000)]).unwrap().statuses()[0];
    assert!(s.is_fused(), "{s:?}");
    assert!((s.age_s - 0.3).abs() < 1e-6, "age {}", s.age_s);
    // 0.8 s late: past max_latency_s.
    let s = f.update(&[star_at(200_000)]).unwrap().statuses()[0];
    assert_eq!(s.outcome, Outcome::Invalid(FilterError::TooOld));
    // Samples at 200 Hz, faster than the configured period: the 75 samples now reach
    // back 0.375 s, so a 0.5 s-late solution is within the limit but past the history.
    for k in 1..=100u64 {
        f.propagate([0.0; 3], 1_000_000 + k * 5_000).unwrap();
    }
    let s = f.update(&[star_at(1_000_000)]).unwrap().statuses()[0];
    assert_eq!(s.outcome, Outcome::Invalid(FilterError::BeyondHistory));
    let s = f.update(&[star_at(1_300_000)]).unwrap().statuses()[0];
    assert!(s.is_fused(), "{s:?}");
}

/// Mean attitude NEES over `runs` runs of 300 s (after 100 s), with star solutions
/// 0.2 s late at 1 Hz and a correctly modelled magnetometer of `mag_sigma_deg` per
/// axis fused at every 20 Hz step, and over the steps just after each star fusion
/// alone.
fn late_star_with_a_vector_sensor(runs: u64, mag_sigma_deg: f64) -> (f64, f64) {
    let mag_sigma = mag_sigma_deg.to_radians();
    let (mut all, mut n_all, mut after, mut n_after) = (0.0, 0usize, 0.0, 0usize);
    for seed in 0..runs {
        let tc = TruthConfig {
            mag_sigma,
            ..truth::thesis_like(300 + seed)
        };
        let mut truth = Truth::new(tc.clone(), 300 + seed);
        let mut cfg = FilterConfig::thesis_default();
        cfg.vector_sensors = [None; ekf_core::MAX_VECTOR_SENSORS];
        cfg.vector_sensors[2] = Some(ekf_core::VectorSensorConfig::body_aligned(mag_sigma as f32));
        let mut f = common::start_from_p0(&mut truth, cfg, 1e-3, 1e-4);
        let mut stars = LateStars::new(20, 4);
        for k in 1..=6000 {
            let s = truth.step();
            f.propagate(v32(&s.gyro), us(s.t)).unwrap();
            let mut set = vec![Measurement::Vector(s.mag_measurement())];
            let star = stars.step(k, &s);
            set.extend(star.iter().map(|m| Measurement::Star(*m)));
            f.update(&set).unwrap();
            if s.t > 100.0 {
                let e = f.estimate().unwrap();
                let p = f.covariance().unwrap();
                let pa = common::M3::from_fn(|i, j| f64::from(p[i][j]));
                let err = att_error(&s.q, &q64(e.q_eci_to_body));
                let nees = (err.transpose() * pa.try_inverse().unwrap() * err)[(0, 0)];
                all += nees;
                n_all += 1;
                if !star.is_empty() {
                    after += nees;
                    n_after += 1;
                }
            }
        }
    }
    (all / n_all as f64, after / n_after as f64)
}

#[test]
fn a_weak_sensor_fused_inside_the_window_keeps_a_late_star_consistent() {
    // The magnetometer's fusions at every step barely change P, so the gyro noise of
    // the star's 0.2 s window is still in it: the late fusion must not be taken as
    // a measurement of the current attitude. 20 runs × 4 000 steps: the mean of
    // correlated NEES samples, so a band wider than χ²'s (3 ± 0.5).
    let (all, after) = late_star_with_a_vector_sensor(20, 2.0);
    println!("attitude NEES: every step {all:.3}, just after a star fusion {after:.3}");
    assert!((2.5..3.5).contains(&all), "mean NEES {all}");
    assert!((2.5..3.5).contains(&after), "NEES after a fusion {after}");
}

#[test]
fn strong_fusions_inside_the_window_carry_its_noise() {
    // 0.05° and 0.01° per axis against the star's 23″: every magnetometer fusion
    // takes a share of the window's noise out of P, which the late star must see.
    for deg in [0.01, 0.05] {
        let (all, after) = late_star_with_a_vector_sensor(20, deg);
        println!("{deg}° sensor: attitude NEES every step {all:.3}, after a star {after:.3}");
        assert!((2.5..3.5).contains(&all), "{deg}°: mean NEES {all}");
        assert!(
            (2.5..3.5).contains(&after),
            "{deg}°: NEES after a fusion {after}"
        );
    }
}
