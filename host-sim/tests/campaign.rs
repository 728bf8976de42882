//! The fault campaign, short: one seed, every case, with what the flight software must
//! do under each fault.

use host_sim::campaigns::fault_campaign::{
    Row, TUMBLE, TUMBLE_CLIPPED, attack_case_name, campaign, cases,
};
use host_sim::scenario::Scenario;
use host_sim::scenario::faults::Attack;

fn row<'a>(rows: &'a [Row], name: &str) -> &'a Row {
    rows.iter().find(|r| r.fault == name).expect(name)
}

#[test]
fn every_fault_is_survived_counted_and_recovered_from() {
    let sc = Scenario::built_in("thesis-4")
        .expect("built-in")
        .with_duration(Some(4800.0));
    let rows = campaign(&sc, &cases(600.0), 1, false).expect("campaign");
    for r in &rows {
        // Never a panic or a non-finite number, whatever the fault.
        assert_eq!((r.panics, r.nan), (0, 0), "{r:?}");
        // Back inside 3σ within two minutes of the fault's end. Not in a 30 °/s
        // tumble: the gyro's scale-factor error (up to 1 %) is then a rate error of up
        // to 0.3 °/s that the filter does not model; the tracker re-initialises it.
        if r.fault != TUMBLE && r.fault != TUMBLE_CLIPPED {
            assert!(r.recovery_s <= 120.0, "{r:?}");
        }
    }
    let none = row(&rows, "none");
    assert_eq!((none.rejected, none.reinits), (0, 0), "{none:?}");
    // Star solutions flagged invalid, or repeated by a stuck tracker, are refused one
    // by one: 600 s at 1 Hz.
    assert_eq!(row(&rows, "star invalid").rejected, 600);
    assert_eq!(row(&rows, "star stuck").rejected, 600);
    // 10° outliers are gated, every one of them.
    assert!(row(&rows, "star outlier 10°").gated >= none.gated + 590);
    // A dead sun sensor times out at 25 polls in a row (5 s at 5 Hz), then is tried
    // once a second (`SUN_BACKOFF_AFTER`): 25 + 595 over 600 s; a blind one is gated.
    let dead = row(&rows, "sun sensor 1 dead").rejected;
    assert!((615..=625).contains(&dead), "{dead}");
    assert!(row(&rows, "sun sensor 1 blind").gated >= none.gated + 2000);
    // A torquer's field or a spike changes the field's strength: refused before the
    // filter (the torquer is on 2 s in 10: 20 % of 600 s at 20 Hz).
    assert_eq!(row(&rows, "torquer 10 µT").rejected, 2400);
    assert!(row(&rows, "mag spikes 20 µT").rejected >= 80);
    // A gyro bias step out-runs the filter's model: detected and re-initialised from
    // the star tracker, the error kept under a degree.
    let step = row(&rows, "gyro bias step 0.1°/s");
    assert!(
        step.reinits >= 1 && step.worst_max_error_deg < 1.0,
        "{step:?}"
    );
    // Failed gyros: the application flies gyro-less, and the filter it starts again
    // from the gyro-less attitude is inside 3σ within a minute of their return.
    let gyros = row(&rows, "gyros failed");
    assert!(gyros.recovery_s <= 60.0, "{gyros:?}");
    // A stuck magnetometer axis does not take the estimate with it.
    let stuck = row(&rows, "mag axis z stuck");
    assert!(stuck.worst_max_error_deg < 2.0, "{stuck:?}");
    // Bit errors and lost replies are refused frames, not wrong numbers.
    for name in ["NSP bit errors 1e-4", "NSP replies lost 20 %"] {
        let r = row(&rows, name);
        assert!(r.rejected > 0 && r.worst_rms_deg < 0.1, "{r:?}");
    }
    // Duplicated replies are drained before the next request, split ones assembled:
    // nothing lost.
    for name in ["NSP replies duplicated 20 %", "NSP replies split"] {
        let r = row(&rows, name);
        assert!(r.rejected == 0 && r.worst_rms_deg < 0.03, "{r:?}");
    }
    // Late replies and replies from the wrong device are timed-out exchanges.
    for name in ["NSP replies late 20 %", "NSP wrong address 20 %"] {
        let r = row(&rows, name);
        assert!(r.rejected > 1000 && r.worst_rms_deg < 0.1, "{r:?}");
    }
    // An IMU reset: the silent samples and the lost configuration are refused, the
    // range written again, the estimate unharmed.
    let reset = row(&rows, "IMU reset, 0.2 s silent");
    assert!(
        reset.rejected >= 4 && reset.worst_max_error_deg < 0.5,
        "{reset:?}"
    );
    // 10 % of 12 000 samples missed: 1200 ± 33 (1σ, binomial); the gap is covered by
    // the next sample's rate.
    let missed = row(&rows, "IMU samples missed 10 %");
    assert!(
        (1000..1400).contains(&missed.rejected) && missed.worst_rms_deg < 0.03,
        "{missed:?}"
    );
    assert!(row(&rows, "IMU jitter 1 ms").worst_rms_deg < 0.03);
    // MISO bit errors: gross values refused (supply word, gyro jump, alarm bits).
    let spi = row(&rows, "SPI bit errors 1e-4");
    assert!(spi.rejected > 0 && spi.worst_rms_deg < 0.05, "{spi:?}");
    // The Earth's light pulls the sun reading off: gated.
    let albedo = row(&rows, "sun sensor 1 albedo 0.3");
    assert!(
        albedo.gated >= none.gated + 300 && albedo.worst_rms_deg < 0.03,
        "{albedo:?}"
    );
    assert!(row(&rows, "star exclusion Sun 30°, limb 20°").rejected > 0);
    // Clipped samples are refused, not integrated.
    assert!(row(&rows, TUMBLE_CLIPPED).rejected >= 600);
    // Started up to 180° off: the star tracker brings it back.
    assert!(row(&rows, "start 180° off").worst_rms_deg < 0.05);
    // One frame a second for 600 s from someone else on the uplink, of every kind:
    // none taken, the estimate untouched.
    for a in Attack::ALL {
        let r = row(&rows, &attack_case_name(a));
        assert_eq!((r.attack_frames, r.attacks_accepted), (600, 0), "{r:?}");
        assert!(r.worst_rms_deg < 0.03 && r.reinits == 0, "{r:?}");
    }
}
