//! Orbit: two-body plus J2, fixed-step RK4, from classical elements.

use crate::truth::math::{V3, r1, r3};

/// Earth's gravitational parameter, m³/s² (docs/simulator-defaults.md).
pub const MU: f64 = 398.600_441_8e12;
/// Earth's equatorial radius, m (docs/simulator-defaults.md).
pub const RE: f64 = 6_378_137.0;
/// J2 (docs/simulator-defaults.md).
pub const J2: f64 = 1.082_626_683_55e-3;

/// Position and velocity in ECI, m and m/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitState {
    /// Position, m.
    pub r: V3,
    /// Velocity, m/s.
    pub v: V3,
}

/// Classical elements (angles in rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Elements {
    /// Semi-major axis, m.
    pub a: f64,
    /// Eccentricity.
    pub e: f64,
    /// Inclination.
    pub i: f64,
    /// Right ascension of the ascending node.
    pub raan: f64,
    /// Argument of perigee.
    pub argp: f64,
    /// True anomaly.
    pub nu: f64,
}

impl Elements {
    /// Cartesian state.
    pub fn to_state(&self) -> OrbitState {
        let p = self.a * (1.0 - self.e * self.e);
        let r = p / (1.0 + self.e * self.nu.cos());
        let r_pf = V3::new(r * self.nu.cos(), r * self.nu.sin(), 0.0);
        let k = (MU / p).sqrt();
        let v_pf = V3::new(-k * self.nu.sin(), k * (self.e + self.nu.cos()), 0.0);
        // Perifocal → ECI: R3(−Ω) R1(−i) R3(−ω).
        let m = r3(-self.raan) * r1(-self.i) * r3(-self.argp);
        OrbitState {
            r: m * r_pf,
            v: m * v_pf,
        }
    }

    /// Orbit period, s.
    pub fn period(&self) -> f64 {
        std::f64::consts::TAU * (self.a.powi(3) / MU).sqrt()
    }
}

/// The inclination whose J2 nodal regression equals `nodal_rate` (rad/s) for a
/// circular orbit of semi-major axis `a`: `Ω̇ = −(3/2) n J2 (Re/a)² cos i`.
pub fn sun_synchronous_inclination(a: f64, nodal_rate: f64) -> f64 {
    let n = (MU / a.powi(3)).sqrt();
    (-nodal_rate / (1.5 * n * J2 * (RE / a).powi(2)))
        .clamp(-1.0, 1.0)
        .acos()
}

/// Gravitational acceleration with J2, m/s².
pub fn acceleration(r: &V3) -> V3 {
    let r2 = r.norm_squared();
    let rn = r2.sqrt();
    let z2 = r.z * r.z / r2;
    let k = -1.5 * J2 * MU * RE * RE / (r2 * r2 * rn);
    -r * (MU / (r2 * rn))
        + V3::new(
            r.x * (1.0 - 5.0 * z2),
            r.y * (1.0 - 5.0 * z2),
            r.z * (3.0 - 5.0 * z2),
        ) * k
}

/// Specific energy including the J2 potential, J/kg (conserved by the dynamics).
pub fn energy(s: &OrbitState) -> f64 {
    let r = s.r.norm();
    let sin2 = (s.r.z / r).powi(2);
    0.5 * s.v.norm_squared() - MU / r + MU * J2 * RE * RE / (2.0 * r.powi(3)) * (3.0 * sin2 - 1.0)
}

/// One RK4 step of `dt` seconds.
pub fn step(s: &OrbitState, dt: f64) -> OrbitState {
    let f = |r: &V3, v: &V3| (*v, acceleration(r));
    let (k1r, k1v) = f(&s.r, &s.v);
    let (k2r, k2v) = f(&(s.r + k1r * (0.5 * dt)), &(s.v + k1v * (0.5 * dt)));
    let (k3r, k3v) = f(&(s.r + k2r * (0.5 * dt)), &(s.v + k2v * (0.5 * dt)));
    let (k4r, k4v) = f(&(s.r + k3r * dt), &(s.v + k3v * dt));
    OrbitState {
        r: s.r + (k1r + k2r * 2.0 + k3r * 2.0 + k4r) * (dt / 6.0),
        v: s.v + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (dt / 6.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_elements() -> Elements {
        let a = RE + 500e3;
        Elements {
            a,
            e: 0.0,
            i: sun_synchronous_inclination(a, 1.991e-7),
            raan: 0.0,
            argp: 0.0,
            nu: 0.0,
        }
    }

    #[test]
    fn sso_inclination_and_period_match_spec() {
        let el = default_elements();
        // docs/simulator-defaults.md: i ≈ 97.40°, period ≈ 5677.0 s.
        assert!(
            (el.i.to_degrees() - 97.40).abs() < 0.01,
            "i = {}",
            el.i.to_degrees()
        );
        assert!((el.period() - 5677.0).abs() < 0.5, "P = {}", el.period());
    }

    #[test]
    fn energy_is_conserved_and_the_node_regresses_at_the_j2_rate() {
        let el = default_elements();
        let mut s = el.to_state();
        let e0 = energy(&s);
        let dt = 0.05;
        let steps = (10.0 * el.period() / dt) as usize;
        let mut max_de: f64 = 0.0;
        for k in 0..steps {
            s = step(&s, dt);
            if k % 1000 == 0 {
                max_de = max_de.max((energy(&s) - e0).abs() / e0.abs());
            }
        }
        // RK4 at 0.05 s keeps the energy to round-off over ten orbits.
        assert!(max_de < 1e-10, "relative energy drift {max_de}");
        // Node from the angular momentum vector: Ω̇ should be the designed 1.991e-7 rad/s;
        // the mean rate over ten orbits carries J2 short-period terms of a few percent
        // of the secular rate's one-orbit change, so compare to 2 %.
        let h = s.r.cross(&s.v);
        let raan = h.x.atan2(-h.y);
        let rate = raan / (steps as f64 * dt);
        assert!(
            (rate - 1.991e-7).abs() < 0.02 * 1.991e-7,
            "nodal rate {rate}"
        );
    }
}
