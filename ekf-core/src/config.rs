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
        GyroNoise::from_datasheet(
            Arw::DegPerSqrtSecond(0.028),
            Rrw::DegPerSecondPerSqrtSecond(0.00018),
        )
    }
}

/// Angle random walk as a datasheet or Allan-variance plot gives it.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Arw {
    /// °/√hr (most datasheets).
    DegPerSqrtHour(f32),
    /// °/√s (the thesis's Allan-variance figure N).
    DegPerSqrtSecond(f32),
}

/// Rate random walk (IEEE Std 952 coefficient K) as a datasheet gives it.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Rrw {
    /// °/hr/√hr.
    DegPerHourPerSqrtHour(f32),
    /// °/s/√s = °/√s³ (the thesis's K).
    DegPerSecondPerSqrtSecond(f32),
}

impl GyroNoise {
    /// From datasheet figures, through the named conversions of [`crate::units`].
    #[must_use]
    pub fn from_datasheet(arw: Arw, rrw: Rrw) -> GyroNoise {
        GyroNoise {
            arw_rad_sqrt_s: match arw {
                Arw::DegPerSqrtHour(n) => units::arw_deg_per_sqrt_hr(n),
                Arw::DegPerSqrtSecond(n) => units::arw_deg_per_sqrt_s(n),
            },
            rrw_rad_s_sqrt_s: match rrw {
                Rrw::DegPerHourPerSqrtHour(k) => units::rrw_deg_per_hr_sqrt_hr(k),
                Rrw::DegPerSecondPerSqrtSecond(k) => units::rrw_deg_per_s_sqrt_s(k),
            },
        }
    }
}

/// A vector sensor's direction noise as its datasheet gives it.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum VectorNoise {
    /// Direction error, degrees rms (sun sensors).
    DegRms(f32),
    /// Per-axis noise of a field sensor and the typical field magnitude, same unit
    /// (magnetometers: e.g. 1.25e-7 T rms on 30e-6 T).
    FieldRms {
        /// Noise per axis, 1σ.
        noise: f32,
        /// Typical field magnitude.
        magnitude: f32,
    },
}

/// A vector sensor as its datasheet and the mechanical drawing give it.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct VectorSensorFigures {
    /// Rotation body → sensor, row-major.
    pub dcm_body_to_sensor: [[f32; 3]; 3],
    /// Direction noise.
    pub noise: VectorNoise,
}

/// Every filter input in datasheet units; [`FilterConfig::from_datasheet`] converts.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct DatasheetFigures {
    /// Gyro angle random walk.
    pub gyro_arw: Arw,
    /// Gyro rate random walk.
    pub gyro_rrw: Rrw,
    /// Gyro initial bias error, °/s (1σ used for P₀).
    pub gyro_initial_bias_deg_s: f32,
    /// Gyro range, °/s; faster samples are refused.
    pub gyro_range_deg_s: f32,
    /// Star-tracker accuracy, arcsec 3σ per axis.
    pub star_arcsec_3sigma: f32,
    /// Vector sensors by slot.
    pub vector_sensors: [Option<VectorSensorFigures>; MAX_VECTOR_SENSORS],
    /// Initial attitude uncertainty, degrees 1σ per axis (P₀).
    pub initial_attitude_deg: f32,
}

impl DatasheetFigures {
    /// The thesis's sensor set (SPEC §4): ADIS16405 gyro (N = 0.028 °/√s,
    /// K = 0.00018 °/√s³, initial bias 3 °/s, ±300 °/s), a 70″ (3σ) star tracker, two
    /// SS-411 sun sensors at 0.1° rms mounted `R_y(20°)` (slot 0) and `R_y(160°)`
    /// (slot 1), and the ADIS16405 magnetometer, body-aligned (slot 2), 1.25 mgauss
    /// (1.25e-7 T) rms on a ~30 µT field; 30° initial attitude uncertainty.
    #[must_use]
    pub fn thesis() -> DatasheetFigures {
        let sun = |a| VectorSensorFigures {
            dcm_body_to_sensor: rot_y(a),
            noise: VectorNoise::DegRms(0.1),
        };
        DatasheetFigures {
            gyro_arw: Arw::DegPerSqrtSecond(0.028),
            gyro_rrw: Rrw::DegPerSecondPerSqrtSecond(0.00018),
            gyro_initial_bias_deg_s: 3.0,
            gyro_range_deg_s: 300.0,
            star_arcsec_3sigma: 70.0,
            vector_sensors: [
                Some(sun(20.0)),
                Some(sun(160.0)),
                Some(VectorSensorFigures {
                    dcm_body_to_sensor: rot_y(0.0),
                    noise: VectorNoise::FieldRms {
                        noise: 1.25e-7,
                        magnitude: 30e-6,
                    },
                }),
                None,
            ],
            initial_attitude_deg: 30.0,
        }
    }
}

/// `R_y(a) = [[cos a, 0, −sin a], [0, 1, 0], [sin a, 0, cos a]]` (SPEC §4, the thesis's
/// `DCM(2,a)`), `a` in degrees.
#[must_use]
pub fn rot_y(angle_deg: f32) -> [[f32; 3]; 3] {
    let a = angle_deg * units::DEG;
    let (s, c) = (libm::sinf(a), libm::cosf(a));
    [[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]]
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

    /// A sensor rotated by `angle_deg` about body y ([`rot_y`]).
    #[must_use]
    pub fn rot_y_deg(angle_deg: f32, sigma_rad: f32) -> VectorSensorConfig {
        VectorSensorConfig {
            dcm_body_to_sensor: rot_y(angle_deg),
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
    /// [`DatasheetFigures::thesis`] converted, with a 99.9 % gate, 1 s latency limit,
    /// 1 s step limit.
    #[must_use]
    pub fn thesis_default() -> FilterConfig {
        FilterConfig::from_datasheet(&DatasheetFigures::thesis())
    }

    /// Convert datasheet figures (each through a named [`crate::units`] function) and
    /// take the default limits: gate [`CHI2_3_999`], `max_latency_s` 1 s, `max_dt_s` 1 s,
    /// floors 1e-16 rad² and 1e-20 (rad/s)². Check the result with [`Self::validate`]
    /// (done by [`crate::Mekf::new`]).
    #[must_use]
    pub fn from_datasheet(d: &DatasheetFigures) -> FilterConfig {
        let mut vector_sensors = [None; MAX_VECTOR_SENSORS];
        for (out, v) in vector_sensors.iter_mut().zip(d.vector_sensors.iter()) {
            *out = v.map(|v| VectorSensorConfig {
                dcm_body_to_sensor: v.dcm_body_to_sensor,
                sigma_rad: match v.noise {
                    VectorNoise::DegRms(x) => units::deg_rms(x),
                    VectorNoise::FieldRms { noise, magnitude } => {
                        units::vector_noise_to_angle(noise, magnitude)
                    }
                },
            });
        }
        FilterConfig {
            gyro: GyroNoise::from_datasheet(d.gyro_arw, d.gyro_rrw),
            star_sigma_rad: units::arcsec_3sigma(d.star_arcsec_3sigma),
            vector_sensors,
            initial_sigma: InitialSigma {
                attitude_rad: units::deg_rms(d.initial_attitude_deg),
                bias_rad_s: units::deg_per_s(d.gyro_initial_bias_deg_s),
            },
            gate_nis: CHI2_3_999,
            max_latency_s: 1.0,
            max_rate_rad_s: units::deg_per_s(d.gyro_range_deg_s),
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
