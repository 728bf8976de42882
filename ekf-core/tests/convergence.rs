//! From a 30° initial attitude error and a 3 °/s gyro bias, both a star-tracker-only
//! and a sun-sensor + magnetometer filter converge, with the bias error settling
//! inside its 3σ.

mod common;

use common::truth::{self, Truth};
use common::{V3, att_error, q32, q64, qexp, qmul, us, v32};
use ekf_core::{FilterConfig, Measurement, Mekf, StarMeasurement};

struct Outcome {
    final_att_err_deg: f64,
    final_sigma_deg: f64,
    bias_ok_fraction: f64,
}

fn run(use_star: bool, use_vectors: bool, duration: f64, seed: u64) -> Outcome {
    let mut tc = truth::thesis_like(seed);
    tc.bias0 = V3::new(3.0, -3.0, 3.0) * 1f64.to_radians();
    let mut truth = Truth::new(tc.clone(), seed);
    let mut f = Mekf::new(FilterConfig::thesis_default()).unwrap();
    // 30° off about a skewed axis, bias assumed zero; P₀ = 30°, 3 °/s (the defaults).
    let off = qexp(&(V3::new(1.0, -2.0, 0.5).normalize() * 30f64.to_radians()));
    f.init(q32(&qmul(&off, &truth.q())), [0.0; 3], 0).unwrap();
    let steps = (duration / tc.dt) as usize;
    let (mut bias_in, mut bias_n) = (0usize, 0usize);
    let mut last = (0.0, 0.0);
    for k in 1..=steps {
        let s = truth.step();
        f.propagate(v32(&s.gyro), us(s.t)).unwrap();
        let mut set = heapless::Vec::<Measurement, 4>::new();
        if use_star && k % 20 == 0 {
            set.push(Measurement::Star(StarMeasurement {
                q_eci_to_tracker: q32(&s.star),
                t_us: us(s.t),
            }))
            .unwrap();
        }
        if use_vectors {
            if k % 4 == 0 {
                for v in s.sun_measurements() {
                    set.push(Measurement::Vector(v)).unwrap();
                }
            }
            set.push(Measurement::Vector(s.mag_measurement())).unwrap();
        }
        f.update(&set).unwrap();
        let e = f.estimate().unwrap();
        if s.t > duration - 200.0 {
            for i in 0..3 {
                let be = (e.gyro_bias_rad_s[i] as f64 - s.bias[i]).abs();
                bias_in += usize::from(be < 3.0 * e.sigma[3 + i] as f64);
                bias_n += 1;
            }
        }
        let err = att_error(&s.q, &q64(e.q_eci_to_body)).norm().to_degrees();
        let sig = (e.sigma[0].powi(2) + e.sigma[1].powi(2) + e.sigma[2].powi(2)).sqrt() as f64;
        last = (err, sig.to_degrees());
    }
    let h = f.health();
    println!(
        "star {use_star} vectors {use_vectors}: final error {:.7}°, 1σ(total) {:.7}°, star used/gated {}/{}, vector used/gated {}/{}",
        last.0,
        last.1,
        h.star.fused,
        h.star.gated,
        h.vector.iter().map(|v| v.fused).sum::<u32>(),
        h.vector.iter().map(|v| v.gated).sum::<u32>()
    );
    Outcome {
        final_att_err_deg: last.0,
        final_sigma_deg: last.1,
        bias_ok_fraction: bias_in as f64 / bias_n as f64,
    }
}

/// Converged: final error below `max_deg` and inside 3σ, bias inside 3σ ≥ 95 % of the
/// last 200 s.
fn assert_converged(o: &Outcome, max_deg: f64) {
    assert!(
        o.final_att_err_deg < max_deg,
        "attitude error {}°",
        o.final_att_err_deg
    );
    assert!(o.final_att_err_deg < 3.0 * o.final_sigma_deg);
    assert!(
        o.bias_ok_fraction > 0.95,
        "bias inside 3σ only {:.3} of the time",
        o.bias_ok_fraction
    );
}

#[test]
fn star_tracker_only_converges_from_30_deg_and_3_deg_s_bias() {
    assert_converged(&run(true, false, 600.0, 11), 0.02);
}

#[test]
fn sun_and_magnetometer_converge_from_30_deg_and_3_deg_s_bias() {
    assert_converged(&run(false, true, 1200.0, 12), 0.3);
}
