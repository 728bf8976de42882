//! Property tests: quaternion algebra, and that no input can break the filter.

mod common;

use common::{dcm, q64};
use ekf_core::{
    FilterConfig, FilterError, Measurement, Mekf, Quat, StarMeasurement, VectorMeasurement,
};
use proptest::prelude::*;

fn unit_quat() -> impl Strategy<Value = Quat> {
    (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0)
        .prop_filter_map("non-zero", |(a, b, c, d)| {
            Quat::from_array([a, b, c, d]).normalized()
        })
}

/// Any f32 at all: NaN, ±Inf, huge, tiny, subnormal, and ordinary values.
fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        proptest::num::f32::ANY,
        -10.0f32..10.0,
        -1e-3f32..1e-3,
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(0.0),
    ]
}

fn any_vec3() -> impl Strategy<Value = [f32; 3]> {
    [any_f32(), any_f32(), any_f32()]
}

fn any_measurement() -> impl Strategy<Value = Measurement> {
    prop_oneof![
        ([any_f32(), any_f32(), any_f32(), any_f32()], -2.0f64..0.5).prop_map(|(q, dt)| {
            Measurement::Star(StarMeasurement {
                q_eci_to_body: q,
                t_s: 1.0 + dt,
            })
        }),
        (
            0u8..5,
            any_vec3(),
            any_vec3(),
            -2.0f64..0.5,
            proptest::option::of(any_f32())
        )
            .prop_map(|(slot, b, r, dt, sigma_rad)| {
                Measurement::Vector(VectorMeasurement {
                    slot,
                    dir_sensor: b,
                    ref_eci: r,
                    t_s: 1.0 + dt,
                    sigma_rad,
                })
            }),
    ]
}

/// A filter at t = 1 s, after 20 steps of a gentle rotation.
fn running_filter() -> Mekf {
    let mut f = Mekf::new(FilterConfig::thesis_default()).unwrap();
    f.init([0.1, 0.2, 0.3, 0.9], [0.01, -0.02, 0.005], 0.0)
        .unwrap();
    for _ in 0..20 {
        f.propagate([0.02, -0.01, 0.03], 0.05).unwrap();
    }
    f
}

fn assert_healthy(f: &Mekf) {
    let e = f.estimate().unwrap();
    let p = f.covariance().unwrap();
    assert!(e.q_eci_to_body.iter().all(|c| c.is_finite()));
    let n: f32 = e.q_eci_to_body.iter().map(|c| c * c).sum();
    assert!((n - 1.0).abs() < 1e-5, "quaternion norm² {n}");
    assert!(
        e.gyro_bias_rad_s
            .iter()
            .chain(e.rate_rad_s.iter())
            .all(|c| c.is_finite())
    );
    for i in 0..6 {
        assert!(
            p[i][i] > 0.0 && p[i][i].is_finite(),
            "P[{i}][{i}] = {}",
            p[i][i]
        );
        for j in 0..6 {
            assert!(p[i][j].is_finite());
            assert_eq!(p[i][j], p[j][i], "P not symmetric at {i},{j}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn product_composes_attitude_matrices(p in unit_quat(), q in unit_quat()) {
        let lhs = p.mul(&q).attitude_matrix();
        let rhs = p.attitude_matrix() * q.attitude_matrix();
        prop_assert!((lhs - rhs).abs().max() < 1e-5);
        // And against the f64 element-wise formula.
        let a64 = dcm(&q64(q.to_array()));
        let a32 = q.attitude_matrix();
        for i in 0..3 { for j in 0..3 { prop_assert!((a32[(i, j)] as f64 - a64[(i, j)]).abs() < 1e-6); } }
    }

    #[test]
    fn q_and_minus_q_are_one_rotation(q in unit_quat()) {
        let m = Quat::from_array(q.to_array().map(|c| -c));
        prop_assert!((q.attitude_matrix() - m.attitude_matrix()).abs().max() < 1e-6);
        prop_assert!(q.error_from(&m).norm() < 1e-6);
    }

    #[test]
    fn dcm_round_trips_through_shepperd(q in unit_quat()) {
        let back = Quat::from_attitude_matrix(&q.attitude_matrix()).unwrap();
        prop_assert!(back.error_from(&q).norm() < 2e-6);
    }

    #[test]
    fn propagate_with_any_input_is_ok_and_healthy_or_refused_unchanged(g in any_vec3(), dt in any_f32()) {
        let mut f = running_filter();
        let before = (f.estimate(), f.covariance(), *f.health());
        match f.propagate(g, dt) {
            Ok(()) => assert_healthy(&f),
            Err(_) => prop_assert_eq!(before, (f.estimate(), f.covariance(), *f.health())),
        }
    }

    #[test]
    fn update_with_any_set_is_ok_and_healthy_or_refused_unchanged(set in proptest::collection::vec(any_measurement(), 0..6)) {
        let mut f = running_filter();
        let before = (f.estimate(), f.covariance(), *f.health());
        match f.update(&set) {
            Ok(_) => assert_healthy(&f),
            Err(_) => prop_assert_eq!(before, (f.estimate(), f.covariance(), *f.health())),
        }
    }

    #[test]
    fn non_finite_inputs_are_errors(i in 0usize..4, bad in prop_oneof![Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY)]) {
        let mut f = running_filter();
        let before = (f.estimate(), f.covariance());
        let mut g = [0.01f32, 0.0, 0.0];
        g[i % 3] = bad;
        prop_assert_eq!(f.propagate(g, 0.05), Err(FilterError::NonFinite));
        prop_assert_eq!(f.propagate([0.0; 3], bad), Err(FilterError::NonFinite));
        let mut q = [0.0f32, 0.0, 0.0, 1.0];
        q[i] = bad;
        let m = Measurement::Star(StarMeasurement { q_eci_to_body: q, t_s: 1.0 });
        prop_assert_eq!(f.update(&[m]), Err(FilterError::NonFinite));
        let mut b = [0.0f32, 0.0, 1.0];
        b[i % 3] = bad;
        let v = Measurement::Vector(VectorMeasurement { slot: 2, dir_sensor: b, ref_eci: [0.0, 0.0, 1.0], t_s: 1.0, sigma_rad: None });
        prop_assert_eq!(f.update(&[v]), Err(FilterError::NonFinite));
        prop_assert_eq!(before, (f.estimate(), f.covariance()));
    }

    #[test]
    fn long_random_runs_keep_p_symmetric_positive(steps in proptest::collection::vec((any_vec3(), any_f32(), proptest::collection::vec(any_measurement(), 0..3)), 1..40)) {
        let mut f = running_filter();
        for (g, dt, set) in steps {
            let _ = f.propagate(g, dt);
            let now = f.estimate().unwrap().t_s;
            // Re-time the set to the filter clock so most of it is in the window.
            let set: Vec<Measurement> = set.into_iter().map(|m| match m {
                Measurement::Star(mut s) => { s.t_s += now - 1.0; Measurement::Star(s) }
                Measurement::Vector(mut v) => { v.t_s += now - 1.0; Measurement::Vector(v) }
            }).collect();
            let _ = f.update(&set);
            assert_healthy(&f);
        }
    }
}

#[test]
fn a_star_solution_ten_degrees_off_is_gated_and_changes_nothing() {
    let mut f = running_filter();
    // Converge on truth first so the covariance is small.
    let e0 = f.estimate().unwrap();
    for _ in 0..30 {
        let q = f.estimate().unwrap().q_eci_to_body;
        let t = f.estimate().unwrap().t_s;
        f.update(&[Measurement::Star(StarMeasurement {
            q_eci_to_body: q,
            t_s: t,
        })])
        .unwrap();
        f.propagate(e0.gyro_bias_rad_s, 0.05).unwrap();
    }
    let e = f.estimate().unwrap();
    let off = Quat::from_rotation_vector(&ekf_core::math::Vec3::new(10f32.to_radians(), 0.0, 0.0))
        .mul(&Quat::from_array(e.q_eci_to_body));
    let before = (f.estimate(), f.covariance());
    let gated_before = f.health().star.gated;
    let rep = f
        .update(&[Measurement::Star(StarMeasurement {
            q_eci_to_body: off.to_array(),
            t_s: e.t_s,
        })])
        .unwrap();
    assert_eq!((rep.used, rep.gated), (0, 1));
    assert_eq!(f.health().star.gated, gated_before + 1);
    assert!(
        f.health().star.last_nis > 1e4,
        "NIS {}",
        f.health().star.last_nis
    );
    assert_eq!(
        before,
        (f.estimate(), f.covariance()),
        "a gated measurement must change nothing"
    );
}

#[test]
fn a_per_measurement_sigma_sets_the_weight() {
    // One magnetometer reading 0.05° off the prediction, with a 1 mrad prior: the
    // correction is the scalar Kalman gain P/(P + σ²) of the residual, so the σ given
    // with the measurement, not the configured one, must set it.
    let run = |sigma: Option<f32>| {
        let mut cfg = FilterConfig::thesis_default();
        cfg.initial_sigma.attitude_rad = 1e-3;
        let mut f = Mekf::new(cfg).unwrap();
        f.init([0.0, 0.0, 0.0, 1.0], [0.0; 3], 0.0).unwrap();
        let a = 0.05f32.to_radians();
        let m = Measurement::Vector(VectorMeasurement {
            slot: 2,
            dir_sensor: [a.sin(), 0.0, a.cos()],
            ref_eci: [0.0, 0.0, 1.0],
            t_s: 0.0,
            sigma_rad: sigma,
        });
        f.update(&[m]).unwrap();
        let q = f.estimate().unwrap().q_eci_to_body;
        2.0 * (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt()
    };
    let p = 1e-3f32 * 1e-3;
    for s in [1e-3f32, 1e-2] {
        let moved = run(Some(s));
        // Scalar Kalman gain on the observed axis: P/(P + σ²) of the 0.5° residual.
        let want = p / (p + s * s) * 0.05f32.to_radians();
        assert!(
            (moved - want).abs() < 0.02 * want,
            "σ {s}: moved {moved}, want {want}"
        );
    }
    let mut f = Mekf::new(FilterConfig::thesis_default()).unwrap();
    f.init([0.0, 0.0, 0.0, 1.0], [0.0; 3], 0.0).unwrap();
    let m = Measurement::Vector(VectorMeasurement {
        slot: 2,
        dir_sensor: [0.0, 0.0, 1.0],
        ref_eci: [0.0, 0.0, 1.0],
        t_s: 0.0,
        sigma_rad: Some(-1.0),
    });
    assert_eq!(f.update(&[m]), Err(FilterError::BadSigma));
}
