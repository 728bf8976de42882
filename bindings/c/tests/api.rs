//! The C API against ekf-core called directly: the same configuration (the thesis's,
//! through `ekf_config_thesis` and the C struct) and the same inputs give the same
//! estimate bit for bit; errors come back as their codes.

use ekf_c::*;
use ekf_core::config::DatasheetFigures;
use ekf_core::{FilterConfig, Measurement, Mekf, StarMeasurement, VectorMeasurement};

#[test]
fn the_c_api_is_the_filter_bit_for_bit() {
    let mut cfg = EkfConfig::default();
    assert_eq!(ekf_config_thesis(Some(&mut cfg)), EKF_OK);
    let mut h = 0;
    assert_eq!(ekf_create(Some(&cfg), Some(&mut h)), EKF_OK);
    let mut direct = Mekf::new(FilterConfig::from_datasheet(&DatasheetFigures::thesis())).unwrap();
    let q0 = [0.1, -0.2, 0.3, 0.927_361_85];
    assert_eq!(
        ekf_init(h, Some(&EkfQuat { v: q0 }), Some(&EkfVec3::default()), 0),
        EKF_OK
    );
    direct.init(q0, [0.0; 3], 0).unwrap();
    for k in 1..=400u64 {
        let t_us = k * 50_000;
        let g = [0.01, -0.021 + 1e-5 * (k as f32).sin(), 0.004];
        assert_eq!(ekf_propagate(h, Some(&EkfVec3 { v: g }), t_us), EKF_OK);
        direct.propagate(g, t_us).unwrap();
        if k % 4 == 0 {
            let sun = EkfVectorMeasurement {
                slot: 0,
                dir_sensor: [0.6, 0.8, 0.0],
                ref_eci: [0.62, 0.78, 0.05],
                t_us,
                sigma_rad: 0.0,
            };
            let star_q = [0.1, -0.2 + 1e-4, 0.3, 0.927_361_85];
            let mut set = EkfMeasurementSet {
                n_vector: 1,
                has_star: u8::from(k % 20 == 0),
                star: EkfStarMeasurement {
                    q_eci_to_tracker: star_q,
                    t_us,
                },
                ..EkfMeasurementSet::default()
            };
            set.vector[0] = sun;
            let mut report = EkfReport::default();
            assert_eq!(ekf_update(h, Some(&set), Some(&mut report)), EKF_OK);
            let mut list = vec![Measurement::Vector(VectorMeasurement {
                slot: 0,
                dir_sensor: sun.dir_sensor,
                ref_eci: sun.ref_eci,
                t_us,
                sigma_rad: None,
            })];
            if k % 20 == 0 {
                list.push(Measurement::Star(StarMeasurement {
                    q_eci_to_tracker: star_q,
                    t_us,
                }));
            }
            let r = direct.update(&list).unwrap();
            assert_eq!(report.n as usize, r.statuses().len());
            assert_eq!(report.fused, u32::from(r.fused));
            for (c, d) in report.entries.iter().zip(r.statuses()) {
                assert_eq!(c.nis.to_bits(), d.nis.to_bits());
            }
        }
    }
    let mut e = EkfEstimate::default();
    assert_eq!(ekf_estimate(h, Some(&mut e)), EKF_OK);
    let d = direct.estimate().unwrap();
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&e.q_eci_to_body), bits(&d.q_eci_to_body));
    assert_eq!(bits(&e.gyro_bias_rad_s), bits(&d.gyro_bias_rad_s));
    assert_eq!(bits(&e.sigma), bits(&d.sigma));
    assert_eq!(e.t_us, d.t_us);
    assert_eq!(ekf_destroy(h), EKF_OK);
}

#[test]
fn null_pointers_and_bad_sets_are_codes() {
    assert_eq!(ekf_config_thesis(None), EKF_E_NULL);
    assert_eq!(ekf_create(None, None), EKF_E_NULL);
    assert_eq!(
        ekf_estimate(7, Some(&mut EkfEstimate::default())),
        EKF_E_HANDLE
    );
    let mut cfg = EkfConfig::default();
    assert_eq!(ekf_config_thesis(Some(&mut cfg)), EKF_OK);
    cfg.vector[0].noise_deg_rms = 0.0;
    let mut h = 0;
    assert_eq!(
        ekf_create(Some(&cfg), Some(&mut h)),
        EKF_E_CONFIG_VECTOR_SIGMA
    );
    assert_eq!(ekf_config_thesis(Some(&mut cfg)), EKF_OK);
    assert_eq!(ekf_create(Some(&cfg), Some(&mut h)), EKF_OK);
    // More vector measurements than a set holds, and an update before any init.
    let too_many = EkfMeasurementSet {
        n_vector: 9,
        ..EkfMeasurementSet::default()
    };
    assert_eq!(ekf_update(h, Some(&too_many), None), EKF_E_SET_TOO_LARGE);
    let full = EkfMeasurementSet {
        n_vector: 8,
        has_star: 1,
        ..EkfMeasurementSet::default()
    };
    assert_eq!(ekf_update(h, Some(&full), None), EKF_E_SET_TOO_LARGE);
    let one = EkfMeasurementSet {
        has_star: 1,
        ..EkfMeasurementSet::default()
    };
    assert_eq!(ekf_update(h, Some(&one), None), EKF_E_NOT_INITIALISED);
    assert_eq!(ekf_destroy(h), EKF_OK);
}
