//! The filter's clock: absolute time stamps in integer microseconds.
//!
//! Every gyro sample and every measurement carries its own time stamp, never a sum of
//! f32 steps: `0.05f32` is 7.45e-10 s long and `0.01f32` 2.2e-10 s short, so summed
//! steps drift off the measurement tags within a minute (docs/filter.md). A `u64` of µs holds
//! 584 000 years, resolves any sample period to 1 µs with no accumulation, and costs a
//! two-instruction subtraction on a 32-bit core where an f64 operation is a ~100
//! instruction software routine.

/// Seconds (f64, e.g. a simulator's or a ground tool's clock) to µs, rounded to the
/// nearest µs; negative or non-finite inputs give `None`.
#[must_use]
pub fn us_from_secs(t_s: f64) -> Option<u64> {
    if (0.0..1.8e13).contains(&t_s) {
        Some((t_s * 1e6 + 0.5) as u64)
    } else {
        None
    }
}

/// µs to seconds (f64).
#[must_use]
pub fn secs_from_us(t_us: u64) -> f64 {
    t_us as f64 * 1e-6
}
