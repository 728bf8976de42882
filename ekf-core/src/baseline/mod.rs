//! A dense textbook MEKF, the benchmarks' baseline: body-frame error state, full 6×6
//! `P ← Φ P Φᵀ + Q`, and all of a step's measurements stacked into one batch update
//! (`S = H P Hᵀ + R` of 3 rows per measurement, one general inverse, dense Joseph
//! form), as the filter is usually first written from Markley & Crassidis §6.2 or
//! Crassidis & Junkins §7.2. No gating, no latency handling: on-time measurements only.
//!
//! Built only with the `baseline` feature; the flight filter is [`crate::Mekf`].

pub mod body_frame;

use nalgebra::{SMatrix, SVector};

use crate::config::FilterConfig;
use crate::error::FilterError;
use crate::math::{Mat3, Mat6, Vec3, Vec6, cross_matrix, mat3_from_rows, normalize3};
use crate::quat::Quat;
use crate::types::Measurement;

/// The dense baseline filter.
#[derive(Clone, Debug)]
pub struct DenseMekf {
    cfg: FilterConfig,
    q: Quat,
    bias: Vec3,
    p: Mat6,
    t_us: u64,
}

impl DenseMekf {
    /// Initialised at `q`, `bias`, `t_us` with P₀ from the configuration.
    #[must_use]
    pub fn new(cfg: FilterConfig, q: [f32; 4], bias: [f32; 3], t_us: u64) -> DenseMekf {
        let s = cfg.initial_sigma;
        let mut p = Mat6::zeros();
        for i in 0..3 {
            p[(i, i)] = s.attitude_rad * s.attitude_rad;
            p[(i + 3, i + 3)] = s.bias_rad_s * s.bias_rad_s;
        }
        DenseMekf {
            cfg,
            q: Quat::from_array(q).normalized().unwrap_or(Quat::IDENTITY),
            bias: Vec3::from(bias),
            p,
            t_us,
        }
    }

    /// Attitude ECI → body.
    #[must_use]
    pub fn attitude(&self) -> [f32; 4] {
        self.q.canonical().to_array()
    }

    /// Bias estimate, rad/s.
    #[must_use]
    pub fn bias(&self) -> [f32; 3] {
        self.bias.into()
    }

    /// The covariance (body-frame attitude error, bias).
    #[must_use]
    pub fn covariance(&self) -> Mat6 {
        self.p
    }

    /// Propagate to `t_us` with the gyro sample.
    pub fn propagate(&mut self, gyro: [f32; 3], t_us: u64) -> Result<(), FilterError> {
        if t_us <= self.t_us {
            return Err(FilterError::BadTimeStep);
        }
        let dt = (t_us - self.t_us) as f32 * 1e-6;
        let omega = Vec3::from(gyro) - self.bias;
        let (phi11, phi12) = body_frame::transition(&omega, dt);
        let mut phi = Mat6::identity();
        phi.fixed_view_mut::<3, 3>(0, 0).copy_from(&phi11);
        phi.fixed_view_mut::<3, 3>(0, 3).copy_from(&phi12);
        let g = self.cfg.gyro;
        let (q11, q12, q22) = body_frame::process_noise(g.arw_rad_sqrt_s, g.rrw_rad_s_sqrt_s, dt);
        let mut qd = Mat6::zeros();
        for i in 0..3 {
            qd[(i, i)] = q11;
            qd[(i, i + 3)] = q12;
            qd[(i + 3, i)] = q12;
            qd[(i + 3, i + 3)] = q22;
        }
        self.p = phi * self.p * phi.transpose() + qd;
        self.q = Quat::from_rotation_vector(&(omega * dt))
            .mul(&self.q)
            .normalized()
            .ok_or(FilterError::Numerical)?;
        self.t_us = t_us;
        Ok(())
    }

    /// One batch update with every measurement of the set (at most 4).
    pub fn update(&mut self, set: &[Measurement]) -> Result<(), FilterError> {
        match set.len() {
            0 => Ok(()),
            1 => self.batch::<3>(set),
            2 => self.batch::<6>(set),
            3 => self.batch::<9>(set),
            4 => self.batch::<12>(set),
            _ => Err(FilterError::SetTooLarge),
        }
    }

    fn batch<const R: usize>(&mut self, set: &[Measurement]) -> Result<(), FilterError> {
        let a = self.q.attitude_matrix();
        let mut h = SMatrix::<f32, R, 6>::zeros();
        let mut r = SMatrix::<f32, R, R>::zeros();
        let mut y = SVector::<f32, R>::zeros();
        let c = mat3_from_rows(&self.cfg.star.dcm_body_to_tracker);
        let q_mount = Quat::from_attitude_matrix(&c).ok_or(FilterError::Numerical)?;
        for (n, m) in set.iter().enumerate() {
            let o = 3 * n;
            match m {
                Measurement::Star(s) => {
                    let q_t = Quat::from_array(s.q_eci_to_tracker)
                        .normalized()
                        .ok_or(FilterError::ZeroLength)?;
                    let q_b = q_mount.inverse().mul(&q_t);
                    let res = q_b.mul(&self.q.inverse()).canonical().v * 2.0;
                    let sig = self.cfg.star.sigma_rad;
                    let d = Mat3::from_diagonal(&Vec3::new(
                        sig[0] * sig[0],
                        sig[1] * sig[1],
                        sig[2] * sig[2],
                    ));
                    let rb = c.transpose() * d * c;
                    for i in 0..3 {
                        y[o + i] = res[i];
                        h[(o + i, i)] = 1.0;
                        for j in 0..3 {
                            r[(o + i, o + j)] = rb[(i, j)];
                        }
                    }
                }
                Measurement::Vector(v) => {
                    let cfg = self
                        .cfg
                        .vector_sensors
                        .get(usize::from(v.slot))
                        .copied()
                        .flatten()
                        .ok_or(FilterError::UnknownSensor { slot: v.slot })?;
                    let mi = mat3_from_rows(&cfg.dcm_body_to_sensor);
                    let b = normalize3(&Vec3::from(v.dir_sensor)).ok_or(FilterError::ZeroLength)?;
                    let rr = normalize3(&Vec3::from(v.ref_eci)).ok_or(FilterError::ZeroLength)?;
                    let ar = a * rr;
                    let hh = mi * cross_matrix(&ar);
                    let res = b - mi * ar;
                    let sigma = v.sigma_rad.unwrap_or(cfg.sigma_rad);
                    for i in 0..3 {
                        y[o + i] = res[i];
                        r[(o + i, o + i)] = sigma * sigma;
                        for j in 0..3 {
                            h[(o + i, j)] = hh[(i, j)];
                        }
                    }
                }
            }
        }
        let pht = self.p * h.transpose();
        let s = h * pht + r;
        let s_inv = s.try_inverse().ok_or(FilterError::Numerical)?;
        let k = pht * s_inv;
        let dx: Vec6 = k * y;
        let ikh = Mat6::identity() - k * h;
        self.p = ikh * self.p * ikh.transpose() + k * r * k.transpose();
        let da: Vec3 = dx.fixed_rows::<3>(0).into_owned();
        let dq = self.q.xi_mul(&da);
        self.q = Quat {
            v: self.q.v + dq.v * 0.5,
            w: self.q.w + dq.w * 0.5,
        }
        .normalized()
        .ok_or(FilterError::Numerical)?;
        self.bias += dx.fixed_rows::<3>(3).into_owned();
        Ok(())
    }
}
