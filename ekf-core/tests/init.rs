//! TRIAD and QUEST against known attitudes, and the filter's vector initialisation.

mod common;

use common::{Q64, V3, att_error, dcm, q64, qexp, rot_y, v32};
use ekf_core::init::{WeightedPair, quest, triad};
use ekf_core::math::Vec3;
use ekf_core::{FilterConfig, FilterError, Mekf, VectorMeasurement};
use rand::{Rng, SeedableRng, rngs::StdRng};

fn f32v(v: &V3) -> Vec3 {
    Vec3::new(v.x as f32, v.y as f32, v.z as f32)
}

/// Uniformly distributed random rotation (Shoemake's method).
fn random_q(rng: &mut StdRng) -> Q64 {
    let (u1, u2, u3): (f64, f64, f64) = (rng.r#gen(), rng.r#gen(), rng.r#gen());
    let tau = std::f64::consts::TAU;
    Q64::new(
        (1.0 - u1).sqrt() * (tau * u2).sin(),
        (1.0 - u1).sqrt() * (tau * u2).cos(),
        u1.sqrt() * (tau * u3).sin(),
        u1.sqrt() * (tau * u3).cos(),
    )
}

fn random_unit(rng: &mut StdRng) -> V3 {
    loop {
        let v = V3::new(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        );
        if v.norm() > 0.1 && v.norm() < 1.0 {
            return v.normalize();
        }
    }
}

#[test]
fn triad_and_quest_recover_exact_attitudes() {
    let mut rng = StdRng::seed_from_u64(1);
    // Include attitudes near 180°, where the classic Gibbs-vector QUEST needs rotations.
    let mut qs: Vec<Q64> = (0..500).map(|_| random_q(&mut rng)).collect();
    qs.push(Q64::new(1.0, 0.0, 0.0, 0.0));
    qs.push(Q64::new(0.0, 0.6, 0.8, 1e-4).normalize());
    let (mut max_t, mut max_q) = (0.0f64, 0.0f64);
    for q in qs {
        let a = dcm(&q);
        let r: Vec<V3> = (0..3).map(|_| random_unit(&mut rng)).collect();
        if r[0].cross(&r[1]).norm() < 0.2 {
            continue;
        }
        let b: Vec<V3> = r.iter().map(|r| a * r).collect();
        let qt = triad(&f32v(&b[0]), &f32v(&r[0]), &f32v(&b[1]), &f32v(&r[1])).unwrap();
        max_t = max_t.max(att_error(&q, &q64(qt.to_array())).norm());
        let pairs: Vec<WeightedPair> = (0..3)
            .map(|i| WeightedPair {
                b: f32v(&b[i]),
                r: f32v(&r[i]),
                weight: 1.0 + i as f32,
            })
            .collect();
        let qq = quest(&pairs).unwrap();
        max_q = max_q.max(att_error(&q, &q64(qq.to_array())).norm());
    }
    println!("noiseless: TRIAD max error {max_t:.2e} rad, QUEST max error {max_q:.2e} rad");
    // f32 arithmetic on unit vectors: a few 1e-7 rad; QUEST's eigenvalue from Newton
    // iterations in f32 adds a little.
    assert!(max_t < 1e-6, "TRIAD {max_t}");
    assert!(max_q < 5e-6, "QUEST {max_q}");
}

#[test]
fn quest_weights_the_better_sensor() {
    // Two noisy sun-like vectors (σ = 0.01 rad) and one good one (σ = 1e-4 rad): the
    // QUEST error about the good vector's perpendicular axes follows the good sensor.
    let mut rng = StdRng::seed_from_u64(2);
    let mut sum = 0.0;
    let n = 200;
    for _ in 0..n {
        let q = random_q(&mut rng);
        let a = dcm(&q);
        let sig = [1e-4, 1e-2, 1e-2];
        let r = [V3::x(), V3::y(), V3::z()];
        let pairs: Vec<WeightedPair> = (0..3)
            .map(|i| {
                let noise = V3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                ) * sig[i]
                    * 3f64.sqrt();
                let b = dcm(&qexp(&noise)) * (a * r[i]);
                WeightedPair {
                    b: f32v(&b),
                    r: f32v(&r[i]),
                    weight: (1.0 / (sig[i] * sig[i])) as f32,
                }
            })
            .collect();
        let qq = quest(&pairs).unwrap();
        let e = att_error(&q, &q64(qq.to_array()));
        // Error component perpendicular to the body x axis (fixed by the good sensor).
        let bx = a * V3::x();
        sum += (e - bx * e.dot(&bx)).norm_squared();
    }
    let rms = (sum / n as f64).sqrt();
    println!("QUEST: rms error across the precise vector {rms:.2e} rad");
    // Two axes at ~1e-4 rad each → ~1.4e-4; an unweighted solution would be ~7e-3.
    assert!(rms < 5e-4, "rms {rms}");
}

#[test]
fn parallel_vectors_are_degenerate() {
    let v = Vec3::new(0.0, 0.0, 1.0);
    let w = Vec3::new(1e-4, 0.0, 1.0);
    assert_eq!(triad(&v, &v, &w, &w), Err(FilterError::DegenerateGeometry));
    let pairs = [
        WeightedPair {
            b: v,
            r: v,
            weight: 1.0,
        },
        WeightedPair {
            b: w,
            r: w,
            weight: 1.0,
        },
    ];
    assert_eq!(quest(&pairs), Err(FilterError::DegenerateGeometry));
    assert_eq!(
        triad(&Vec3::zeros(), &v, &w, &w),
        Err(FilterError::ZeroLength)
    );
    assert_eq!(quest(&pairs[..1]), Err(FilterError::TooFewMeasurements));
}

#[test]
fn filter_initialises_from_mounted_sun_sensor_and_magnetometer() {
    let q = Q64::new(0.2, -0.4, 0.1, 0.88).normalize();
    let a = dcm(&q);
    let sun = V3::new(1.0, 0.1, 0.05).normalize();
    let mag = V3::new(0.3, 0.2, 1.0).normalize();
    // Sun sensor 1 is mounted R_y(20°): it reads M₁ A(q) s.
    let sun_s = rot_y(20.0) * (a * sun);
    let mut f = Mekf::new(FilterConfig::thesis_default()).unwrap();
    let ms = [
        VectorMeasurement {
            slot: 0,
            dir_sensor: v32(&sun_s),
            ref_eci: v32(&sun),
            t_us: 5_000_000,
            sigma_rad: None,
        },
        VectorMeasurement {
            slot: 2,
            dir_sensor: v32(&(a * mag)),
            ref_eci: v32(&mag),
            t_us: 5_000_000,
            sigma_rad: None,
        },
    ];
    f.init_from_vectors(&ms, [0.0; 3]).unwrap();
    let e = f.estimate().unwrap();
    assert!(att_error(&q, &q64(e.q_eci_to_body)).norm() < 2e-6);
    assert_eq!(e.t_us, 5_000_000);
    let cfg = FilterConfig::thesis_default();
    assert!((e.sigma[0] - cfg.initial_sigma.attitude_rad).abs() < 1e-6);
    assert!((e.sigma[3] - cfg.initial_sigma.bias_rad_s).abs() < 1e-6);
    // Three vectors go through QUEST.
    let mut f3 = Mekf::new(FilterConfig::thesis_default()).unwrap();
    let sun2 = rot_y(160.0) * (a * sun);
    let ms3 = [
        ms[0],
        ms[1],
        VectorMeasurement {
            slot: 1,
            dir_sensor: v32(&sun2),
            ref_eci: v32(&sun),
            t_us: 5_000_000,
            sigma_rad: None,
        },
    ];
    f3.init_from_vectors(&ms3, [0.0; 3]).unwrap();
    assert!(att_error(&q, &q64(f3.estimate().unwrap().q_eci_to_body)).norm() < 2e-5);
}

/// A unit direction turned by an error isotropic about it, `σ` rad per axis.
fn perturb(rng: &mut StdRng, b: &V3, sigma: f64) -> V3 {
    let n = rand_distr::Normal::new(0.0, sigma).unwrap();
    let e = V3::new(rng.sample(n), rng.sample(n), rng.sample(n));
    // Only the part across b moves it.
    let across = e - b * b.dot(&e);
    dcm(&qexp(&across)).transpose() * b
}

/// Shuster's covariance against the spread of QUEST's own errors over 4 000 noisy
/// snapshots of two or three sensors with very different accuracies: the mean NEES is
/// within ±0.12 of 3 (3.1 standard deviations of the mean of 4 000 χ²(3) draws,
/// √(6/4000) = 0.039; over seeds 1–4 and 7 it fell between 2.94 and 3.08), and each diagonal element of P agrees with the sample
/// variance of that error component to 10 %. The covariance is also checked against an
/// f64 evaluation of the same formula at the true attitude.
#[test]
fn quest_covariance_matches_the_spread_of_its_errors() {
    use ekf_core::init::quest_covariance;
    let mut rng = StdRng::seed_from_u64(7);
    let sigmas = [
        0.1f64.to_radians(),
        2.0f64.to_radians(),
        0.01f64.to_radians(),
    ];
    for sensors in [2usize, 3] {
        let q = random_q(&mut rng);
        let a = dcm(&q);
        let r: Vec<V3> = (0..3).map(|_| random_unit(&mut rng)).collect();
        let b: Vec<V3> = r.iter().map(|r| a * r).collect();
        // The f64 formula at the truth.
        let mut info = common::M3::zeros();
        for i in 0..sensors {
            info += (common::M3::identity() - b[i] * b[i].transpose()) / (sigmas[i] * sigmas[i]);
        }
        let p64 = info.try_inverse().unwrap();
        let runs = 4000;
        let (mut nees, mut var) = (0.0f64, V3::zeros());
        let mut p_mean = common::M3::zeros();
        for _ in 0..runs {
            let pairs: Vec<WeightedPair> = (0..sensors)
                .map(|i| WeightedPair {
                    b: f32v(&perturb(&mut rng, &b[i], sigmas[i])),
                    r: f32v(&r[i]),
                    weight: (1.0 / (sigmas[i] * sigmas[i])) as f32,
                })
                .collect();
            let qe = quest(&pairs).unwrap();
            let p = quest_covariance(&pairs, &qe).unwrap();
            let p = common::M3::from_fn(|i, j| f64::from(p[(i, j)]));
            let e = att_error(&q, &q64(qe.to_array()));
            nees += (e.transpose() * p.try_inverse().unwrap() * e)[0];
            var += e.component_mul(&e);
            p_mean += p;
        }
        nees /= f64::from(runs);
        var /= f64::from(runs);
        p_mean /= f64::from(runs);
        println!("{sensors} sensors: mean NEES {nees:.3}");
        assert!((nees - 3.0).abs() < 0.12, "NEES {nees}");
        for i in 0..3 {
            let ratio = var[i] / p_mean[(i, i)];
            println!("  axis {i}: sample variance / P = {ratio:.3}");
            assert!((0.9..1.1).contains(&ratio), "axis {i}: {ratio}");
            let rel = (p_mean[(i, i)] - p64[(i, i)]).abs() / p64[(i, i)];
            assert!(rel < 0.02, "axis {i}: f32 P against f64 {rel}");
        }
    }
}

#[test]
fn quest_covariance_refuses_an_unobserved_rotation() {
    use ekf_core::init::quest_covariance;
    let v = Vec3::new(0.0, 0.0, 1.0);
    let one = [WeightedPair {
        b: v,
        r: v,
        weight: 1e4,
    }];
    let q = ekf_core::quat::Quat::from_array([0.0, 0.0, 0.0, 1.0]);
    assert_eq!(
        quest_covariance(&one, &q),
        Err(FilterError::DegenerateGeometry)
    );
    let two = [
        one[0],
        WeightedPair {
            b: v,
            r: v,
            weight: 1.0,
        },
    ];
    assert_eq!(
        quest_covariance(&two, &q),
        Err(FilterError::DegenerateGeometry)
    );
}
