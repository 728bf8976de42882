//! The default filter configuration carries the thesis figures of docs/simulator-defaults.md, checked
//! against conversions written out again here.

use ekf_core::FilterConfig;

const PI: f64 = std::f64::consts::PI;

fn close(a: f32, b: f64, rel: f64) -> bool {
    ((a as f64) - b).abs() <= rel * b.abs()
}

#[test]
fn thesis_default_figures() {
    let c = FilterConfig::thesis_default();
    // ARW N = 0.028 °/√s → rad/√s.
    assert!(close(c.gyro.arw_rad_sqrt_s, 0.028 * PI / 180.0, 1e-6));
    // RRW K = 0.00018 °/√s³ taken as σu itself (not K/√3).
    assert!(close(c.gyro.rrw_rad_s_sqrt_s, 0.00018 * PI / 180.0, 1e-6));
    // 70″ 3σ → 1.131e-4 rad (docs/simulator-defaults.md).
    for s in c.star.sigma_rad {
        assert!(close(s, 1.131e-4, 1e-3));
    }
    // Sun sensors 0.1° rms, mounted R_y(20°) and R_y(160°).
    let s1 = c.vector_sensors[0].unwrap();
    let s2 = c.vector_sensors[1].unwrap();
    assert!(close(s1.sigma_rad, 0.1 * PI / 180.0, 1e-6));
    let a = 20f64.to_radians();
    let want = [
        [a.cos(), 0.0, -a.sin()],
        [0.0, 1.0, 0.0],
        [a.sin(), 0.0, a.cos()],
    ];
    for i in 0..3 {
        for j in 0..3 {
            assert!((s1.dcm_body_to_sensor[i][j] as f64 - want[i][j]).abs() < 1e-6);
        }
    }
    let b = 160f64.to_radians();
    assert!((s2.dcm_body_to_sensor[0][2] as f64 + b.sin()).abs() < 1e-6);
    assert!((s2.dcm_body_to_sensor[2][2] as f64 - b.cos()).abs() < 1e-6);
    // Initial bias error 3 °/s (ADIS16405 datasheet).
    assert!(close(c.initial_sigma.bias_rad_s, 3.0 * PI / 180.0, 1e-6));
}

#[test]
fn datasheet_unit_variants_agree() {
    use ekf_core::{Arw, GyroNoise, Rrw};
    // 0.028 °/√s × √3600 s/hr = 1.68 °/√hr; 0.00018 °/s/√s × 3600 × 60 = 38.88 °/hr/√hr.
    let a = GyroNoise::from_datasheet(
        Arw::DegPerSqrtSecond(0.028),
        Rrw::DegPerSecondPerSqrtSecond(0.00018),
    );
    let b = GyroNoise::from_datasheet(Arw::DegPerSqrtHour(1.68), Rrw::DegPerHourPerSqrtHour(38.88));
    assert!(close(b.arw_rad_sqrt_s, a.arw_rad_sqrt_s as f64, 1e-6));
    assert!(close(b.rrw_rad_s_sqrt_s, a.rrw_rad_s_sqrt_s as f64, 1e-6));
    // Magnetometer: 1.25e-7 T on 30 µT is 4.17e-3 rad.
    let c = FilterConfig::thesis_default();
    assert!(close(
        c.vector_sensors[2].unwrap().sigma_rad,
        1.25e-7 / 30e-6,
        1e-6
    ));
    assert!(close(c.max_rate_rad_s, 300.0 * PI / 180.0, 1e-6));
}
