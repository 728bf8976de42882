//! The gyro-less mode in the closed loop: the ADIS16405's gyros fail (`gyro_failed`)
//! and come back; the attitude the mode reports against the truth and its own 1σ; the
//! false Suns of an albedo-lit sensor; eclipse without a star tracker.

use host_sim::run::gyroless::GyroLessPart;
use host_sim::run::record::{RunOptions, Summary};
use host_sim::scenario::Scenario;
use host_sim::scenario::faults::Fault;

fn run(sc: &Scenario, seed: u64) -> Summary {
    let opts = RunOptions {
        seed,
        log: false,
        series_every: 0,
    };
    host_sim::run::run(sc, opts).expect("run").summary
}

fn with_gyro_failure(name: &str, start_s: f64, duration_s: f64) -> Scenario {
    let mut sc = Scenario::built_in(name).expect("built-in");
    sc.faults.push(Fault::GyroFailed {
        start_s,
        duration_s,
    });
    sc.validate().expect("valid");
    sc
}

/// The first time at or after `from_s` the telemetry reported `mode`.
fn first(s: &Summary, mode: &str, from_s: f64) -> Option<f64> {
    s.modes
        .iter()
        .find(|m| m.mode == mode && m.t_s >= from_s)
        .map(|m| m.t_s)
}

/// Each axis's error within 3σ of the mode's own 1σ on at least 99 % of the packets
/// (a Gaussian error with the right σ: 99.73 %), and σ not understated by more than
/// 10 % on average nor overstated by more than 1.6× (mean (e/σ)² in 0.4–1.2: a solution
/// carried on the rate adds the rate's error linearly, a bound, as the two are
/// correlated).
fn consistent(p: &GyroLessPart) -> bool {
    p.in_3sigma.iter().all(|f| *f >= 0.99) && (0.4..=1.2).contains(&p.mean_z2)
}

/// `thesis-4`, gyros dead for 20 minutes (1 200–2 400 s, the orbit's sunlit and shadowed
/// parts both), three seeds: gyro-less within a second of the failure, every sunlit
/// packet with an attitude that is within 3σ of its own covariance, `Fine` again within
/// 60 s of the gyros' return.
#[test]
fn twenty_minutes_without_the_gyro_in_thesis_4() {
    let sc = with_gyro_failure("thesis-4", 1200.0, 1200.0);
    for seed in 1..=3 {
        let s = run(&sc, seed);
        let g = s.gyroless.expect("gyro-less packets");
        let into = first(&s, "GyroLess", 1200.0).expect("gyro-less");
        let fine = first(&s, "Fine", 2400.0).expect("fine again");
        println!(
            "seed {seed}: gyro-less {:.2} s after the failure, Fine {:.2} s after the return; \
             sunlight {} packets, RMS {:.4?}°, in 3σ {:.4?}, mean z² {:.3}; eclipse RMS \
             {:.4?}°, in 3σ {:.4?}; rate RMS {:.4} °/s; false Suns {:?}",
            into - 1200.0,
            fine - 2400.0,
            g.sunlight.ticks,
            g.sunlight.rms_deg,
            g.sunlight.in_3sigma,
            g.sunlight.mean_z2,
            g.eclipse.rms_deg,
            g.eclipse.in_3sigma,
            g.rate_rms_deg_s,
            g.false_sun,
        );
        assert!(into - 1200.0 <= 1.0, "seed {seed}: {into}");
        assert!(fine - 2400.0 <= 60.0, "seed {seed}: {fine}");
        // Nothing between the failure and the return but gyro-less packets.
        assert!(
            s.modes.iter().all(|m| !(into < m.t_s && m.t_s < 2400.0)),
            "seed {seed}: {:?}",
            s.modes
        );
        assert!(g.sunlight.ticks > 5_000 && g.eclipse.ticks > 5_000, "{g:?}");
        // Known on every packet but the first seconds' between solutions (no rate yet
        // to carry them on).
        assert!(
            g.sunlight.attitude_known as f64 >= 0.99 * g.sunlight.ticks as f64,
            "{g:?}"
        );
        assert!(consistent(&g.sunlight), "seed {seed}: {g:?}");
        // The star tracker fixes the attitude in eclipse as well.
        assert!(
            g.eclipse.attitude_known as f64 >= 0.99 * g.eclipse.ticks as f64,
            "{g:?}"
        );
        assert!(consistent(&g.eclipse), "seed {seed}: {g:?}");
        // The filter after the return: no larger error than the tracker allows.
        assert!(s.max_error_deg < 1.0, "seed {seed}: {}", s.max_error_deg);
    }
}

/// `realistic` (albedo 0.3 on the sun sensors: the lit Earth gives readings with the Sun
/// out of view), gyros dead from 600 s to the orbit's end: the false-Sun checks refuse
/// readings, and the attitude stays within 3σ of its covariance in sunlight.
#[test]
fn false_suns_are_refused_in_realistic() {
    let sc = with_gyro_failure("realistic", 600.0, 5000.0);
    for seed in 1..=3 {
        let s = run(&sc, seed);
        let g = s.gyroless.expect("gyro-less packets");
        let refused: u32 = g.false_sun.iter().sum();
        println!(
            "seed {seed}: false Suns refused {:?} (field angle, pair, residual); sunlight \
             RMS {:.4?}°, in 3σ {:.4?}, mean z² {:.3}",
            g.false_sun, g.sunlight.rms_deg, g.sunlight.in_3sigma, g.sunlight.mean_z2
        );
        assert!(refused > 0, "seed {seed}: {g:?}");
        assert!(consistent(&g.sunlight), "seed {seed}: {g:?}");
        assert!(
            first(&s, "Fine", 5600.0).is_some_and(|t| t <= 5660.0),
            "{:?}",
            s.modes
        );
    }
}

/// `thesis-3` (sun sensors and magnetometer, no star tracker), gyros dead from 600 s:
/// in sunlight QUEST on the Sun and the field; in eclipse the field alone fixes no
/// attitude, so after the 2 s hold the mode reports it unknown and gives the rate
/// across the field from B-dot.
#[test]
fn without_a_star_tracker_eclipse_leaves_only_the_field() {
    let sc = with_gyro_failure("thesis-3", 600.0, 5000.0);
    let s = run(&sc, 1);
    let g = s.gyroless.expect("gyro-less packets");
    println!("{g:?}");
    assert!(consistent(&g.sunlight), "{g:?}");
    let held = (flight::gyroless::HOLD_S * 20.0) as u64 + 1;
    assert!(g.eclipse.attitude_known <= held, "{g:?}");
    assert!(g.across_field_ticks + held >= g.eclipse.ticks, "{g:?}");
    assert!(
        g.bdot_ticks + 20 >= g.sunlight.ticks + g.eclipse.ticks,
        "{g:?}"
    );
}
