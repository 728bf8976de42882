//! The flight step on a fixed input, shared by the bare-metal and host builds.

use ekf_core::{FilterConfig, FilterError, Measurement, Mekf, Quat, StarMeasurement, math::Vec3};

/// Filter step, s (20 Hz).
pub const DT_S: f32 = 0.05;
/// Filter step, µs.
pub const DT_US: u64 = 50_000;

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
    f.init(start.to_array(), [0.0; 3], 0)?;
    for k in 1..=steps {
        truth = ekf_core::propagate::increment(&rate, DT_S).mul(&truth);
        let t_us = u64::from(k) * DT_US;
        f.propagate((rate + bias).into(), t_us)?;
        if k % 20 == 0 {
            f.update(&[Measurement::Star(StarMeasurement {
                q_eci_to_tracker: truth.to_array(),
                t_us,
            })])?;
        }
    }
    let e = f.estimate().ok_or(FilterError::NotInitialised)?;
    Ok(Summary {
        steps,
        star_used: f.health().star.fused,
        error_rad: truth.error_from(&Quat::from_array(e.q_eci_to_body)).norm(),
        sigma_rad: e.sigma[0],
    })
}

/// Cost of the filter's operations, in the units of the `now` clock, each averaged over
/// 20 calls on a converged filter.
#[derive(Clone, Copy, Debug)]
pub struct StepCost {
    /// One propagation.
    pub propagate: u32,
    /// One star-tracker update.
    pub star_update: u32,
    /// One vector-sensor (magnetometer) update.
    pub vector_update: u32,
}

/// Time `propagate`, a star update and a magnetometer update with the clock `now`
/// (ticks, increasing).
pub fn step_costs(mut now: impl FnMut() -> u32) -> Result<StepCost, FilterError> {
    let rate = Vec3::new(0.0, -1.1068e-3, 0.0);
    let mut truth = Quat::IDENTITY;
    let mut f = Mekf::new(FilterConfig::thesis_default()).map_err(|_| FilterError::Numerical)?;
    f.init(truth.to_array(), [0.0; 3], 0)?;
    let mut t_us = 0u64;
    let step = |f: &mut Mekf, truth: &mut Quat, t_us: &mut u64| -> Result<(), FilterError> {
        *truth = ekf_core::propagate::increment(&rate, DT_S).mul(truth);
        *t_us += DT_US;
        f.propagate(rate.into(), *t_us)
    };
    for _ in 0..40 {
        step(&mut f, &mut truth, &mut t_us)?;
    }
    let t0 = now();
    for _ in 0..20 {
        step(&mut f, &mut truth, &mut t_us)?;
    }
    let t1 = now();
    let star = [Measurement::Star(StarMeasurement {
        q_eci_to_tracker: truth.to_array(),
        t_us,
    })];
    for _ in 0..20 {
        f.update(&star)?;
    }
    let t2 = now();
    let r = Vec3::new(0.3, 0.2, 0.9).normalize();
    let b = truth.attitude_matrix() * r;
    let mag = [Measurement::Vector(ekf_core::VectorMeasurement {
        slot: 2,
        dir_sensor: b.into(),
        ref_eci: r.into(),
        t_us,
        sigma_rad: None,
    })];
    for _ in 0..20 {
        f.update(&mag)?;
    }
    let t3 = now();
    Ok(StepCost {
        propagate: t1.wrapping_sub(t0) / 20,
        star_update: t2.wrapping_sub(t1) / 20,
        vector_update: t3.wrapping_sub(t2) / 20,
    })
}
