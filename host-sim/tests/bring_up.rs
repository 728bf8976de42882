//! The first power-up and the warm reset, flown in closed loop: a GPS receiver in its
//! factory state configured by the flight software, and a flight computer that
//! restarts (the MCU alone) while the ADIS16405 keeps the low-power mode it was left
//! in. The devices hold the real parts' awkward contracts: the receiver understands
//! only commands at its own baud and logs nothing until told; the IMU keeps its
//! registers across the MCU reset and refuses frames closer together than its mode's
//! stall; every UART takes bytes at the baud and answers `Ok(0)` while its data
//! register is full.

use flight::link::Mode;
use flight::refs::service::OrbitSource;
use host_sim::run::{Logs, RunOptions, run};
use host_sim::scenario::Scenario;
use host_sim::scenario::faults::Fault;

/// `thesis-4` for `duration_s`, changed by `edit`, seed 1, with logs.
fn fly(duration_s: f64, edit: impl FnOnce(&mut Scenario)) -> Logs {
    let mut sc = Scenario::built_in("thesis-4").expect("built in");
    sc.duration_s = Some(duration_s);
    edit(&mut sc);
    sc.validate().expect("valid scenario");
    run(
        &sc,
        RunOptions {
            seed: 1,
            log: true,
            series_every: 0,
        },
    )
    .expect("the run flies")
    .logs
    .expect("logs")
}

#[test]
fn a_gps_receiver_from_the_factory_is_configured_and_gives_time_and_orbit_within_10_s() {
    let logs = fly(30.0, |sc| sc.gps.factory_state = true);
    let first_known = logs
        .status
        .iter()
        .find(|(_, s)| s.time_known && s.orbit_source == OrbitSource::Gps);
    let Some((t, s)) = first_known else {
        panic!("no GPS time and orbit in 30 s: {:?}", logs.status.last());
    };
    eprintln!(
        "factory receiver: time and orbit known at {t} s, {} attempt(s)",
        s.counters.gps_config_attempts
    );
    assert!(*t <= 10.0, "time and orbit known only at {t} s");
    assert!(s.counters.gps_config_attempts >= 1);
    assert!(s.counters.gps_fixes >= 1);
    // Once logging, the bring-up leaves the receiver alone: one attempt in 30 s.
    let last = &logs.status.last().expect("status packets").1;
    assert_eq!(last.counters.gps_config_attempts, 1, "{:?}", last.counters);
    assert!(last.counters.gps_fixes >= 25, "{:?}", last.counters);
    assert_eq!(last.counters.gps_errors, 0);
    assert_eq!(last.counters.tm_dropped, 0);
}

#[test]
fn without_the_bring_up_a_factory_receiver_stays_silent() {
    // The control: the same receiver, scored by what the board hears before any
    // attempt could have configured it — the first status packet comes at 1 s, the
    // receiver's first log only after the bring-up's commands.
    let logs = fly(3.0, |sc| sc.gps.factory_state = true);
    let (_, first) = logs.status.first().expect("a status packet");
    assert_eq!(first.counters.gps_config_attempts, 1);
    assert!(first.counters.gps_fixes <= 1);
}

#[test]
fn after_a_warm_reset_with_the_imu_in_low_power_mode_the_filter_reaches_fine_again() {
    // SMPL_PRD = 81 (0x51): the flight board's 20 Hz, a low-power-mode setting (75 µs
    // stall). The MCU resets at 300 s and is down 0.5 s; the IMU is not reset.
    let logs = fly(600.0, |sc| {
        sc.gyro.smpl_prd = Some(81);
        sc.faults.push(Fault::McuReset {
            start_s: 300.0,
            duration_s: 0.5,
        });
    });
    let modes: Vec<(f64, Mode)> = logs.modes.clone();
    let fine_before = modes.iter().any(|&(t, m)| t < 300.0 && m == Mode::Fine);
    assert!(fine_before, "{modes:?}");
    // After the reset: Boot again, then WaitImu, then the IMU is found and started
    // in the mode it was left in, and the star tracker brings the filter to Fine.
    let after: Vec<Mode> = modes
        .iter()
        .filter(|&&(t, _)| t >= 300.0)
        .map(|&(_, m)| m)
        .collect();
    assert_eq!(
        after.first().copied(),
        Some(Mode::Boot),
        "the restarted application reports Boot first: {modes:?}"
    );
    let fine_again = modes
        .iter()
        .find(|&&(t, m)| t >= 300.0 && m == Mode::Fine)
        .map(|&(t, _)| t);
    let Some(t_fine) = fine_again else {
        panic!("never Fine after the reset: {modes:?}");
    };
    eprintln!("warm reset at 300 s (0.5 s down): modes after it {after:?}, Fine at {t_fine} s");
    assert!(t_fine < 330.0, "Fine again only at {t_fine} s: {modes:?}");
    // The restarted application counted no IMU start-up faults from a stall it
    // got wrong: the device model records any frame inside its stall as a protocol
    // violation, which would have failed the run.
    let (_, last) = logs.status.last().expect("status packets");
    assert_eq!(last.board.boots, 0, "the simulator has no backup registers");
    assert_eq!(last.counters.tm_dropped, 0);
}
