//! Run the filter on a synthetic one-orbit rotation and print its attitude error.
//!
//! `cargo run --release -p ekf-core --example synthetic`
//!
//! The truth turns at orbit rate about −y (docs/simulator-defaults.md), the gyro carries a 1 °/s bias
//! per axis and the ADIS16405 noise figures, and a 70″ (3σ) star tracker reports at
//! 1 Hz. The filter starts 5° off with zero bias. Printed every 500 s: time, attitude
//! error per axis and the filter's 1σ (degrees), and the bias error (°/s).

use ekf_core::{FilterConfig, Measurement, Mekf, Quat, StarMeasurement, math::Vec3, units};

/// A small deterministic normal generator (xorshift64* and Box–Muller), so the example
/// needs nothing beyond the filter.
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
    fn vec3(&mut self, sigma: f64) -> Vec3 {
        Vec3::new(
            self.normal() as f32,
            self.normal() as f32,
            self.normal() as f32,
        ) * sigma as f32
    }
}

fn main() {
    let cfg = FilterConfig::thesis_default();
    let dt = 0.05f32;
    let period = 5677.0f64;
    let rate = Vec3::new(0.0, -(std::f64::consts::TAU / period) as f32, 0.0);
    let bias = Vec3::repeat(units::deg_per_s(1.0));
    let mut noise = Noise(0x1234_5678_9abc_def1);
    let mut truth = Quat::IDENTITY;
    let start = Quat::from_rotation_vector(&Vec3::new(0.0, 0.0, units::DEG * 5.0)).mul(&truth);
    let mut f = Mekf::new(cfg).expect("the default configuration is valid");
    f.init(start.to_array(), [0.0; 3], 0)
        .expect("finite initial state");
    let arw = cfg.gyro.arw_rad_sqrt_s as f64;
    println!(
        "{:>7} {:>28} {:>28} {:>10}",
        "t [s]", "error x/y/z [deg]", "1σ x/y/z [deg]", "|δβ| [°/s]"
    );
    let steps = (period / dt as f64) as usize;
    let (mut sum2, mut n) = ([0.0f64; 3], 0usize);
    for k in 1..=steps {
        truth = ekf_core::propagate::increment(&rate, dt).mul(&truth);
        let gyro = rate + bias + noise.vec3(arw / (dt as f64).sqrt());
        let t = k as f64 * dt as f64;
        let t_us = ekf_core::time::us_from_secs(t).expect("positive time");
        f.propagate(gyro.into(), t_us)
            .expect("gyro sample in range");
        if k % 20 == 0 {
            let meas =
                Quat::from_rotation_vector(&noise.vec3(cfg.star.sigma_rad[0] as f64)).mul(&truth);
            f.update(&[Measurement::Star(StarMeasurement {
                q_eci_to_tracker: meas.to_array(),
                t_us,
            })])
            .expect("a set of one");
        }
        let e = f.estimate().expect("initialised");
        let err = truth.error_from(&Quat::from_array(e.q_eci_to_body));
        if t >= 1000.0 {
            for i in 0..3 {
                sum2[i] += (err[i] as f64).powi(2);
            }
            n += 1;
        }
        if k % 10_000 == 0 || k == steps {
            let db = (Vec3::from(e.gyro_bias_rad_s) - bias).norm() / units::DEG;
            println!(
                "{t:7.0} {:9.5} {:9.5} {:9.5} {:9.5} {:9.5} {:9.5} {db:10.6}",
                err[0] / units::DEG,
                err[1] / units::DEG,
                err[2] / units::DEG,
                e.sigma[0] / units::DEG,
                e.sigma[1] / units::DEG,
                e.sigma[2] / units::DEG,
            );
        }
    }
    let rms: Vec<String> = sum2
        .iter()
        .map(|s| format!("{:.4}", (s / n as f64).sqrt().to_degrees()))
        .collect();
    let h = f.health();
    println!("RMS error for t ≥ 1000 s [deg] x/y/z: {}", rms.join(" / "));
    println!(
        "star-tracker updates fused {}, gated {}; P floors applied {}",
        h.star.fused, h.star.gated, h.floors_applied
    );
}
