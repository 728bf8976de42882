//! The gyro-less mode's estimators against closed forms: B-dot and the rate across the
//! field of a spacecraft turning at a known rate in a fixed field, the QUEST solution
//! of exact directions, and the false-Sun checks on readings a lit Earth would give.

use ekf_core::config::{Arw, DatasheetFigures, Rrw, VectorNoise, VectorSensorFigures};
use ekf_core::math::Vec3;
use ekf_core::quat::Quat;
use ekf_core::{FilterConfig, VectorMeasurement};
use flight::gyroless::{FalseSun, GyroLess, used};

const IDENTITY: [[f32; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// Two sun sensors (0.1°) and a magnetometer slot, all mounted along the body axes.
fn config() -> FilterConfig {
    let sensor = |deg| {
        Some(VectorSensorFigures {
            dcm_body_to_sensor: IDENTITY,
            noise: VectorNoise::DegRms(deg),
            correlated: None,
        })
    };
    FilterConfig::from_datasheet(&DatasheetFigures {
        gyro_arw: Arw::DegPerSqrtSecond(0.05),
        gyro_rrw: Rrw::DegPerSecondPerSqrtSecond(1e-4),
        gyro_initial_bias_deg_s: 0.1,
        gyro_range_deg_s: 150.0,
        gyro_rate_hz: 20.0,
        star_arcsec_3sigma: [70.0; 3],
        star_dcm_body_to_tracker: IDENTITY,
        vector_sensors: [sensor(0.1), sensor(0.1), sensor(0.5), None],
        initial_attitude_deg: 5.0,
    })
}

fn meas(slot: u8, q: &Quat, r: [f32; 3], t_us: u64, sigma: Option<f32>) -> VectorMeasurement {
    let b = q.attitude_matrix() * Vec3::new(r[0], r[1], r[2]);
    VectorMeasurement {
        slot,
        dir_sensor: b.into(),
        ref_eci: r,
        t_us,
        sigma_rad: sigma,
    }
}

/// A deterministic noise sequence, roughly N(0, 1) (sum of 12 uniforms − 6).
struct Noise(u64);
impl Noise {
    fn next(&mut self) -> f32 {
        let mut s = 0.0;
        for _ in 0..12 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            s += (self.0 >> 40) as f32 / (1u64 << 24) as f32;
        }
        s - 6.0
    }
}

#[test]
fn bdot_and_the_rate_across_the_field_of_a_turning_spacecraft() {
    // Body turning at ω in a field fixed in ECI: b(t) = A(t) B, ḃ = −ω × b.
    let w = Vec3::new(0.02, -0.01, 0.05);
    let field = Vec3::new(2.0e-5, -1.0e-5, 3.0e-5);
    let sigma_t = 125e-9;
    let mut g = GyroLess::new();
    let mut noise = Noise(3);
    let (mut worst_k, mut worst_w) = (0.0f32, 0.0f32);
    for k in 0..200u64 {
        let t = k as f32 * 0.05;
        let a = Quat::from_rotation_vector(&(w * t)).attitude_matrix();
        let b = a * field;
        let n = Vec3::new(noise.next(), noise.next(), noise.next()) * sigma_t;
        g.push_field(k * 50_000, (b + n).into(), sigma_t, Some(field.into()));
        let r = g.report(k * 50_000);
        if k < 9 {
            assert!(r.bdot_t_s.is_none(), "too few readings at {k}");
            continue;
        }
        if k < 40 {
            continue;
        }
        // The fit's line is taken at its own mean time, 1 s back over 2 s: the slope
        // of a turning vector differs from the newest sample's by (ω dt)² terms.
        let truth_mid = {
            let am = Quat::from_rotation_vector(&(w * (t - 0.975))).attitude_matrix();
            -w.cross(&(am * field))
        };
        let bd = Vec3::from(r.bdot_t_s.expect("bdot"));
        // 1σ of a least-squares slope over 40 readings 50 ms apart: σ/√Σ(t−t̄)².
        let sigma_slope = sigma_t / (40.0f32 * (40.0 * 40.0 - 1.0) / 12.0 * 0.05 * 0.05).sqrt();
        let k_sig = (bd - truth_mid).abs().max() / sigma_slope;
        worst_k = worst_k.max(k_sig);
        // The rate across the field (no attitude given: the field is fixed in ECI, so
        // the A ṙ term is zero anyway).
        let (wr, sw, across) = r.rate.expect("rate");
        assert!(across);
        let b_now = a * field;
        let w_perp = w - b_now * (b_now.dot(&w) / b_now.norm_squared());
        let e = (Vec3::from(wr) - w_perp).norm() / w.norm();
        worst_w = worst_w.max(e);
        assert!(sw[0] > 0.0);
    }
    println!(
        "B-dot: worst error {worst_k:.2} σ of the fit; rate across the field: worst {worst_w:.3} of |ω|"
    );
    assert!(worst_k < 4.5, "B-dot {worst_k} σ");
    // The fit lags the newest sample by 1 s, when the field has turned 3°.
    assert!(worst_w < 0.1, "rate across the field {worst_w}");
}

#[test]
fn exact_sun_and_field_give_the_attitude_and_a_covariance_that_fits_the_sensors() {
    let cfg = config();
    let q = Quat::from_array([0.1, -0.2, 0.3, 0.927_361_85])
        .normalized()
        .unwrap();
    let sun = [0.6f32, 0.8, 0.0];
    let field = [0.0f32, 0.6, 0.8];
    let mut g = GyroLess::new();
    let s = meas(0, &q, sun, 0, None);
    let m = meas(2, &q, field, 0, None);
    let sol = g.update(0, &cfg, &[s], Some(&m), None).expect("solution");
    assert!(sol.q.error_from(&q).norm() < 1e-5);
    assert_eq!(sol.sensors, used::SUN1 | used::MAG);
    // The rotation about the Sun line is fixed by the field alone (0.5°), the rest by
    // the Sun mostly (0.1°): P's largest eigenvalue is about (0.5° / sin θ)², θ the
    // Sun-field angle.
    let sin_t = Vec3::from(sun).cross(&Vec3::from(field)).norm();
    let big = sol.p.symmetric_eigenvalues().max().sqrt().to_degrees();
    assert!(
        (big - 0.5 / sin_t).abs() < 0.02 * big,
        "{big}° against {}",
        0.5 / sin_t
    );
    // One direction alone fixes nothing.
    let mut g = GyroLess::new();
    assert!(g.update(0, &cfg, &[], Some(&m), None).is_none());
    assert!(g.report(0).attitude.is_none());
}

#[test]
fn false_suns_are_refused_without_an_attitude() {
    let cfg = config();
    let q = Quat::from_array([0.1, -0.2, 0.3, 0.927_361_85])
        .normalized()
        .unwrap();
    let sun = [0.6f32, 0.8, 0.0];
    let field = [0.0f32, 0.6, 0.8];
    let m = meas(2, &q, field, 0, None);
    let mut g = GyroLess::new();
    // The lit Earth 106° from the Sun: its angle to the field is wrong.
    let earth = VectorMeasurement {
        ref_eci: sun,
        ..meas(0, &q, [-0.5, 0.1, -0.86], 0, None)
    };
    assert!(g.update(0, &cfg, &[earth], Some(&m), None).is_none());
    assert_eq!(
        g.false_sun(),
        FalseSun {
            field_angle: 1,
            ..FalseSun::default()
        }
    );
    // A false Sun with the true Sun-field angle (the Sun turned 40° about the field):
    // only the other sensor can show it wrong. The one nearer the field's angle is
    // kept; here both agree with the field, so the pair is refused by which fits the
    // field better, and the solution uses one of them.
    let turned = Quat::from_rotation_vector(&(Vec3::from(field) * 40f32.to_radians()));
    let fake_ref = turned.attitude_matrix().transpose() * Vec3::from(sun);
    let fake = VectorMeasurement {
        ref_eci: sun,
        ..meas(1, &q, fake_ref.into(), 0, None)
    };
    let good = meas(0, &q, sun, 0, None);
    let sol = g.update(0, &cfg, &[good, fake], Some(&m), None);
    assert_eq!(g.false_sun().pair, 1);
    assert!(sol.is_some());
    // With a star solution on the same tick, a false Sun that passes the attitude-free
    // checks is refused on its residual against it, and the solution is the tracker's.
    let star = ekf_core::StarMeasurement {
        q_eci_to_tracker: q.to_array(),
        t_us: 0,
    };
    let mut g = GyroLess::new();
    let sol = g
        .update(0, &cfg, &[fake], Some(&m), Some(&star))
        .expect("solution");
    assert_eq!(g.false_sun().residual, 1);
    assert_eq!(sol.sensors, used::STAR);
    assert!(sol.q.error_from(&q).norm() < 1e-4);
}
