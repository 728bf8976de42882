//! Propagation against closed-form and numerical references.

mod common;

use common::{M3, Q64, V3, att_error, q32, q64, qexp, qmul, skew, v32};
use ekf_core::baseline::body_frame as propagate;
use ekf_core::math::Vec3;
use ekf_core::{FilterConfig, Mekf};
use nalgebra::Matrix6;

/// Matrix exponential by scaling and squaring with a 20-term Taylor series, f64.
fn expm6(a: &Matrix6<f64>) -> Matrix6<f64> {
    let norm = a.abs().max();
    let mut s = 0;
    while norm / f64::from(1u32 << s) > 0.1 {
        s += 1;
    }
    let b = a / f64::from(1u32 << s);
    let mut term = Matrix6::identity();
    let mut sum = Matrix6::identity();
    for k in 1..20 {
        term = term * b / k as f64;
        sum += term;
    }
    for _ in 0..s {
        sum = sum * sum;
    }
    sum
}

/// Continuous error-state dynamics `F = [[−[ω×], −I], [0, 0]]`.
fn f_matrix(w: &V3) -> Matrix6<f64> {
    let mut f = Matrix6::zeros();
    f.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(w)));
    f.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-M3::identity()));
    f
}

#[test]
fn transition_matches_matrix_exponential() {
    let rates = [
        V3::new(0.0, 0.0, 0.0),
        V3::new(1e-4, -1.1e-3, 3e-5),
        V3::new(0.05, -0.02, 0.03),
        V3::new(1.0, 2.0, -0.5),
        V3::new(-4.0, 3.0, 2.0),
    ];
    for w in rates {
        for dt in [0.01f64, 0.05, 0.2] {
            let exact = expm6(&(f_matrix(&w) * dt));
            let (p11, p12) =
                propagate::transition(&Vec3::new(w.x as f32, w.y as f32, w.z as f32), dt as f32);
            for i in 0..3 {
                for j in 0..3 {
                    // f32 rounding of entries of size ≤ 1 (Φ₁₁) and ≤ dt (Φ₁₂).
                    let e11 = (p11[(i, j)] as f64 - exact[(i, j)]).abs();
                    let e12 = (p12[(i, j)] as f64 - exact[(i, j + 3)]).abs();
                    assert!(e11 < 1e-6, "Φ11[{i}{j}] off by {e11} at w={w:?} dt={dt}");
                    assert!(
                        e12 < 1e-6 * dt.max(1e-2) * 10.0,
                        "Φ12[{i}{j}] off by {e12} at w={w:?} dt={dt}"
                    );
                }
            }
            // The lower blocks are exactly [0 I].
            for i in 0..3 {
                for j in 0..3 {
                    let want = if i == j { 1.0 } else { 0.0 };
                    assert!((exact[(i + 3, j)]).abs() < 1e-15);
                    assert!((exact[(i + 3, j + 3)] - want).abs() < 1e-15);
                }
            }
        }
    }
}

#[test]
fn phi_coefficients_are_smooth_across_the_series_switch() {
    for theta in [0.0f64, 1e-8, 1e-4, 0.1, 0.4999, 0.5, 0.5001, 1.0, 2.5] {
        let (s, c, d) = propagate::phi_coefficients(theta as f32);
        let (es, ec, ed) = if theta == 0.0 {
            (1.0, 0.5, 1.0 / 6.0)
        } else if theta < 1e-3 {
            (
                1.0 - theta * theta / 6.0,
                0.5 - theta * theta / 24.0,
                1.0 / 6.0 - theta * theta / 120.0,
            )
        } else {
            (
                theta.sin() / theta,
                (1.0 - theta.cos()) / theta.powi(2),
                (theta - theta.sin()) / theta.powi(3),
            )
        };
        // Relative f32 rounding, a few ulps.
        assert!(((s as f64) - es).abs() < 5e-7, "s({theta})");
        assert!(((c as f64) - ec).abs() < 5e-7 * 0.5, "c({theta})");
        assert!(((d as f64) - ed).abs() < 2e-6 / 6.0, "d({theta})");
    }
}

/// `∫₀^Δt Φ(s) G Qc Gᵀ Φ(s)ᵀ ds` by Simpson's rule on 200 intervals, f64.
fn q_numeric(w: &V3, dt: f64, sv: f64, su: f64) -> Matrix6<f64> {
    let mut gqg = Matrix6::zeros();
    for i in 0..3 {
        gqg[(i, i)] = sv * sv;
        gqg[(i + 3, i + 3)] = su * su;
    }
    let n = 200;
    let h = dt / n as f64;
    let mut sum = Matrix6::zeros();
    for k in 0..=n {
        let phi = expm6(&(f_matrix(w) * (k as f64 * h)));
        let wgt = if k == 0 || k == n {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        };
        sum += phi * gqg * phi.transpose() * wgt;
    }
    sum * (h / 3.0)
}

#[test]
fn process_noise_matches_numerical_integral() {
    let sv = 0.028f64.to_radians();
    let su = 0.00018f64.to_radians() * 100.0; // large σu so its terms are visible
    for (w, tol) in [
        // ω = 0: the closed form is exact; f32 rounding only.
        (V3::zeros(), 1e-6),
        // Orbit rate: the closed form drops terms of relative size ~|ω|Δt ≈ 5e-5.
        (V3::new(0.0, -1.1e-3, 0.0), 1e-4),
    ] {
        for dt in [0.05f64, 1.0] {
            let num = q_numeric(&w, dt, sv, su);
            let (q11, q12, q22) = propagate::process_noise(sv as f32, su as f32, dt as f32);
            let scale = num.abs().max();
            let mut closed = Matrix6::zeros();
            for i in 0..3 {
                closed[(i, i)] = q11 as f64;
                closed[(i, i + 3)] = q12 as f64;
                closed[(i + 3, i)] = q12 as f64;
                closed[(i + 3, i + 3)] = q22 as f64;
            }
            let err = (closed - num).abs().max() / scale;
            assert!(err < tol, "Q relative error {err} at w={w:?} dt={dt}");
        }
    }
}

#[test]
fn covariance_block_product_matches_full_product() {
    let w = V3::new(0.3, -0.2, 0.1);
    let dt = 0.05;
    let phi = expm6(&(f_matrix(&w) * dt));
    // An arbitrary SPD P.
    let l = Matrix6::<f64>::from_fn(|i, j| {
        if j <= i {
            0.1 + ((i * 7 + j * 3) % 5) as f64 * 0.01
        } else {
            0.0
        }
    });
    let p = l * l.transpose() * 1e-4;
    let p32 = p.map(|x| x as f32);
    let (p11, p12) = propagate::transition(&Vec3::new(0.3, -0.2, 0.1), dt as f32);
    let got = propagate::covariance(&p32, &p11, &p12, (0.0, 0.0, 0.0));
    let want = phi * p * phi.transpose();
    let err = (got.map(f64::from) - want).abs().max() / want.abs().max();
    assert!(err < 1e-6, "block propagation relative error {err}");
}

#[test]
fn constant_rotation_matches_analytic_quaternion_over_an_orbit() {
    let mut f = Mekf::new(FilterConfig::thesis_default()).unwrap();
    let q0 = Q64::new(0.1, -0.3, 0.2, 0.9).normalize();
    f.init(q32(&q0), [0.0; 3], 0).unwrap();
    let w = V3::new(2e-3, -1.1e-3, 5e-4);
    let dt = 0.05;
    let steps = 113_540; // one 5677 s orbit at 20 Hz
    let mut max_err = 0.0f64;
    for k in 1..=steps {
        f.propagate(v32(&w), common::us(k as f64 * dt)).unwrap();
        if k % 1000 == 0 || k == steps {
            let t = k as f64 * dt;
            let exact = qmul(&qexp(&(w * t)), &q0);
            let e = att_error(&exact, &q64(f.estimate().unwrap().q_eci_to_body)).norm();
            max_err = max_err.max(e);
        }
    }
    println!(
        "constant-rotation propagation error over one orbit: max {:.3e} rad",
        max_err
    );
    // Total rotation ~13 rad in 113 540 f32 steps; each step rounds at ~6e-8, and the
    // rounding errors add like a random walk (√113540 · 6e-8 ≈ 2e-5) with some bias.
    assert!(max_err < 2e-4, "drift {max_err} rad");
}

#[test]
fn chi2_gate_thresholds_match_published_quantiles() {
    // Abramowitz & Stegun Table 26.8 / any χ² table: 3 dof 95 %, 99 %, 99.9 %; 2 dof
    // 95 %, 99.9 % (−2 ln(1 − p) exactly).
    for (dof, p, want) in [
        (3u8, 0.95, 7.8147),
        (3, 0.99, 11.3449),
        (3, 0.999, 16.2662),
        (2, 0.95, 5.9915),
        (2, 0.999, 13.8155),
    ] {
        let got = ekf_core::chi2_quantile(dof, p);
        assert!((got - want).abs() < 2e-4, "χ²({dof}) {p}: {got} vs {want}");
    }
    let f = Mekf::new(FilterConfig::thesis_default()).unwrap();
    let (g3, g2) = f.gates();
    assert!((g3 - 16.2662).abs() < 1e-3 && (g2 - 13.8155).abs() < 1e-3);
}

#[test]
fn configuration_limits_are_checked() {
    use ekf_core::ConfigError;
    let ok = FilterConfig::thesis_default();
    let with = |f: &dyn Fn(&mut FilterConfig)| {
        let mut c = ok;
        f(&mut c);
        Mekf::new(c).err()
    };
    assert_eq!(with(&|c| c.max_dt_s = 61.0), Some(ConfigError::Limits));
    assert_eq!(
        with(&|c| c.max_latency_s = 100.0),
        Some(ConfigError::Limits)
    );
    assert_eq!(with(&|c| c.gate_probability = 0.0), Some(ConfigError::Gate));
    assert_eq!(with(&|c| c.gate_probability = 1.5), Some(ConfigError::Gate));
    assert_eq!(
        with(&|c| c.divergence_gated_in_row = 0),
        Some(ConfigError::Gate)
    );
    assert_eq!(
        with(&|c| c.star.sigma_rad[2] = 0.0),
        Some(ConfigError::StarSigma)
    );
    assert_eq!(
        with(&|c| c.star.dcm_body_to_tracker[0][0] = -1.0),
        Some(ConfigError::StarMounting)
    );
    assert_eq!(with(&|c| c.p_ceiling[0] = 1e-20), Some(ConfigError::Floor));
    let corr = |sigma_rad, tau_s| Some(ekf_core::CorrelatedError { sigma_rad, tau_s });
    let set = |c: &mut FilterConfig, slot: usize, e| {
        if let Some(v) = c.vector_sensors[slot].as_mut() {
            v.correlated = e;
        }
    };
    assert_eq!(with(&|c| set(c, 0, corr(1e-3, 300.0))), None);
    assert_eq!(
        with(&|c| set(c, 1, corr(0.0, 300.0))),
        Some(ConfigError::Correlated { slot: 1 })
    );
    assert_eq!(
        with(&|c| set(c, 2, corr(1e-3, f32::NAN))),
        Some(ConfigError::Correlated { slot: 2 })
    );
    assert_eq!(
        with(&|c| (0..3).for_each(|s| set(c, s, corr(1e-3, 300.0)))),
        Some(ConfigError::TooManyCorrelated)
    );
    // Gating off: probability 1 is infinite thresholds.
    assert_eq!(with(&|c| c.gate_probability = 1.0), None);
}

#[test]
fn the_filter_square_root_is_within_one_ulp() {
    // On the host (as on FPU targets) `math::sqrt` is the bit-estimate + Newton routine;
    // compare it with the correctly rounded `f32::sqrt` over every exponent and a spread
    // of mantissas, and at the edges of its range.
    let mut worst = 0i64;
    let mut check = |x: f32| {
        let got = ekf_core::math::sqrt(x);
        let want = x.sqrt();
        let ulps = (got.to_bits() as i64 - want.to_bits() as i64).abs();
        worst = worst.max(ulps);
        assert!(ulps <= 1, "sqrt({x:e}) = {got:e}, want {want:e}");
    };
    for e in 1u32..255 {
        for m in (0u32..(1 << 23)).step_by(4099) {
            check(f32::from_bits((e << 23) | m));
        }
    }
    for x in [
        f32::MIN_POSITIVE,
        1e-38,
        1.0,
        2.0,
        4.0,
        0.25,
        1e38,
        f32::MAX,
    ] {
        check(x);
    }
    assert_eq!(ekf_core::math::sqrt(0.0), 0.0);
    println!("math::sqrt: worst {worst} ulp");
}

#[test]
fn the_reciprocal_root_and_the_normalisations_are_within_two_ulp() {
    // `rsqrt_normal` over its whole range (1e-36, 1e36), every exponent and a spread of
    // mantissas, against the f64 value rounded to f32.
    let mut worst = 0i64;
    for e in 1u32..255 {
        for m in (0u32..(1 << 23)).step_by(4099) {
            let x = f32::from_bits((e << 23) | m);
            if !(x > 1e-36 && x < 1e36) {
                continue;
            }
            let got = ekf_core::math::rsqrt_normal(x);
            let want = (1.0 / f64::from(x).sqrt()) as f32;
            let ulps = (got.to_bits() as i64 - want.to_bits() as i64).abs();
            worst = worst.max(ulps);
            assert!(ulps <= 2, "rsqrt({x:e}) = {got:e}, want {want:e}");
        }
    }
    println!("math::rsqrt_normal: worst {worst} ulp");
    // normalize3 and Quat::normalized on both of their paths: each component within
    // 3 ulp of the f64 unit vector, and the refusals.
    let unit = |v: [f64; 4]| {
        let n = v.iter().map(|c| c * c).sum::<f64>().sqrt();
        v.map(|c| (c / n) as f32)
    };
    let close = |got: f32, want: f32| {
        (got.to_bits() as i64 - want.to_bits() as i64).abs() <= 3 || (got - want).abs() < 1e-37
    };
    for v in [
        [3.0f32, -4.0, 12.0],
        [1e-17, 2e-17, -2e-17],
        [1e-20, 3e-20, 0.0],
        [5e17, -1e18, 2e17],
        [1e30, 1e30, -1e30],
        [f32::MAX, f32::MAX, 0.0],
        [1e-40, 0.0, 0.0],
        [0.1, 0.2, 0.3],
    ] {
        let want = unit([v[0] as f64, v[1] as f64, v[2] as f64, 0.0]);
        let got = ekf_core::math::normalize3(&ekf_core::math::Vec3::from(v)).unwrap();
        for k in 0..3 {
            assert!(close(got[k], want[k]), "{v:?}: {got:?} against {want:?}");
        }
        let q = ekf_core::Quat::from_array([v[0], v[1], v[2], v[0]])
            .normalized()
            .unwrap();
        let want = unit([v[0] as f64, v[1] as f64, v[2] as f64, v[0] as f64]);
        for (k, got) in [q.v.x, q.v.y, q.v.z, q.w].into_iter().enumerate() {
            assert!(close(got, want[k]), "{v:?}: {q:?} against {want:?}");
        }
    }
    for v in [
        [0.0f32, 0.0, 0.0],
        [f32::NAN, 1.0, 0.0],
        [f32::INFINITY, 0.0, 0.0],
        [1e30, f32::NEG_INFINITY, 0.0],
    ] {
        assert_eq!(
            ekf_core::math::normalize3(&ekf_core::math::Vec3::from(v)),
            None
        );
        assert_eq!(
            ekf_core::Quat::from_array([v[0], v[1], v[2], 0.0]).normalized(),
            None
        );
    }
}
