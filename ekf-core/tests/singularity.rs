//! The thesis's additive star-tracker residual is singular where q4 = 0 (its Fig. 27
//! covariance spike near 2853 s). The multiplicative residual must pass through that
//! attitude with no jump in covariance or error.

mod common;

use common::truth::{Truth, TruthConfig};
use common::{Q64, V3, att_error, q32, q64, qexp, us, v32};
use ekf_core::{FilterConfig, Measurement, Mekf, StarMeasurement};

fn spin(_t: f64) -> V3 {
    // 1 °/s about a fixed tilted axis.
    V3::new(1.0, 1.0, 0.3).normalize() * 1f64.to_radians()
}

#[test]
fn no_jump_when_q4_crosses_zero() {
    let axis = V3::new(1.0, 1.0, 0.3).normalize();
    let tc = TruthConfig {
        q0: qexp(&(axis * 100f64.to_radians())),
        bias0: V3::new(0.01, -0.02, 0.015),
        omega: spin,
        ..common::truth::thesis_like(3)
    };
    let mut truth = Truth::new(tc.clone(), 3);
    let mut cfg = FilterConfig::thesis_default();
    cfg.initial_sigma.attitude_rad = 2e-4;
    cfg.initial_sigma.bias_rad_s = 1e-3;
    let mut f = Mekf::new(cfg).unwrap();
    f.init(q32(&truth.q()), v32(&tc.bias0), 0).unwrap();
    let mut traces = Vec::new();
    let mut crossed = false;
    let mut last_q4 = 1.0f32;
    for k in 1..=(200.0 / tc.dt) as usize {
        let s = truth.step();
        f.propagate(v32(&s.gyro), us(s.t)).unwrap();
        if k % 20 == 0 {
            let m = StarMeasurement {
                q_eci_to_tracker: q32(&s.star),
                t_us: us(s.t),
            };
            let rep = f.update(&[Measurement::Star(m)]).unwrap();
            assert_eq!(rep.fused, 1, "star update gated at t = {}", s.t);
            let e = f.estimate().unwrap();
            // The estimate is kept with q4 ≥ 0, so crossing shows as the true q4 changing sign.
            let q4_true = s.q[3] as f32;
            if q4_true.signum() != last_q4.signum() {
                crossed = true;
            }
            last_q4 = q4_true;
            if s.t >= 40.0 {
                traces.push(e.sigma[..3].iter().map(|x| x * x).sum::<f32>());
                let err = att_error(&s.q, &q64(e.q_eci_to_body));
                for i in 0..3 {
                    assert!(
                        err[i].abs() < 4.0 * e.sigma[i] as f64,
                        "error {} rad > 4σ on axis {i} at t = {}",
                        err[i],
                        s.t
                    );
                }
            }
        }
    }
    assert!(crossed, "the trajectory must take q4 through zero");
    let max = traces.iter().cloned().fold(0.0f32, f32::max);
    let min = traces.iter().cloned().fold(f32::INFINITY, f32::min);
    println!("attitude trace P after star updates, t ≥ 40 s: min {min:.3e}, max {max:.3e} rad²");
    // Steady state: the post-update covariance is the same at every star update.
    assert!(
        max / min < 1.01,
        "covariance moved by {:.3}x across the crossing",
        max / min
    );
    let _ = Q64::zeros();
}
