//! The f32 flight filter against the f64 reference MEKF over one orbit at 20 Hz with a
//! 1 Hz star tracker, two 5 Hz sun sensors and a 20 Hz magnetometer.

mod common;

use common::reference::{RefMeas, RefMekf};
use common::truth::{self, Truth};
use common::{att_error, q32, q64, v32};
use ekf_core::{FilterConfig, Measurement, Mekf, StarMeasurement};

#[test]
fn f32_filter_tracks_f64_reference_over_one_orbit() {
    let tc = truth::thesis_like(7);
    let mut truth = Truth::new(tc.clone(), 7);
    let mut cfg = FilterConfig::thesis_default();
    cfg.initial_sigma.attitude_rad = 1e-3;
    cfg.initial_sigma.bias_rad_s = 3f32.to_radians();
    let mut f = Mekf::new(cfg).unwrap();
    // Both start from the first star-tracker solution with zero bias.
    let s0 = truth.step();
    f.init(q32(&s0.star), [0.0; 3], s0.t).unwrap();
    let mut r = RefMekf::new(s0.star, common::V3::zeros(), &cfg);
    let mounts = truth::sun_mounts();
    let steps = (truth::ORBIT_S / tc.dt) as usize;
    let (mut max_ratio, mut sum_ratio2, mut n) = (0.0f64, 0.0f64, 0usize);
    let mut max_err_ref = 0.0f64;
    for k in 1..steps {
        let s = truth.step();
        f.propagate(v32(&s.gyro), tc.dt as f32).unwrap();
        r.propagate(&s.gyro, tc.dt);
        let mut set = heapless::Vec::<Measurement, 4>::new();
        let mut rset = Vec::new();
        if k % 20 == 0 {
            set.push(Measurement::Star(StarMeasurement {
                q_eci_to_body: q32(&s.star),
                t_s: s.t,
            }))
            .unwrap();
            rset.push(RefMeas::Star(s.star));
        }
        if k % 4 == 0 {
            for v in s.sun_measurements() {
                set.push(Measurement::Vector(v)).unwrap();
            }
            for (i, b) in s.sun.iter().enumerate() {
                if let Some(b) = b {
                    rset.push(RefMeas::Vector(
                        *b,
                        truth::sun_eci(),
                        mounts[i],
                        tc.sun_sigma,
                    ));
                }
            }
        }
        set.push(Measurement::Vector(s.mag_measurement())).unwrap();
        rset.push(RefMeas::Vector(
            s.mag,
            s.mag_ref,
            common::M3::identity(),
            cfg.vector_sensors[2].unwrap().sigma_rad as f64,
        ));
        let rep = f.update(&set).unwrap();
        let (used, gated) = r.update(&rset);
        assert_eq!(
            (rep.used as usize, rep.gated as usize),
            (used, gated),
            "gating decisions differ at step {k}"
        );
        let e = f.estimate().unwrap();
        let diff = att_error(&q64(e.q_eci_to_body), &r.q);
        let sig = r.sigma_att();
        max_err_ref = max_err_ref.max(att_error(&s.q, &r.q).norm());
        if s.t >= 1000.0 {
            for i in 0..3 {
                let ratio = diff[i].abs() / sig[i];
                max_ratio = max_ratio.max(ratio);
                sum_ratio2 += ratio * ratio;
                n += 1;
            }
            // The filters' own 1σ agree too.
            for i in 0..3 {
                let rel = (e.sigma[i] as f64 - sig[i]).abs() / sig[i];
                assert!(
                    rel < 0.02,
                    "sigma differs by {rel} on axis {i} at t = {}",
                    s.t
                );
            }
        }
    }
    let rms_ratio = (sum_ratio2 / n as f64).sqrt();
    println!(
        "f32 - f64 attitude difference over 1σ: max {max_ratio:.4}, rms {rms_ratio:.4}; reference max error {:.4} deg",
        max_err_ref.to_degrees()
    );
    // f32 carries ~7 digits; the attitude itself is resolved to 1e-7 rad against a σ of
    // ~3e-5 rad, so the two filters should sit within a few percent of one σ.
    assert!(max_ratio < 0.05, "f32 departs from f64 by {max_ratio} σ");
    assert!(rms_ratio < 0.01, "rms f32-f64 difference {rms_ratio} σ");
}
