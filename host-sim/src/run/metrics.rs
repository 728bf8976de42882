//! The run's metrics against the truth: RMS attitude and bias error, the filter's own
//! σ, consistency (NEES per axis and of the 6-state error, NIS per sensor).

use ekf_core::SensorId;

use crate::run::record::PerSensor;
use crate::truth::math::V3;

/// Running sums of the run's metrics.
#[derive(Debug, Default)]
pub struct Accumulator {
    /// Sum.
    pub n: usize,
    /// Sum.
    pub err2: [f64; 3],
    /// Sum.
    pub bias2: [f64; 3],
    /// Sum.
    pub sig2: [f64; 3],
    /// Sum.
    pub in3: [usize; 3],
    /// Sum.
    pub nes: [f64; 3],
    /// Sum.
    pub nees: f64,
    /// Sum.
    pub max_err: f64,
    nis_sum: [f64; 4],
    nis_n: [u32; 4],
}

impl Accumulator {
    /// Add one step's errors against the truth.
    pub fn add(&mut self, err: &V3, bias_err: &V3, sig: &[f64; 3], p: &[[f32; 6]; 6]) {
        self.n += 1;
        for i in 0..3 {
            self.err2[i] += err[i] * err[i];
            self.bias2[i] += bias_err[i] * bias_err[i];
            self.sig2[i] += sig[i] * sig[i];
            self.nes[i] += (err[i] / sig[i]).powi(2);
            if err[i].abs() <= 3.0 * sig[i] {
                self.in3[i] += 1;
            }
        }
        self.max_err = self.max_err.max(err.norm());
        let pm = nalgebra::Matrix6::<f64>::from_fn(|i, j| f64::from(p[i][j]));
        let dx = nalgebra::Vector6::new(err.x, err.y, err.z, bias_err.x, bias_err.y, bias_err.z);
        // δxᵀ P⁻¹ δx through the Cholesky factor (P from the filter is positive
        // definite; the general inverse is the fallback).
        if let Some(ch) = pm.cholesky() {
            self.nees += dx.dot(&ch.solve(&dx));
        } else if let Some(inv) = pm.try_inverse() {
            self.nees += (dx.transpose() * inv * dx)[(0, 0)];
        }
    }

    /// RMS of a per-axis sum.
    pub fn rms(&self, s: &[f64; 3]) -> [f64; 3] {
        s.map(|x| {
            if self.n > 0 {
                (x / self.n as f64).sqrt()
            } else {
                f64::NAN
            }
        })
    }

    /// Collect the NIS of every fused measurement of a set.
    pub fn nis(&mut self, fused: &[(SensorId, f32)]) {
        for &(sensor, nis) in fused {
            let i = match sensor {
                SensorId::Star => 0,
                SensorId::Vector(slot) => 1 + usize::from(slot).min(2),
            };
            self.nis_sum[i] += f64::from(nis);
            self.nis_n[i] += 1;
        }
    }

    /// Mean NIS per sensor.
    pub fn nis_mean(&self) -> PerSensor<f64> {
        let m = |i: usize| {
            if self.nis_n[i] > 0 {
                self.nis_sum[i] / f64::from(self.nis_n[i])
            } else {
                f64::NAN
            }
        };
        PerSensor {
            star: m(0),
            sun1: m(1),
            sun2: m(2),
            mag: m(3),
        }
    }
}
