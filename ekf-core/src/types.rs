//! Measurements in, estimates and health out. Plain arrays, so the types are the same
//! on every target and can be logged with defmt.

use crate::config::MAX_VECTOR_SENSORS;

/// A star-tracker attitude solution.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct StarMeasurement {
    /// Measured attitude quaternion ECI→body, scalar last (need not be exactly unit).
    pub q_eci_to_body: [f32; 4],
    /// Time the image was taken, s on the filter's clock.
    pub t_s: f64,
}

/// A direction measured by a vector sensor (sun sensor, magnetometer).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct VectorMeasurement {
    /// The sensor's slot in [`crate::FilterConfig::vector_sensors`].
    pub slot: u8,
    /// Measured direction in the sensor frame [any non-zero length; normalised here].
    pub dir_sensor: [f32; 3],
    /// The same direction in ECI from the on-board model [any non-zero length].
    pub ref_eci: [f32; 3],
    /// Time of the measurement, s on the filter's clock.
    pub t_s: f64,
    /// This measurement's 1σ direction error per axis, rad, when it differs from the
    /// configured one — e.g. a magnetometer's `σ_B / |B|` as the field strength changes
    /// along the orbit. `None` uses [`crate::VectorSensorConfig::sigma_rad`].
    pub sigma_rad: Option<f32>,
}

/// One measurement of a set handed to [`crate::Mekf::update`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Measurement {
    /// Star-tracker quaternion.
    Star(StarMeasurement),
    /// Sun sensor or magnetometer direction.
    Vector(VectorMeasurement),
}

impl Measurement {
    /// The measurement's time tag, s.
    #[must_use]
    pub fn t_s(&self) -> f64 {
        match self {
            Measurement::Star(m) => m.t_s,
            Measurement::Vector(m) => m.t_s,
        }
    }
}

/// The filter's output after a step.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Estimate {
    /// Filter time, s.
    pub t_s: f64,
    /// Estimated attitude ECI→body, unit, scalar last, q4 ≥ 0.
    pub q_eci_to_body: [f32; 4],
    /// Estimated gyro bias β̂, rad/s (body frame).
    pub gyro_bias_rad_s: [f32; 3],
    /// Estimated body rate ω̂ = ω̃ − β̂ from the last gyro sample, rad/s.
    pub rate_rad_s: [f32; 3],
    /// 1σ of the error state, `sqrt(diag P)`: attitude rad ×3, bias rad/s ×3.
    pub sigma: [f32; 6],
}

/// Use counts of one sensor.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SensorHealth {
    /// Measurements applied.
    pub used: u32,
    /// Measurements rejected by the innovation gate.
    pub gated: u32,
    /// Normalised innovation squared `νᵀS⁻¹ν` of the last measurement (used or gated).
    pub last_nis: f32,
}

/// Health and consistency telemetry.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Health {
    /// Star tracker.
    pub star: SensorHealth,
    /// Vector sensors by slot.
    pub vector: [SensorHealth; MAX_VECTOR_SENSORS],
    /// Trace of P after the last step (rad² + (rad/s)², mixed units: a size figure).
    pub trace_p: f32,
    /// Times a diagonal element of P was raised to its floor.
    pub floors_applied: u32,
    /// State resets (one per measurement set that used at least one measurement).
    pub resets: u32,
    /// Propagation steps.
    pub propagations: u32,
}

/// What one call of [`crate::Mekf::update`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct UpdateReport {
    /// Measurements applied.
    pub used: u8,
    /// Measurements gated out.
    pub gated: u8,
}
