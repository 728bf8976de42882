//! The on-board reference models against published values: the Sun (Meeus, *Astronomical
//! Algorithms*, Example 25.a; the 2026 March equinox), sidereal time (Meeus Examples
//! 12.a and 12.b), WMM2025 (NOAA's test values), and the orbit propagator against the
//! closed-form J2 nodal regression.

use flight::refs::earth::{ecef_to_eci_state, eci_to_ecef_pos, geodetic, gmst};
use flight::refs::field::{Dipole, FieldError, FieldModel, field_eci};
use flight::refs::orbit::{MU, RE, State, propagate};
use flight::refs::sun::{in_shadow, sun_eci, sun_of_date};
use flight::refs::time::{LEAP_S_2017, gps_s_from_utc, utc_days_since_j2000};
use flight::refs::{dot, norm};

/// Julian day of a Gregorian calendar date at 0h (Meeus eq. 7.1), written here on its own.
fn jd(y: i32, m: i32, d: f64) -> f64 {
    let (y, m) = if m <= 2 { (y - 1, m + 12) } else { (y, m) };
    let a = (f64::from(y) / 100.0).floor();
    let b = 2.0 - a + (a / 4.0).floor();
    (365.25 * (f64::from(y) + 4716.0)).floor() + (30.6001 * f64::from(m + 1)).floor() + d + b
        - 1524.5
}

fn ra_dec_deg(s: &[f64; 3]) -> (f64, f64) {
    let ra = s[1].atan2(s[0]).to_degrees();
    let ra = if ra < 0.0 { ra + 360.0 } else { ra };
    (ra, s[2].asin().to_degrees())
}

#[test]
fn sun_matches_meeus_example_25a() {
    // 1992 October 13.0 TD: apparent α = 13h13m31.4s = 198.38083°, δ = −7°47′06″ =
    // −7.78507°. The Almanac's low-precision formulas are good to 0.01°.
    let n = jd(1992, 10, 13.0) - 2_451_545.0;
    let (s, r) = sun_of_date(n);
    let (ra, dec) = ra_dec_deg(&s);
    assert!((ra - 198.38083).abs() < 0.01, "RA {ra}");
    assert!((dec + 7.78507).abs() < 0.01, "Dec {dec}");
    // Meeus: R = 0.99766 AU.
    assert!((r - 0.99766).abs() < 1e-4, "R {r}");
    assert!((norm(&s) - 1.0).abs() < 1e-12);
}

#[test]
fn the_sun_crosses_the_equator_at_the_2026_march_equinox() {
    // 2026 March 20, 14:46 UTC (USNO). Of date the Sun is at α = δ = 0; referred to J2000
    // the 26.2 years of general precession move it back by m Δt in α and n Δt in δ
    // (m = 46.124″/yr, n = 20.043″/yr at J2000: −0.3359°, −0.1460°).
    let t = gps_s_from_utc((2026, 3, 20), (14, 46, 0.0), LEAP_S_2017);
    let n = utc_days_since_j2000(t, LEAP_S_2017);
    let (s, _) = sun_of_date(n);
    let (ra, dec) = ra_dec_deg(&s);
    let ra = if ra > 180.0 { ra - 360.0 } else { ra };
    assert!(
        dec.abs() < 0.01 && ra.abs() < 0.03,
        "of date: α {ra}, δ {dec}"
    );
    let (e, _) = sun_eci(n);
    let (ra2, dec2) = ra_dec_deg(&e);
    let ra2 = if ra2 > 180.0 { ra2 - 360.0 } else { ra2 };
    let dt_yr = n / 365.25;
    let (want_ra, want_dec) = (-46.124 * dt_yr / 3600.0, -20.043 * dt_yr / 3600.0);
    assert!(
        (ra2 - want_ra).abs() < 0.01 && (dec2 - want_dec).abs() < 0.01,
        "J2000: α {ra2} (want {want_ra}), δ {dec2} (want {want_dec})"
    );
}

#[test]
fn time_conversion_matches_julian_days() {
    let t = gps_s_from_utc((2026, 3, 20), (14, 46, 0.0), 18.0);
    let want = jd(2026, 3, 20.0 + (14.0 * 60.0 + 46.0) / 1440.0) - 2_451_545.0;
    assert!((utc_days_since_j2000(t, 18.0) - want).abs() < 1e-9);
    // GPS time of 2000-01-01T12:00:00 UTC is 630 763 213 s (13 leap seconds then).
    assert_eq!(
        gps_s_from_utc((2000, 1, 1), (12, 0, 0.0), 13.0),
        630_763_213.0
    );
}

#[test]
fn sidereal_time_matches_meeus_examples_12a_and_12b() {
    // 12.a: 1987 April 10, 0h UT: 13h10m46.3668s. 12.b: 19h21m00s UT: 8h34m57.0896s.
    let a = gmst(jd(1987, 4, 10.0) - 2_451_545.0).to_degrees();
    let want_a = (13.0 + 10.0 / 60.0 + 46.3668 / 3600.0) * 15.0;
    assert!((a - want_a).abs() < 2e-6, "{a} vs {want_a}");
    let b = gmst(jd(1987, 4, 10.0 + (19.0 + 21.0 / 60.0) / 24.0) - 2_451_545.0).to_degrees();
    let want_b = (8.0 + 34.0 / 60.0 + 57.0896 / 3600.0) * 15.0;
    assert!((b - want_b).abs() < 2e-5, "{b} vs {want_b}");
}

#[test]
fn wmm_matches_noaa_test_values() {
    // WMM2025 report test values: height km, lat, lon, X, Y, Z nT, at 2025.0.
    let rows: [(f64, f64, f64, f64, f64, f64); 6] = [
        (0.0, 80.0, 0.0, 6521.6, 145.9, 54791.5),
        (0.0, 0.0, 120.0, 39677.8, -109.6, -10580.2),
        (0.0, -80.0, 240.0, 6117.5, 15751.9, -52022.5),
        (100.0, 80.0, 0.0, 6216.0, 92.4, 52598.8),
        (100.0, 0.0, 120.0, 37688.6, -96.2, -10152.1),
        (100.0, -80.0, 240.0, 5907.6, 14780.3, -49540.7),
    ];
    for (h, lat, lon, x, y, z) in rows {
        let lon = if lon > 180.0 { lon - 360.0 } else { lon };
        let b = flight::refs::field::wmm_ned(lat.to_radians(), lon.to_radians(), h * 1e3, 2025.0)
            .unwrap();
        for (got, want) in [(b[0] * 1e9, x), (b[1] * 1e9, y), (b[2] * 1e9, z)] {
            // Published to 0.1 nT; the crate computes in f32 (~0.01 nT at 55 µT).
            assert!((got - want).abs() < 0.5, "{lat} {lon} {h}: {got} vs {want}");
        }
    }
    assert_eq!(
        flight::refs::field::wmm_ned(0.0, 0.0, 0.0, 2031.0),
        Err(FieldError::OutOfRange)
    );
}

#[test]
fn dipole_has_its_closed_form_strength() {
    // Magnetic equator B₀(R/r)³, magnetic pole twice that; the thesis's 29.4 µT dipole
    // gives 20–50 µT at 500 km (docs/simulator-defaults.md).
    let d = Dipole::new(29.4e-6, 11.7, -72.7);
    let r = RE + 500e3;
    let k = 29.4e-6 * (RE / r).powi(3);
    let pole = [-d.m_ecef[0] * r, -d.m_ecef[1] * r, -d.m_ecef[2] * r];
    let bp = norm(&d.field_ecef(&pole).unwrap());
    assert!((bp - 2.0 * k).abs() < 1e-12, "{bp}");
    // A point 90° from the axis.
    let m = d.m_ecef;
    let perp = [m[1], -m[0], 0.0];
    let s = r / norm(&perp);
    let be = norm(&d.field_ecef(&[perp[0] * s, perp[1] * s, 0.0]).unwrap());
    assert!((be - k).abs() < 1e-12, "{be}");
    assert!(k > 20e-6 && 2.0 * k < 50e-6);
    assert_eq!(d.field_ecef(&[0.0; 3]), Err(FieldError::BadPosition));
    assert_eq!(
        field_eci(&FieldModel::Dipole(d), &[f64::NAN, 0.0, 0.0], 0.0),
        Err(FieldError::BadPosition)
    );
}

#[test]
fn the_eci_field_goes_through_the_earth_rotation_correctly() {
    // A dipole evaluated through ECI → ECEF → field → ECI equals the same dipole written
    // directly in ECI with its axis rotated by the transpose of eci_to_ecef.
    let n = 9575.6;
    let dip = Dipole::new(29.4e-6, 11.7, -72.7);
    let m_eci = flight::refs::mul_t(&flight::refs::earth::eci_to_ecef(n), &dip.m_ecef);
    for k in 0..8 {
        let a = (k as f64 * 45.0 + 10.0).to_radians();
        let r = [(RE + 500e3) * a.cos(), 2e6, (RE + 500e3) * a.sin()];
        let got = field_eci(&FieldModel::Dipole(dip), &r, n).unwrap();
        let rn = norm(&r);
        let u = [r[0] / rn, r[1] / rn, r[2] / rn];
        let c = 3.0 * dot(&m_eci, &u);
        let kk = 29.4e-6 * (RE / rn).powi(3);
        for i in 0..3 {
            let want = (c * u[i] - m_eci[i]) * kk;
            assert!((got[i] - want).abs() < 1e-15, "{got:?}");
        }
    }
}

#[test]
fn wmm_and_dipole_agree_in_eci_to_a_dipole_model_error() {
    // At 500 km in 2026 a centred dipole is a coarse model of WMM2025 (tens of percent,
    // up to ~30° near the South Atlantic Anomaly): a loose sanity bound that the WMM
    // path through geodetic coordinates and NED axes lands in the right frame (a sign
    // or axis slip would show as ~180° or ~90°).
    let n = utc_days_since_j2000(gps_s_from_utc((2026, 3, 20), (14, 46, 0.0), 18.0), 18.0);
    let d = FieldModel::Dipole(Dipole::new(29.4e-6, 11.7, -72.7));
    let mut worst = 0.0f64;
    for k in 0..12 {
        let a = (k as f64 * 30.0).to_radians();
        let r = [(RE + 500e3) * a.cos(), 0.0, (RE + 500e3) * a.sin()];
        let bw = field_eci(&FieldModel::Wmm, &r, n).unwrap();
        let bd = field_eci(&d, &r, n).unwrap();
        let c = dot(&bw, &bd) / (norm(&bw) * norm(&bd));
        worst = worst.max(c.clamp(-1.0, 1.0).acos().to_degrees());
        assert!((norm(&bw) / norm(&bd) - 1.0).abs() < 0.35);
    }
    assert!(worst < 40.0, "worst angle {worst}°");
}

#[test]
fn ecef_and_eci_states_convert_consistently() {
    let n = 9575.3;
    // A point at rest on the equator moves at ω ρ in ECI.
    let (r, v) = ecef_to_eci_state(&[RE, 0.0, 0.0], &[0.0; 3], n);
    assert!((norm(&v) - 7.292_115_146_7e-5 * RE).abs() < 1e-6);
    assert!((norm(&r) - RE).abs() < 1e-6);
    let back = eci_to_ecef_pos(&r, n);
    assert!((back[0] - RE).abs() < 1e-6 && back[1].abs() < 1e-6 && back[2].abs() < 1e-6);
    let (lat, lon, h) = geodetic(&[0.0, RE + 500e3, 0.0]);
    assert!(lat.abs() < 1e-12 && (lon - core::f64::consts::FRAC_PI_2).abs() < 1e-12);
    assert!((h - 500e3).abs() < 1e-6);
}

#[test]
fn j2_orbit_regresses_its_node_at_the_closed_form_rate() {
    // Circular 500 km orbit at 97.4°: dΩ/dt = −1.5 n J2 (R/a)² cos i (secular, first
    // order); ten orbits propagated with 10 s RK4 steps.
    let a = RE + 500e3;
    let i = 97.4f64.to_radians();
    let vc = (MU / a).sqrt();
    let s0 = State {
        r: [a, 0.0, 0.0],
        v: [0.0, vc * i.cos(), vc * i.sin()],
    };
    let period = 2.0 * core::f64::consts::PI * (a * a * a / MU).sqrt();
    let s = propagate(&s0, 10.0 * period, 10.0).unwrap();
    let h = [
        s.r[1] * s.v[2] - s.r[2] * s.v[1],
        s.r[2] * s.v[0] - s.r[0] * s.v[2],
        s.r[0] * s.v[1] - s.r[1] * s.v[0],
    ];
    let raan = h[0].atan2(-h[1]);
    let n = (MU / (a * a * a)).sqrt();
    let want = -1.5 * n * flight::refs::orbit::J2 * (RE / a).powi(2) * i.cos() * 10.0 * period;
    assert!(
        (raan - want).abs() < 0.03 * want.abs(),
        "ΔΩ {raan} vs {want}"
    );
    assert!(propagate(&s0, f64::NAN, 10.0).is_none());
    assert!(propagate(&s0, 1e9, 1.0).is_none());
}

#[test]
fn cylindrical_shadow() {
    let sun = [1.0, 0.0, 0.0];
    assert!(in_shadow(&[-7e6, 0.0, 0.0], &sun, RE));
    assert!(!in_shadow(&[7e6, 0.0, 0.0], &sun, RE));
    assert!(!in_shadow(&[-7e6, 0.0, 6.5e6], &sun, RE));
    assert!(in_shadow(&[-7e6, 0.0, 6.3e6], &sun, RE));
}
