//! What one gyro-less solution costs (`flight::gyroless::GyroLess::update`: the
//! attitude-free false-Sun checks, QUEST, Shuster's covariance, the residual check and
//! the rate), on exact directions of a fixed attitude: a sun sensor with the
//! magnetometer (the sets between star solutions), and both sun sensors, the
//! magnetometer and the star tracker (six directions, once a second).

use ekf_core::config::{Arw, DatasheetFigures, Rrw, VectorNoise, VectorSensorFigures};
use ekf_core::math::Vec3;
use ekf_core::quat::Quat;
use ekf_core::{FilterConfig, StarMeasurement, VectorMeasurement};
use flight::gyroless::GyroLess;

use crate::bench::{Clock, Series};

/// The figures.
#[derive(Clone, Copy, Debug, Default)]
pub struct GyroLessFigures {
    /// One sun sensor and the magnetometer.
    pub sun_mag: Series,
    /// Both sun sensors, the magnetometer and the star tracker.
    pub full: Series,
}

const IDENTITY: [[f32; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

fn config() -> FilterConfig {
    let sensor = |deg| {
        Some(VectorSensorFigures {
            dcm_body_to_sensor: IDENTITY,
            noise: VectorNoise::DegRms(deg),
            correlated: None,
        })
    };
    FilterConfig::from_datasheet(&DatasheetFigures {
        gyro_arw: Arw::DegPerSqrtSecond(0.028),
        gyro_rrw: Rrw::DegPerSecondPerSqrtSecond(1.8e-4),
        gyro_initial_bias_deg_s: 3.0,
        gyro_range_deg_s: 75.0,
        gyro_rate_hz: 20.0,
        star_arcsec_3sigma: [70.0; 3],
        star_dcm_body_to_tracker: IDENTITY,
        vector_sensors: [sensor(0.1), sensor(0.1), sensor(0.24), None],
        initial_attitude_deg: 5.0,
    })
}

/// Every figure over `n` solutions of each set; `None` if a set gave no solution.
pub fn gyroless_costs<F: FnMut() -> u32>(clock: &mut Clock<F>) -> Option<GyroLessFigures> {
    let cfg = config();
    let q = Quat::from_array([0.1, -0.2, 0.3, 0.927_361_85]).normalized()?;
    let dir = |slot: u8, r: [f32; 3], t_us: u64| VectorMeasurement {
        slot,
        dir_sensor: (q.attitude_matrix() * Vec3::new(r[0], r[1], r[2])).into(),
        ref_eci: r,
        t_us,
        sigma_rad: None,
    };
    let mut g = GyroLess::new();
    let mut f = GyroLessFigures::default();
    for k in 0..32u64 {
        let t = k * 200_000;
        let sun = dir(0, [0.6, 0.8, 0.0], t);
        let sun2 = dir(1, [0.62, 0.78, 0.05], t);
        let mag = dir(2, [0.0, 0.6, 0.8], t);
        let (c, r) = clock.time(|| g.update(t, &cfg, &[sun], Some(&mag), None));
        r?;
        f.sun_mag.add(c);
        let star = StarMeasurement {
            q_eci_to_tracker: q.to_array(),
            t_us: t,
        };
        let (c, r) = clock.time(|| g.update(t, &cfg, &[sun, sun2], Some(&mag), Some(&star)));
        r?;
        f.full.add(c);
    }
    Some(f)
}
