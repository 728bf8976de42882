//! Rigid-body attitude dynamics and disturbance torques.
//!
//! Euler's equations `I ω̇ = τ − ω × I ω` and `q̇ = ½ Ξ(q) ω`, integrated together by
//! RK4 with the quaternion renormalised after every step.

use crate::truth::math::{M3, Q, V3, dcm};

/// A 6U inertia: a uniform 12 kg box filling the CubeSat Design Specification 6U
/// envelope, 100 × 226.3 × 366 mm (x × y × z): `I = m/12 (b² + c²)` per axis, kg·m².
pub fn inertia_6u() -> M3 {
    let (m, x, y, z) = (12.0, 0.100, 0.2263, 0.366);
    M3::from_diagonal(&V3::new(
        m / 12.0 * (y * y + z * z),
        m / 12.0 * (x * x + z * z),
        m / 12.0 * (x * x + y * y),
    ))
}

/// Exponential atmosphere, Vallado, *Fundamentals of Astrodynamics and Applications*,
/// Table 8-4 (CIRA-72 based): base altitude km, base density kg/m³, scale height km.
const DENSITY_TABLE: [(f64, f64, f64); 16] = [
    (100.0, 5.297e-7, 5.877),
    (110.0, 9.661e-8, 7.263),
    (120.0, 2.438e-8, 9.473),
    (130.0, 8.484e-9, 12.636),
    (140.0, 3.845e-9, 16.149),
    (150.0, 2.070e-9, 22.523),
    (180.0, 5.464e-10, 29.740),
    (200.0, 2.789e-10, 37.105),
    (250.0, 7.248e-11, 45.546),
    (300.0, 2.418e-11, 53.628),
    (350.0, 9.518e-12, 53.298),
    (400.0, 3.725e-12, 58.515),
    (450.0, 1.585e-12, 60.828),
    (500.0, 6.967e-13, 63.822),
    (600.0, 1.454e-13, 71.835),
    (700.0, 3.614e-14, 88.667),
];

/// Atmospheric density at `h_km` (100–700 km table; extrapolated from the ends), kg/m³.
pub fn density(h_km: f64) -> f64 {
    let row = DENSITY_TABLE
        .iter()
        .rev()
        .find(|r| h_km >= r.0)
        .unwrap_or(&DENSITY_TABLE[0]);
    row.1 * (-(h_km - row.0) / row.2).exp()
}

/// Which disturbance torques act, and the body geometry they use.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Torques {
    /// Gravity gradient.
    pub gravity_gradient: bool,
    /// Aerodynamic drag torque.
    pub aerodynamic: bool,
    /// Solar radiation pressure torque.
    pub solar_pressure: bool,
    /// Drag coefficient (docs/simulator-defaults.md: 2.5).
    pub cd: f64,
    /// Solar pressure at 1 AU, N/m² (docs/simulator-defaults.md: 4.51e-6).
    pub solar_pressure_n_m2: f64,
    /// Reflectivity coefficient (docs/simulator-defaults.md: 0.6).
    pub cr: f64,
    /// Centre of pressure relative to the centre of mass, body frame, m.
    pub cp_offset_m: [f64; 3],
    /// Face areas normal to body x, y, z, m².
    pub face_area_m2: [f64; 3],
    /// Residual magnetic dipole of the spacecraft, body frame, A·m² (torque m × B,
    /// usually the largest disturbance on a CubeSat; 0.01–0.1 A·m² is typical of a
    /// 6U without magnetic cleanliness work). Acts whenever non-zero.
    pub residual_dipole_am2: [f64; 3],
}

impl Default for Torques {
    /// All off (the thesis scenarios), 6U faces, 1 cm / 2 cm centre-of-pressure offset.
    fn default() -> Self {
        Torques {
            gravity_gradient: false,
            aerodynamic: false,
            solar_pressure: false,
            cd: 2.5,
            solar_pressure_n_m2: 4.51e-6,
            cr: 0.6,
            cp_offset_m: [0.01, 0.0, 0.02],
            face_area_m2: [0.2263 * 0.366, 0.100 * 0.366, 0.100 * 0.2263],
            residual_dipole_am2: [0.0; 3],
        }
    }
}

/// What the torques need to know about the environment, ECI.
#[derive(Debug, Clone, Copy)]
pub struct Environment {
    /// Spacecraft position, m.
    pub r: V3,
    /// Spacecraft velocity, m/s.
    pub v: V3,
    /// Unit vector to the Sun.
    pub sun: V3,
    /// Distance to the Sun, m (the pressure scales with its inverse square).
    pub sun_distance_m: f64,
    /// In Earth's shadow.
    pub eclipse: bool,
    /// Magnetic field, T.
    pub b: V3,
}

/// Height above the WGS-84 ellipsoid of an ECI (or ECEF) position, m: the geodetic
/// height depends only on |r| and the latitude, so the Earth's rotation is not
/// needed. `|r| − R(φ)` with R the ellipsoid's radius at the geocentric latitude φ:
/// within 20 m of the exact geodetic height in LEO (the difference between geocentric
/// and geodetic latitude moves the foot point, not the height, to first order).
pub fn geodetic_height_m(r: &V3) -> f64 {
    const F: f64 = 1.0 / 298.257_223_563;
    let b = crate::truth::orbit::RE * (1.0 - F);
    let n = r.norm();
    let (sin_phi, cos_phi) = (r.z / n, (r.x * r.x + r.y * r.y).sqrt() / n);
    let re = crate::truth::orbit::RE;
    // Ellipse radius at geocentric latitude φ: ab / √((b cos φ)² + (a sin φ)²).
    let radius = re * b / ((b * cos_phi).powi(2) + (re * sin_phi).powi(2)).sqrt();
    n - radius
}

fn projected_area(t: &Torques, dir_b: &V3) -> f64 {
    (0..3).map(|i| dir_b[i].abs() * t.face_area_m2[i]).sum()
}

/// Total disturbance torque in the body frame, N·m.
pub fn torque(t: &Torques, inertia: &M3, q: &Q, env: &Environment) -> V3 {
    let a = dcm(q);
    let mut tau = V3::zeros();
    let cp = V3::from(t.cp_offset_m);
    if t.gravity_gradient {
        let r = env.r.norm();
        let nb = a * (env.r / r);
        tau += nb.cross(&(inertia * nb)) * (3.0 * crate::truth::orbit::MU / r.powi(3));
    }
    if t.aerodynamic {
        let v_rel = env.v - V3::new(0.0, 0.0, crate::truth::astro::EARTH_RATE).cross(&env.r);
        let speed = v_rel.norm();
        let vb = a * (v_rel / speed);
        let rho = density(geodetic_height_m(&env.r) / 1e3);
        let f = -vb * (0.5 * rho * t.cd * projected_area(t, &vb) * speed * speed);
        tau += cp.cross(&f);
    }
    if t.solar_pressure && !env.eclipse {
        let sb = a * env.sun;
        let p = t.solar_pressure_n_m2 * (crate::truth::astro::AU_M / env.sun_distance_m).powi(2);
        let f = -sb * (p * (1.0 + t.cr) * projected_area(t, &sb));
        tau += cp.cross(&f);
    }
    let m = V3::from(t.residual_dipole_am2);
    if m != V3::zeros() {
        tau += m.cross(&(a * env.b));
    }
    tau
}

/// Attitude and rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeState {
    /// ECI → body.
    pub q: Q,
    /// Body rate, rad/s.
    pub w: V3,
}

fn deriv(s: &AttitudeState, inertia: &M3, inv: &M3, tau: &V3) -> (Q, V3) {
    let (e, w) = (V3::new(s.q[0], s.q[1], s.q[2]), s.w);
    let ev = w * s.q[3] + e.cross(&w);
    let qd = Q::new(ev.x, ev.y, ev.z, -e.dot(&w)) * 0.5;
    let wd = inv * (tau - w.cross(&(inertia * w)));
    (qd, wd)
}

/// One RK4 step under a torque held constant over `dt`; returns the new state and the
/// mean body rate over the step (Simpson's rule on the stage rates), which is what an
/// averaging gyro reports.
pub fn step(s: &AttitudeState, inertia: &M3, inv: &M3, tau: &V3, dt: f64) -> (AttitudeState, V3) {
    let add = |s: &AttitudeState, d: &(Q, V3), h: f64| AttitudeState {
        q: s.q + d.0 * h,
        w: s.w + d.1 * h,
    };
    let k1 = deriv(s, inertia, inv, tau);
    let s2 = add(s, &k1, 0.5 * dt);
    let k2 = deriv(&s2, inertia, inv, tau);
    let s3 = add(s, &k2, 0.5 * dt);
    let k3 = deriv(&s3, inertia, inv, tau);
    let s4 = add(s, &k3, dt);
    let k4 = deriv(&s4, inertia, inv, tau);
    let q = (s.q + (k1.0 + k2.0 * 2.0 + k3.0 * 2.0 + k4.0) * (dt / 6.0)).normalize();
    let w = s.w + (k1.1 + k2.1 * 2.0 + k3.1 * 2.0 + k4.1) * (dt / 6.0);
    let w_mid = (s2.w + s3.w) * 0.5;
    (AttitudeState { q, w }, (s.w + w_mid * 4.0 + w) / 6.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::truth::math::{att_error, qexp, qid, qmul};

    #[test]
    fn torque_free_spin_about_a_principal_axis_is_exact() {
        let i = inertia_6u();
        let inv = i.try_inverse().unwrap();
        let w = V3::new(0.0, -1.1068e-3, 0.0);
        let mut s = AttitudeState { q: qid(), w };
        for _ in 0..113_540 {
            s = step(&s, &i, &inv, &V3::zeros(), 0.05).0;
        }
        let exact = qmul(&qexp(&(w * 5677.0)), &qid());
        assert!(att_error(&exact, &s.q).norm() < 1e-9);
        assert!((s.w - w).norm() < 1e-15);
    }

    #[test]
    fn free_tumble_conserves_energy_and_angular_momentum() {
        let i = inertia_6u();
        let inv = i.try_inverse().unwrap();
        let mut s = AttitudeState {
            q: qid(),
            w: V3::new(0.05, 0.02, -0.03),
        };
        let h0 = dcm(&s.q).transpose() * (i * s.w);
        let e0 = 0.5 * s.w.dot(&(i * s.w));
        for _ in 0..20_000 {
            s = step(&s, &i, &inv, &V3::zeros(), 0.05).0;
        }
        let h = dcm(&s.q).transpose() * (i * s.w);
        let e = 0.5 * s.w.dot(&(i * s.w));
        assert!(
            (h - h0).norm() / h0.norm() < 1e-8,
            "inertial angular momentum drift"
        );
        assert!((e - e0).abs() / e0 < 1e-8, "energy drift");
    }

    #[test]
    fn density_table_is_continuous_enough_and_decreasing() {
        assert!((density(500.0) - 6.967e-13).abs() < 1e-20);
        let mut last = f64::MAX;
        for h in (100..=700).step_by(5) {
            let d = density(h as f64);
            assert!(d < last);
            last = d;
        }
    }

    #[test]
    fn gravity_gradient_vanishes_on_principal_axes_and_matches_closed_form() {
        let i = inertia_6u();
        let t = Torques {
            gravity_gradient: true,
            ..Torques::default()
        };
        let r = crate::truth::orbit::RE + 500e3;
        let env = |rv: V3| Environment {
            r: rv,
            v: V3::zeros(),
            sun: V3::x(),
            sun_distance_m: crate::truth::astro::AU_M,
            eclipse: false,
            b: V3::zeros(),
        };
        // Nadir along a principal axis: no torque.
        assert!(torque(&t, &i, &qid(), &env(V3::new(r, 0.0, 0.0))).norm() < 1e-15);
        // Tilted 10° about body y from x: τ_y = 3μ/r³ (Iz − Ix) sin θ cos θ (sign from n × I n).
        let q = qexp(&V3::new(0.0, 10f64.to_radians(), 0.0));
        let tau = torque(&t, &i, &q, &env(V3::new(r, 0.0, 0.0)));
        let th = 10f64.to_radians();
        let want = 3.0 * crate::truth::orbit::MU / r.powi(3)
            * (i[(2, 2)] - i[(0, 0)])
            * th.sin()
            * th.cos();
        assert!(
            (tau.y.abs() - want.abs()).abs() < 1e-12 * want.abs().max(1e-12),
            "{tau:?} vs {want}"
        );
    }

    #[test]
    fn a_residual_dipole_feels_m_cross_b() {
        let t = Torques {
            residual_dipole_am2: [0.0, 0.0, 0.1],
            ..Torques::default()
        };
        let env = Environment {
            r: V3::new(crate::truth::orbit::RE + 500e3, 0.0, 0.0),
            v: V3::zeros(),
            sun: V3::x(),
            sun_distance_m: crate::truth::astro::AU_M,
            eclipse: false,
            b: V3::new(2e-5, 0.0, 0.0),
        };
        // Body = ECI: (0, 0, 0.1) × (2e-5, 0, 0) = (0, 2e-6, 0) N·m.
        let tau = torque(&t, &inertia_6u(), &qid(), &env);
        assert!((tau - V3::new(0.0, 2e-6, 0.0)).norm() < 1e-18, "{tau:?}");
        // Turned 90° about z, the body sees B along −y: τ = (0.1·(−2e-5)·(−1)…) = m × A B.
        let q = qexp(&V3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
        let tau = torque(&t, &inertia_6u(), &q, &env);
        let bb = dcm(&q) * env.b;
        assert!((tau - V3::new(0.0, 0.0, 0.1).cross(&bb)).norm() < 1e-18);
        assert!(tau.norm() > 1.9e-6);
    }

    #[test]
    fn solar_pressure_follows_the_inverse_square_of_the_sun_distance() {
        let t = Torques {
            solar_pressure: true,
            ..Torques::default()
        };
        let env = |d: f64| Environment {
            r: V3::new(crate::truth::orbit::RE + 500e3, 0.0, 0.0),
            v: V3::zeros(),
            sun: V3::new(1.0, 0.3, 0.2).normalize(),
            sun_distance_m: d,
            eclipse: false,
            b: V3::zeros(),
        };
        let i = inertia_6u();
        let at_1au = torque(&t, &i, &qid(), &env(crate::truth::astro::AU_M));
        // Perihelion, 0.98329 AU: 1/0.98329² = 1.03427 times the 1 AU torque.
        let peri = torque(&t, &i, &qid(), &env(0.98329 * crate::truth::astro::AU_M));
        assert!((peri.norm() / at_1au.norm() - 1.0 / 0.98329f64.powi(2)).abs() < 1e-12);
    }

    #[test]
    fn geodetic_height_at_the_equator_and_the_pole() {
        // On the equator the ellipsoid's radius is a; over a pole it is b.
        let re = crate::truth::orbit::RE;
        let b = re * (1.0 - 1.0 / 298.257_223_563);
        assert!((geodetic_height_m(&V3::new(re + 500e3, 0.0, 0.0)) - 500e3).abs() < 1e-6);
        assert!((geodetic_height_m(&V3::new(0.0, 0.0, b + 500e3)) - 500e3).abs() < 1e-6);
        // 45°: 500 km above the ellipsoid along the normal, from the closed form of
        // the geodetic → ECEF conversion; the approximation is within 20 m.
        let (f, h, lat) = (1.0 / 298.257_223_563, 500e3, 45f64.to_radians());
        let e2 = f * (2.0 - f);
        let n = re / (1.0 - e2 * lat.sin().powi(2)).sqrt();
        let r = V3::new((n + h) * lat.cos(), 0.0, (n * (1.0 - e2) + h) * lat.sin());
        assert!(
            (geodetic_height_m(&r) - h).abs() < 20.0,
            "{}",
            geodetic_height_m(&r)
        );
    }
}
