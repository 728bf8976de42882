//! Filter configuration, built from datasheet figures through [`crate::units`].

use crate::units;

/// The largest number of vector sensors (sun sensors, magnetometers) one filter takes.
pub const MAX_VECTOR_SENSORS: usize = 4;

/// Gyro noise model `ω̃ = ω + β + ηv`, `β̇ = ηu` (SPEC §3).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct GyroNoise {
    /// σv: angle random walk, rad/√s (IEEE Std 952 coefficient N).
    pub arw_rad_sqrt_s: f32,
    /// σu: rate random walk, rad/s^{3/2} (IEEE Std 952 coefficient K).
    pub rrw_rad_s_sqrt_s: f32,
}

impl GyroNoise {
    /// The ADIS16405 figures the thesis measured by Allan variance (SPEC §4):
    /// N = 0.028 °/√s, K = 0.00018 °/√s³.
    #[must_use]
    pub fn adis16405() -> GyroNoise {
        GyroNoise {
            arw_rad_sqrt_s: units::arw_deg_per_sqrt_s(0.028),
            rrw_rad_s_sqrt_s: units::rrw_deg_per_s_sqrt_s(0.00018),
        }
    }
}

/// One vector sensor: its mounting and its direction noise.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct VectorSensorConfig {
    /// `M`: rotation from the body frame to the sensor frame, row-major, so that a
    /// body vector `b` reads `M b` in the sensor frame.
    pub dcm_body_to_sensor: [[f32; 3]; 3],
    /// 1σ direction error per axis, rad.
    pub sigma_rad: f32,
}

impl VectorSensorConfig {
    /// A sensor whose frame is the body frame.
    #[must_use]
    pub fn body_aligned(sigma_rad: f32) -> VectorSensorConfig {
        VectorSensorConfig {
            dcm_body_to_sensor: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            sigma_rad,
        }
    }

    /// A sensor rotated by `angle_deg` about body y, with the SPEC §4 / thesis
    /// `DCM(2,a)` matrix `R_y(a) = [[cos a, 0, −sin a], [0, 1, 0], [sin a, 0, cos a]]`.
    #[must_use]
    pub fn rot_y_deg(angle_deg: f32, sigma_rad: f32) -> VectorSensorConfig {
        let a = angle_deg * units::DEG;
        let (s, c) = (libm::sinf(a), libm::cosf(a));
        VectorSensorConfig {
            dcm_body_to_sensor: [[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]],
            sigma_rad,
        }
    }
}

/// Initial 1σ uncertainty, used for P₀ at every initialisation.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct InitialSigma {
    /// Attitude 1σ per axis, rad.
    pub attitude_rad: f32,
    /// Gyro-bias 1σ per axis, rad/s (the datasheet's initial bias error).
    pub bias_rad_s: f32,
}

/// Everything the filter needs to know about its sensors and limits.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FilterConfig {
    /// Gyro noise.
    pub gyro: GyroNoise,
    /// Star-tracker 1σ per axis, rad (its quaternion is taken as ECI→body).
    pub star_sigma_rad: f32,
    /// The vector sensors, by slot; a measurement names its slot.
    pub vector_sensors: [Option<VectorSensorConfig>; MAX_VECTOR_SENSORS],
    /// P₀ at initialisation.
    pub initial_sigma: InitialSigma,
    /// χ²(3) gate on the normalised innovation squared `νᵀS⁻¹ν`; a measurement above it
    /// is counted and discarded. 16.27 is the 99.9 % point.
    pub gate_nis: f32,
    /// How old a measurement may be (s) and still be applied at its own epoch.
    pub max_latency_s: f32,
    /// Largest accepted gyro rate magnitude, rad/s; larger is an input error.
    pub max_rate_rad_s: f32,
    /// Largest accepted propagation step, s.
    pub max_dt_s: f32,
    /// Floors on the diagonal of P: attitude rad², bias (rad/s)².
    pub p_floor: [f32; 2],
}

/// χ²(3) 99.9 % point.
pub const CHI2_3_999: f32 = 16.27;

impl FilterConfig {
    /// The thesis's sensor set (SPEC §4): ADIS16405 gyro, a 70″ (3σ) star tracker, two
    /// SS-411 sun sensors at 0.1° rms mounted `R_y(20°)` and `R_y(160°)` (slots 0 and
    /// 1), and a body-aligned magnetometer (slot 2) at 1.25e-7 T rms on a ~30 µT field.
    /// P₀: 30° attitude, 3 °/s bias (ADIS16405 initial bias error).
    #[must_use]
    pub fn thesis_default() -> FilterConfig {
        let sun = units::deg_rms(0.1);
        FilterConfig {
            gyro: GyroNoise::adis16405(),
            star_sigma_rad: units::arcsec_3sigma(70.0),
            vector_sensors: [
                Some(VectorSensorConfig::rot_y_deg(20.0, sun)),
                Some(VectorSensorConfig::rot_y_deg(160.0, sun)),
                Some(VectorSensorConfig::body_aligned(
                    units::vector_noise_to_angle(1.25e-7, 30e-6),
                )),
                None,
            ],
            initial_sigma: InitialSigma {
                attitude_rad: units::deg_rms(30.0),
                bias_rad_s: units::deg_per_s(3.0),
            },
            gate_nis: CHI2_3_999,
            max_latency_s: 1.0,
            max_rate_rad_s: units::deg_per_s(300.0),
            max_dt_s: 1.0,
            p_floor: [1e-16, 1e-20],
        }
    }

    /// Check every figure is finite and in range.
    pub fn validate(&self) -> Result<(), crate::ConfigError> {
        use crate::ConfigError as E;
        let pos = |x: f32| x.is_finite() && x > 0.0;
        let nonneg = |x: f32| x.is_finite() && x >= 0.0;
        if !nonneg(self.gyro.arw_rad_sqrt_s) || !nonneg(self.gyro.rrw_rad_s_sqrt_s) {
            return Err(E::GyroNoise);
        }
        if !pos(self.star_sigma_rad) {
            return Err(E::StarSigma);
        }
        for (slot, s) in self.vector_sensors.iter().enumerate() {
            if let Some(s) = s {
                if !pos(s.sigma_rad) {
                    return Err(E::VectorSigma { slot: slot as u8 });
                }
                let m = crate::math::mat3_from_rows(&s.dcm_body_to_sensor);
                let err = (m * m.transpose() - crate::math::Mat3::identity())
                    .abs()
                    .max();
                if !err.is_finite() || err > 1e-4 || m.determinant() < 0.0 {
                    return Err(E::Mounting { slot: slot as u8 });
                }
            }
        }
        if !pos(self.initial_sigma.attitude_rad) || !pos(self.initial_sigma.bias_rad_s) {
            return Err(E::InitialSigma);
        }
        if !pos(self.gate_nis) && self.gate_nis != f32::INFINITY {
            return Err(E::Gate);
        }
        if !nonneg(self.max_latency_s) || !pos(self.max_rate_rad_s) || !pos(self.max_dt_s) {
            return Err(E::Limits);
        }
        if !pos(self.p_floor[0]) || !pos(self.p_floor[1]) {
            return Err(E::Floor);
        }
        Ok(())
    }
}
