//! The flight step on a fixed input, shared by the bare-metal and host builds.

use ekf_core::{FilterConfig, FilterError, Measurement, Mekf, Quat, StarMeasurement, math::Vec3};

/// Filter step, s (20 Hz).
pub const DT_S: f32 = 0.05;

/// What a fixed-input run reports.
#[derive(Clone, Copy, Debug)]
pub struct Summary {
    /// Steps run.
    pub steps: u32,
    /// Star-tracker updates applied.
    pub star_used: u32,
    /// Final attitude error, rad (norm).
    pub error_rad: f32,
    /// Final attitude 1σ on x, rad.
    pub sigma_rad: f32,
}

/// Run `steps` 20 Hz steps on a noiseless constant rotation at orbit rate about −y
/// with a 0.5 °/s gyro bias, a star-tracker solution every 20 steps (1 Hz), starting
/// 2° off with zero bias.
pub fn run_fixed_input(steps: u32) -> Result<Summary, FilterError> {
    let rate = Vec3::new(0.0, -1.1068e-3, 0.0);
    let bias = Vec3::repeat(0.5f32.to_radians());
    let mut truth = Quat::IDENTITY;
    let mut f = Mekf::new(FilterConfig::thesis_default()).map_err(|_| FilterError::Numerical)?;
    let start = Quat::from_rotation_vector(&Vec3::new(2f32.to_radians(), 0.0, 0.0));
    f.init(start.to_array(), [0.0; 3], 0.0)?;
    for k in 1..=steps {
        truth = ekf_core::propagate::increment(&rate, DT_S).mul(&truth);
        f.propagate((rate + bias).into(), DT_S)?;
        if k % 20 == 0 {
            let t_s = f64::from(k) * f64::from(DT_S);
            f.update(&[Measurement::Star(StarMeasurement {
                q_eci_to_body: truth.to_array(),
                t_s,
            })])?;
        }
    }
    let e = f.estimate().ok_or(FilterError::NotInitialised)?;
    Ok(Summary {
        steps,
        star_used: f.health().star.used,
        error_rad: truth.error_from(&Quat::from_array(e.q_eci_to_body)).norm(),
        sigma_rad: e.sigma[0],
    })
}
