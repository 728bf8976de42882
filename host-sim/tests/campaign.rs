//! The fault campaign, short: one seed, every case, with what the flight software must
//! do under each fault.

use host_sim::campaign::{Row, campaign, cases};
use host_sim::scenario::Scenario;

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
        // Back inside 3σ within two minutes of the fault's end.
        assert!(r.recovery_s <= 120.0, "{r:?}");
    }
    let none = row(&rows, "none");
    assert_eq!((none.rejected, none.reinits), (0, 0), "{none:?}");
    // Star solutions flagged invalid, or repeated by a stuck tracker, are refused one
    // by one: 600 s at 1 Hz.
    assert_eq!(row(&rows, "star invalid").rejected, 600);
    assert_eq!(row(&rows, "star stuck").rejected, 600);
    // 10° outliers are gated, every one of them.
    assert!(row(&rows, "star outlier 10°").gated >= none.gated + 590);
    // A dead sun sensor times out at every poll (5 Hz); a blind one is gated.
    assert_eq!(row(&rows, "sun sensor 1 dead").rejected, 3000);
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
    // A stuck magnetometer axis does not take the estimate with it.
    let stuck = row(&rows, "mag axis z stuck");
    assert!(stuck.worst_max_error_deg < 2.0, "{stuck:?}");
    // Bit errors and lost replies are refused frames, not wrong numbers.
    for name in ["NSP bit errors 1e-4", "NSP replies lost 20 %"] {
        let r = row(&rows, name);
        assert!(r.rejected > 0 && r.worst_rms_deg < 0.1, "{r:?}");
    }
    // Started up to 180° off: the star tracker brings it back.
    assert!(row(&rows, "start 180° off").worst_rms_deg < 0.05);
}
