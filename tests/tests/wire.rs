//! The production drivers against the simulator's independently written devices: what
//! the device puts on the wire, the driver must decode to the same SI values.

use std::cell::RefCell;
use std::rc::Rc;

use host_sim::noise::{Stream, rng_for};
use host_sim::wire::NoDelay;
use host_sim::wire::ProtocolLog;
use host_sim::wire::adis::{AdisDevice, AdisFeed, AdisInputs};
use host_sim::wire::nsp::NspUart;
use host_sim::wire::ss411::{Ss411Device, SunScene};
use host_sim::wire::star::{StarDevice, StarSolution};
use sensor_drivers::adis16405::{Adis16405, GyroRange, Timing};
use sensor_drivers::ss411::{Ss411, Ss411Config, SunValidity};
use sensor_drivers::star_tracker::{QuaternionOrder, StarTracker, StarTrackerConfig};

#[test]
fn adis16405_round_trip_within_one_lsb_in_every_range() {
    let feed = Rc::new(RefCell::new(AdisFeed::default()));
    let mut imu = Adis16405::new(
        AdisDevice::new(
            feed.clone(),
            ProtocolLog::default(),
            rng_for(1, Stream::ImuDevice),
        ),
        NoDelay,
        Timing::default(),
    )
    .verify()
    .map_err(|(_, e)| e)
    .unwrap();
    // Power-on range is ±300 °/s.
    assert_eq!(imu.gyro_range(), GyroRange::Dps300);
    for (range, lsb_deg) in [
        (GyroRange::Dps75, 0.0125),
        (GyroRange::Dps150, 0.025),
        (GyroRange::Dps300, 0.05),
    ] {
        imu.set_filter_and_range(4, range).unwrap();
        let gyro = [
            0.5f64.to_radians(),
            -12.34f64.to_radians(),
            60f64.to_radians(),
        ];
        let mag = [23.1e-6, -4.2e-6, 41.7e-6];
        feed.borrow_mut().inputs = AdisInputs {
            gyro_rad_s: gyro,
            mag_t: mag,
            accel_m_s2: [0.0, 0.0, 9.80665],
            temperature_c: 31.0,
        };
        feed.borrow_mut().fresh = true;
        let s = imu.read_sample().unwrap();
        for i in 0..3 {
            assert!(
                (f64::from(s.gyro_rad_s[i]) - gyro[i]).abs()
                    <= 0.5 * f64::to_radians(lsb_deg) + 1e-7,
                "{range:?} axis {i}"
            );
            // 0.5 mgauss = 50 nT per LSB.
            assert!((f64::from(s.mag_t[i]) - mag[i]).abs() <= 25e-9 + 1e-12);
        }
        assert!((f64::from(s.accel_m_s2[2]) - 9.80665).abs() < 0.5 * 3.333e-3 * 9.80665 + 1e-4);
        assert!((s.temperature_c - 31.0).abs() <= 0.07 + 1e-4);
        assert!(s.new_data && s.diag.is_none());
        // A second read without a new sample has ND clear.
        assert!(!imu.read_sample().unwrap().new_data);
    }
    // Beyond the ±75 °/s range the output saturates.
    imu.set_filter_and_range(4, GyroRange::Dps75).unwrap();
    feed.borrow_mut().inputs.gyro_rad_s = [2.0, 0.0, 0.0];
    let s = imu.read_sample().unwrap();
    assert!((f64::from(s.gyro_rad_s[0]).to_degrees() - 75.0).abs() < 0.0125);
}

#[test]
fn ss411_round_trip_fov_and_eclipse() {
    let scene = Rc::new(RefCell::new(SunScene::default()));
    let mut s = Ss411::new(
        NspUart::new(Ss411Device::new(0x39, 70.0, scene.clone())),
        NoDelay,
        Ss411Config::default(),
    );
    let v = [0.3f64, -0.2, (1.0f64 - 0.13).sqrt()];
    *scene.borrow_mut() = SunScene {
        sun_s: v,
        eclipse: false,
        temperature_c: 21.0,
        ..SunScene::default()
    };
    let r = s.measure().unwrap();
    assert_eq!(r.validity, SunValidity::Valid);
    for i in 0..3 {
        assert!((f64::from(r.sun_s[i]) - v[i]).abs() < 1e-6);
    }
    assert!((s.read_temperature().unwrap() - 21.0).abs() < 1e-6);
    scene.borrow_mut().eclipse = true;
    assert!(!s.measure().unwrap().is_valid());
    let a = 75f64.to_radians();
    *scene.borrow_mut() = SunScene {
        sun_s: [a.sin(), 0.0, a.cos()],
        eclipse: false,
        temperature_c: 21.0,
        ..SunScene::default()
    };
    assert!(!s.measure().unwrap().is_valid());
    // Faults: a blind (saturated) sensor reports its boresight as valid; a dead one
    // does not answer, which the driver reports as a time-out.
    scene.borrow_mut().blind = true;
    let r = s.measure().unwrap();
    assert!(r.is_valid());
    assert_eq!(r.sun_s, [0.0, 0.0, 1.0]);
    scene.borrow_mut().dead = true;
    assert!(matches!(s.measure(), Err(sensor_drivers::Error::Timeout)));
}

#[test]
fn star_tracker_round_trip_in_both_wire_orders() {
    let q = [0.1f64, -0.2, 0.3, (1.0f64 - 0.14).sqrt()];
    for scalar_first in [true, false] {
        let sol = Rc::new(RefCell::new(Some(StarSolution {
            q,
            rate_rad_s: [1e-3, -2e-3, 3e-3],
            epoch_s: 12.5,
            valid: true,
            sequence: 1,
        })));
        let cfg = StarTrackerConfig {
            order: if scalar_first {
                QuaternionOrder::ScalarFirst
            } else {
                QuaternionOrder::ScalarLast
            },
            ..StarTrackerConfig::default()
        };
        let mut t = StarTracker::new(
            NspUart::new(StarDevice::new(0x0E, scalar_first, sol.clone())),
            NoDelay,
            cfg,
        );
        let r = t.read_result().unwrap();
        assert_eq!(r.epoch_s, 12.5);
        let a = r.attitude.unwrap();
        for i in 0..4 {
            assert!((f64::from(a.q_eci_to_body[i]) - q[i]).abs() < 1e-7);
        }
        // The same result again is stale (its sequence number has not advanced).
        assert!(matches!(
            t.read_result(),
            Err(sensor_drivers::Error::StaleResult { sequence: 1 })
        ));
        // A new image without a solution reaches the driver and is refused there.
        {
            let mut s = sol.borrow_mut();
            let s = s.as_mut().unwrap();
            s.valid = false;
            s.sequence = 2;
        }
        assert_eq!(t.read_result().unwrap().attitude, None);
    }
    // A driver configured for the other order than the device decodes a different
    // (wrong) attitude: the order matters and is tested both ways above.
    let sol = Rc::new(RefCell::new(Some(StarSolution {
        q,
        rate_rad_s: [0.0; 3],
        epoch_s: 0.0,
        valid: true,
        sequence: 1,
    })));
    let cfg = StarTrackerConfig {
        order: QuaternionOrder::ScalarLast,
        ..StarTrackerConfig::default()
    };
    let mut t = StarTracker::new(NspUart::new(StarDevice::new(0x0E, true, sol)), NoDelay, cfg);
    let a = t.read_result().unwrap().attitude.unwrap();
    assert!((f64::from(a.q_eci_to_body[3]) - q[3]).abs() > 0.1);
}

#[test]
fn scenario_toml_overrides_and_rejects_unknown_keys() {
    let text = r#"
        name = "eclipse-study"
        duration_s = 600.0
        [star_tracker]
        enabled = false
        [field]
        truth = "wmm"
        flight = "dipole"
        [torques]
        gravity_gradient = true
    "#;
    let s = host_sim::scenario::Scenario::from_toml(text).unwrap();
    assert_eq!(s.duration_s, Some(600.0));
    assert!(!s.star_tracker.enabled && s.sun_sensors.enabled);
    assert!(s.torques.gravity_gradient && !s.torques.aerodynamic);
    assert_eq!(s.gyro.arw_deg_sqrt_s, 0.028);
    assert!(host_sim::scenario::Scenario::from_toml("[gyro]\narw = 1.0\n").is_err());
    let mut bad = s.clone();
    bad.star_tracker.latency_s = 5.0;
    bad.star_tracker.enabled = true;
    assert!(bad.validate().unwrap_err().contains("latency"));
}
