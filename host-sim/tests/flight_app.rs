//! The flight application in the closed loop: its modes and its orbit sources, read
//! from the telemetry the ground decoded.

use flight::link::Mode;
use flight::refs::service::OrbitSource;
use host_sim::run::{Logs, RunOptions, RunResult, run};
use host_sim::scenario::Scenario;

fn fly_logged(sc: &Scenario, seed: u64) -> (RunResult, Logs) {
    let mut r = run(
        sc,
        RunOptions {
            seed,
            log: true,
            series_every: 0,
        },
    )
    .expect("run");
    let logs = r.logs.take().expect("logs");
    (r, logs)
}

#[test]
fn modes_run_boot_coarse_fine_and_back_when_the_star_tracker_goes_off() {
    // thesis-4's sensors; the tracker returns no solution from 200 s to 260 s.
    let mut sc = Scenario::built_in("thesis-4").unwrap();
    sc.duration_s = Some(400.0);
    sc.metrics_from_s = 0.0;
    sc.star_tracker.outages = vec![[200.0, 260.0]];
    let (r, logs) = fly_logged(&sc, 3);
    let seq: Vec<Mode> = logs.modes.iter().map(|m| m.1).collect();
    println!("modes: {:?}", logs.modes);
    assert_eq!(
        seq,
        [
            Mode::Boot,
            Mode::WaitImu,
            Mode::Coarse,
            Mode::Fine,
            Mode::Coarse,
            Mode::Fine
        ]
    );
    // Fine → coarse once the tracker has been silent for 10 solution periods; back to
    // fine with the first solution fused after the outage.
    let to_coarse = logs.modes[4].0;
    let to_fine = logs.modes[5].0;
    assert!(
        (209.0..=212.0).contains(&to_coarse),
        "coarse at {to_coarse} s"
    );
    assert!(
        (260.0..=261.5).contains(&to_fine),
        "fine again at {to_fine} s"
    );
    // Telemetry counts the five transitions after Boot, and the tracker's empty results:
    // one per image it took without a solution (reading the same result again is
    // stale, refused by the driver on its sequence number, and not counted).
    let status = logs.status.last().expect("status packets").1;
    assert_eq!(status.mode_transitions, 5);
    assert_eq!(r.summary.mode_transitions, 5);
    assert!(
        (59..=61).contains(&status.counters.star_invalid),
        "{} empty star results",
        status.counters.star_invalid
    );
    // In coarse mode the sun sensors and magnetometer hold the attitude to their own
    // accuracy (thesis-3 level), and the star tracker brings it back to its floor.
    let err_at = |t0: f64, t1: f64| {
        logs.samples
            .iter()
            .filter(|s| s.t >= t0 && s.t < t1)
            .map(|s| s.err.iter().map(|e| e * e).sum::<f64>().sqrt().to_degrees())
            .fold(0.0f64, f64::max)
    };
    assert!(
        err_at(210.0, 260.0) < 1.5,
        "coarse error {}",
        err_at(210.0, 260.0)
    );
    assert!(
        err_at(300.0, 400.0) < 0.1,
        "fine error {}",
        err_at(300.0, 400.0)
    );
}

#[test]
fn a_gps_outage_falls_back_to_the_uplinked_orbit() {
    // Sun sensors and magnetometer only (thesis-3), where the reference vectors carry
    // the whole attitude: GPS is lost from 300 s to 2 300 s and the ground uplinks a
    // state vector (100 m, 0.1 m/s 1σ) at 600 s.
    let mut sc = Scenario::built_in("thesis-3").unwrap();
    sc.duration_s = Some(3000.0);
    sc.metrics_from_s = 1000.0;
    sc.gps.outages = vec![[300.0, 2300.0]];
    sc.ground.state_vector_at_s = vec![600.0];
    let (r, logs) = fly_logged(&sc, 5);
    let source_at = |t: f64| {
        logs.status
            .iter()
            .find(|(ts, _)| *ts >= t)
            .map(|(_, s)| (s.orbit_source, s.orbit_epoch_gps_s))
            .expect("status")
    };
    // GPS time at t = 0, from a status while fixes come every second.
    let (t_ref, s_ref) = logs.status.iter().find(|(t, _)| *t >= 250.0).unwrap();
    assert_eq!(s_ref.orbit_source, OrbitSource::Gps);
    let t0 = s_ref.orbit_epoch_gps_s - t_ref;
    // Before the uplink: still the last GPS fix (epoch ≈ 300 s), propagated with J2.
    let (src, epoch) = source_at(500.0);
    assert_eq!(src, OrbitSource::Gps);
    assert!((epoch - t0 - 299.0).abs() < 2.0, "fix epoch {}", epoch - t0);
    // After it: the uplink.
    let (src, epoch) = source_at(700.0);
    assert_eq!(src, OrbitSource::Uplink);
    assert!(
        (epoch - t0 - 600.0).abs() < 1.0,
        "uplink epoch {}",
        epoch - t0
    );
    assert_eq!(source_at(2200.0).0, OrbitSource::Uplink);
    // GPS back.
    assert_eq!(source_at(2400.0).0, OrbitSource::Gps);
    // The application kept fusing sun and field references through the outage, and
    // the attitude stayed at the no-outage run's accuracy.
    let fused_in = |t0: f64, t1: f64| {
        let c = |t: f64| {
            logs.status
                .iter()
                .find(|(ts, _)| *ts >= t)
                .map(|(_, s)| s.counters.ref_unavailable)
                .unwrap_or(0)
        };
        c(t1) - c(t0)
    };
    assert_eq!(
        fused_in(300.0, 2300.0),
        0,
        "references were missing in the outage"
    );
    let mut clear = sc.clone();
    clear.gps.outages.clear();
    clear.ground.state_vector_at_s.clear();
    let (base, _) = fly_logged(&clear, 5);
    println!(
        "RMS with outage {:?}, without {:?}",
        r.summary.rms_deg, base.summary.rms_deg
    );
    for i in 0..3 {
        assert!(
            r.summary.rms_deg[i] < 1.2 * base.summary.rms_deg[i] + 0.01,
            "axis {i}: {} vs {}",
            r.summary.rms_deg[i],
            base.summary.rms_deg[i]
        );
    }
}

#[test]
fn without_gps_or_uplink_only_the_star_tracker_can_start_the_filter() {
    // No GPS, no uplinked orbit: the sun sensors and magnetometer have no references,
    // so thesis-4 starts from its first star solution and fuses only the tracker.
    let mut sc = Scenario::built_in("thesis-4").unwrap();
    sc.duration_s = Some(120.0);
    sc.gps.enabled = false;
    let (r, logs) = fly_logged(&sc, 2);
    assert!(r.summary.initialised_at_s < 1.5);
    assert_eq!(
        r.summary.used.sun1 + r.summary.used.sun2 + r.summary.used.mag,
        0
    );
    assert!(r.summary.used.star >= 115);
    let s = logs.status.last().unwrap().1;
    assert_eq!(s.orbit_source, OrbitSource::None);
    assert!(s.counters.ref_unavailable > 0);
    assert!(s.time_known, "the set-time command was taken");
}

#[test]
fn estimate_csv_is_what_came_down_the_link() {
    let mut sc = Scenario::built_in("thesis-1").unwrap();
    sc.duration_s = Some(30.0);
    let (r, logs) = fly_logged(&sc, 1);
    assert_eq!(r.summary.telemetry_errors, 0);
    assert_eq!(r.summary.telemetry_lost, 0);
    // One attitude packet a tick and four housekeeping packets (sensors, health,
    // status, and the set-time verdict) once a second.
    let ticks = (30.0 / sc.step_s) as u64 + 1;
    assert!(r.summary.telemetry_frames >= ticks + 3 * 29);
    // Rows start when the spacecraft reports its filter running, one per tick after.
    let first = logs.est.first().unwrap().t;
    assert!((first - r.summary.initialised_at_s).abs() < 1e-9);
    assert_eq!(
        logs.est.len() as u64,
        ((30.0 - first) / sc.step_s).round() as u64 + 1
    );
}
