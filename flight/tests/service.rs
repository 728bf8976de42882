//! The reference service: GPS fixes, an outage, the fall-back to an uplinked state
//! vector, and the 1 Hz interpolation, against a truth orbit flown here with J2 and J3
//! (the on-board propagator knows only J2, so the outage error is real).

use flight::refs::earth::{EARTH_RATE, eci_to_ecef};
use flight::refs::field::{Dipole, FieldModel};
use flight::refs::orbit::{MU, RE, State};
use flight::refs::service::{OrbitSource, RefError, ReferenceService, ServiceConfig};
use flight::refs::sun::sun_eci;
use flight::refs::time::{LEAP_S_2017, gps_s_from_utc, utc_days_since_j2000};
use flight::refs::{dot, mul, norm};

const J3: f64 = -2.532e-6;

/// Truth acceleration: J2 (the on-board model's) plus J3.
fn accel(r: &[f64; 3]) -> [f64; 3] {
    let mut a = flight::refs::orbit::acceleration(r);
    let rn = norm(r);
    let (x, y, z) = (r[0], r[1], r[2]);
    let k = -2.5 * J3 * MU * RE.powi(3) / rn.powi(7);
    let zz = z * z / (rn * rn);
    a[0] += k * x * (3.0 * z - 7.0 * z * zz);
    a[1] += k * y * (3.0 * z - 7.0 * z * zz);
    a[2] += k * (6.0 * z * z - 7.0 * z * z * zz - 0.6 * rn * rn);
    a
}

fn truth_step(s: &State, h: f64) -> State {
    let f = |s: &State| State {
        r: s.v,
        v: accel(&s.r),
    };
    let add = |s: &State, d: &State, k: f64| State {
        r: std::array::from_fn(|i| s.r[i] + d.r[i] * k),
        v: std::array::from_fn(|i| s.v[i] + d.v[i] * k),
    };
    let k1 = f(s);
    let k2 = f(&add(s, &k1, h / 2.0));
    let k3 = f(&add(s, &k2, h / 2.0));
    let k4 = f(&add(s, &k3, h));
    State {
        r: std::array::from_fn(|i| {
            s.r[i] + h / 6.0 * (k1.r[i] + 2.0 * k2.r[i] + 2.0 * k3.r[i] + k4.r[i])
        }),
        v: std::array::from_fn(|i| {
            s.v[i] + h / 6.0 * (k1.v[i] + 2.0 * k2.v[i] + 2.0 * k3.v[i] + k4.v[i])
        }),
    }
}

/// An ECI state as a GPS receiver reports it: ECEF position and Earth-relative velocity.
fn to_ecef(s: &State, n: f64) -> ([f64; 3], [f64; 3]) {
    let m = eci_to_ecef(n);
    let r = mul(&m, &s.r);
    let v = mul(&m, &s.v);
    (
        r,
        [v[0] + EARTH_RATE * r[1], v[1] - EARTH_RATE * r[0], v[2]],
    )
}

fn service() -> ReferenceService {
    ReferenceService::new(ServiceConfig {
        field: FieldModel::Dipole(Dipole::new(29.4e-6, 11.7, -72.7)),
        leap_s: LEAP_S_2017,
    })
}

fn start() -> (State, f64) {
    let a = RE + 500e3;
    let i = 97.4f64.to_radians();
    let vc = (MU / a).sqrt();
    (
        State {
            r: [a, 0.0, 0.0],
            v: [0.0, vc * i.cos(), vc * i.sin()],
        },
        gps_s_from_utc((2026, 3, 20), (14, 46, 0.0), LEAP_S_2017),
    )
}

#[test]
fn a_gps_outage_falls_back_to_propagation_then_to_an_uplink() {
    let mut svc = service();
    assert_eq!(svc.at(0.0), Err(RefError::NoOrbit));
    let (mut truth, t0) = start();
    let mut worst_gps = 0.0f64;
    let mut worst_outage = 0.0f64;
    let mut worst_uplink = 0.0f64;
    for k in 0..=3000u32 {
        let t = t0 + f64::from(k);
        let n = utc_days_since_j2000(t, LEAP_S_2017);
        if k < 600 {
            let (r, v) = to_ecef(&truth, n);
            svc.gps_fix(&r, &v, t).unwrap();
            assert_eq!(svc.orbit_source(), (OrbitSource::Gps, t));
        }
        if k == 1800 {
            // Ground uploads the (truth) state during the outage.
            svc.uplink(&truth.r, &truth.v, t).unwrap();
            assert_eq!(svc.orbit_source(), (OrbitSource::Uplink, t));
        }
        let refs = svc.at(t + 0.5).unwrap();
        let truth_mid = truth_step(&truth, 0.5);
        let err = norm(&std::array::from_fn(|i| refs.r_eci_m[i] - truth_mid.r[i]));
        match k {
            0..600 => worst_gps = worst_gps.max(err),
            600..1800 => worst_outage = worst_outage.max(err),
            _ => worst_uplink = worst_uplink.max(err),
        }
        truth = truth_step(&truth, 1.0);
    }
    println!(
        "position error: with GPS {worst_gps:.3} m, 20 min outage {worst_outage:.1} m, after the uplink {worst_uplink:.1} m"
    );
    // With GPS every second: interpolation over half a second of a J2 arc (metres at most).
    assert!(worst_gps < 5.0);
    // J3 is unmodelled on board: the error grows through the outage, to tens of metres.
    assert!(worst_outage > worst_gps && worst_outage < 500.0);
    assert!(worst_uplink < worst_outage);
}

#[test]
fn interpolated_references_match_direct_evaluation() {
    let mut svc = service();
    let (s, t0) = start();
    svc.uplink(&s.r, &s.v, t0).unwrap();
    let refs = svc.at(t0 + 0.5).unwrap();
    let n = utc_days_since_j2000(t0 + 0.5, LEAP_S_2017);
    let (sun, _) = sun_eci(n);
    let ang = dot(&sun, &refs.sun_eci).clamp(-1.0, 1.0).acos();
    assert!(ang < 1e-7, "Sun interpolation {ang} rad");
    assert!((norm(&refs.sun_eci) - 1.0).abs() < 1e-12);
    // The field along 7.6 km of orbit turns by ~0.06° a second: a linear interpolation
    // between the whole seconds is good to 1e-4 relative.
    let b = refs.mag_eci_t;
    let exact = flight::refs::field::field_eci(
        &FieldModel::Dipole(Dipole::new(29.4e-6, 11.7, -72.7)),
        &refs.r_eci_m,
        n,
    )
    .unwrap();
    let rel = norm(&std::array::from_fn(|i| b[i] - exact[i])) / norm(&exact);
    assert!(rel < 1e-4, "field interpolation {rel}");
}

#[test]
fn bad_states_and_fixes_are_refused() {
    let mut svc = service();
    let (s, t0) = start();
    assert_eq!(
        svc.uplink(&[1.0, 0.0, 0.0], &s.v, t0),
        Err(RefError::BadState)
    );
    assert_eq!(
        svc.uplink(&s.r, &[f64::NAN, 0.0, 0.0], t0),
        Err(RefError::BadState)
    );
    assert_eq!(
        svc.uplink(&s.r, &[2e4, 0.0, 0.0], t0),
        Err(RefError::BadState)
    );
    assert_eq!(
        svc.gps_fix(&[f64::INFINITY, 0.0, 0.0], &[0.0; 3], t0),
        Err(RefError::BadState)
    );
    assert_eq!(svc.orbit_source().0, OrbitSource::None);
    svc.uplink(&s.r, &s.v, t0).unwrap();
    assert_eq!(svc.at(f64::NAN), Err(RefError::Propagation));
    // An older uplink does not replace a newer GPS fix.
    let n = utc_days_since_j2000(t0 + 10.0, LEAP_S_2017);
    let (r, v) = to_ecef(&s, n);
    svc.gps_fix(&r, &v, t0 + 10.0).unwrap();
    svc.uplink(&s.r, &s.v, t0 + 5.0).unwrap();
    assert_eq!(svc.orbit_source(), (OrbitSource::Gps, t0 + 10.0));
}
