//! The orbit the spacecraft propagates itself when GPS is absent: two-body plus J2 from
//! an ECI state (a GPS fix converted by [`super::earth::ecef_to_eci_state`], or an
//! uplinked state vector), fourth-order Runge–Kutta with a step of at most `max_step_s`.

use super::V3;

/// Earth's gravitational parameter, m³/s² (WGS 84 / EGM96).
pub const MU: f64 = 3.986_004_418e14;
/// J2 (EGM96).
pub const J2: f64 = 1.082_626_683_553e-3;
/// Reference radius of J2, m.
pub const RE: f64 = 6_378_137.0;

/// Position and velocity in ECI, m and m/s.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct State {
    /// Position, m.
    pub r: V3,
    /// Velocity, m/s.
    pub v: V3,
}

/// Gravitational acceleration with J2, m/s².
#[must_use]
pub fn acceleration(r: &V3) -> V3 {
    let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    let rn = libm::sqrt(r2);
    let k = -MU / (r2 * rn);
    let z2 = r[2] * r[2] / r2;
    let j = 1.5 * J2 * (RE * RE) / r2;
    let fxy = k * (1.0 + j * (1.0 - 5.0 * z2));
    let fz = k * (1.0 + j * (3.0 - 5.0 * z2));
    [fxy * r[0], fxy * r[1], fz * r[2]]
}

fn deriv(s: &State) -> State {
    State {
        r: s.v,
        v: acceleration(&s.r),
    }
}

fn add(s: &State, d: &State, h: f64) -> State {
    State {
        r: [
            s.r[0] + d.r[0] * h,
            s.r[1] + d.r[1] * h,
            s.r[2] + d.r[2] * h,
        ],
        v: [
            s.v[0] + d.v[0] * h,
            s.v[1] + d.v[1] * h,
            s.v[2] + d.v[2] * h,
        ],
    }
}

/// One RK4 step of `h` seconds.
#[must_use]
pub fn rk4(s: &State, h: f64) -> State {
    let k1 = deriv(s);
    let k2 = deriv(&add(s, &k1, 0.5 * h));
    let k3 = deriv(&add(s, &k2, 0.5 * h));
    let k4 = deriv(&add(s, &k3, h));
    let mut out = *s;
    for i in 0..3 {
        out.r[i] += h / 6.0 * (k1.r[i] + 2.0 * k2.r[i] + 2.0 * k3.r[i] + k4.r[i]);
        out.v[i] += h / 6.0 * (k1.v[i] + 2.0 * k2.v[i] + 2.0 * k3.v[i] + k4.v[i]);
    }
    out
}

/// Propagate `s` by `dt` seconds (either sign) in equal steps of at most `max_step_s`;
/// `None` for a non-finite input, a non-positive step, more than 100 000 steps, or a
/// state below the Earth's surface.
#[must_use]
pub fn propagate(s: &State, dt: f64, max_step_s: f64) -> Option<State> {
    if !(dt.is_finite() && max_step_s.is_finite() && max_step_s > 0.0) {
        return None;
    }
    if !s.r.iter().chain(s.v.iter()).all(|c| c.is_finite()) {
        return None;
    }
    let n = libm::ceil(libm::fabs(dt) / max_step_s);
    if n > 100_000.0 {
        return None;
    }
    let n = (n as u32).max(1);
    let h = dt / f64::from(n);
    let mut x = *s;
    for _ in 0..n {
        if super::norm(&x.r) < 0.9 * RE {
            return None;
        }
        x = rk4(&x, h);
    }
    Some(x)
}
