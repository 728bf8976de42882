//! `host-sim scenarios`: List the built-in scenarios.

use super::*;

pub fn exec() -> Result<(), CliError> {
    for name in BUILT_IN {
        let s = Scenario::built_in(name).expect("built-in");
        println!(
            "{name}: star tracker {}, sun sensors {}, magnetometer {}",
            s.star_tracker.enabled, s.sun_sensors.enabled, s.magnetometer.enabled
        );
    }
    Ok(())
}
