//! Where the sensors sit on the body, as the scenario states it: the nominal mountings
//! the truth models fly and the flight configuration carries.

use crate::scenario::Scenario;
use crate::truth::math::{M3, r1, r2, r3};

/// The star tracker's mounting, body → tracker.
pub fn star_mount(sc: &Scenario) -> M3 {
    let [yaw, pitch, roll] = sc.star_tracker.mount_euler_321_deg.map(f64::to_radians);
    r1(roll) * r2(pitch) * r3(yaw)
}

/// A sun sensor's mounting, body → sensor.
pub fn sun_mount(sc: &Scenario, i: usize) -> M3 {
    r2(sc.sun_sensors.mount_rot_y_deg[i].to_radians())
}
