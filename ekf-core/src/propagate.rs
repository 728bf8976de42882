//! Gyro propagation of the attitude: the quaternion increment of one step (thesis
//! eqs. 4.8–4.9, the closed form of `Ω(ω̂)`). The error-state transition the flight
//! filter uses is in docs/filter.md; the body-frame `Φ` of the textbooks is
//! `baseline::body_frame`.

use crate::math::Vec3;
use crate::quat::Quat;

/// The attitude increment of one step, `δq = [sin(θ/2) ω̂/|ω̂|, cos(θ/2)]` with
/// `θ = |ω̂|Δt` and `q⁺ = δq ⊗ q`.
///
/// Below θ = 0.5 rad (286 °/s at 20 Hz) both `cos(θ/2)` and `sin(θ/2)/θ` are taken
/// from their Taylor series in `x = θ²` — no square root, no `sinf`/`cosf`, the same
/// cost at every rate; the first omitted terms (`x⁴/10 321 920` and
/// `x⁴/185 794 560`) are below 4e-10. Above it `libm` is used.
#[must_use]
pub fn increment(omega: &Vec3, dt: f32) -> Quat {
    let phi = omega * dt;
    let x = phi.norm_squared();
    if x < 0.25 {
        let c = 1.0 - x / 8.0 * (1.0 - x / 48.0 * (1.0 - x / 120.0));
        let k = 0.5 * (1.0 - x / 24.0 * (1.0 - x / 80.0 * (1.0 - x / 168.0)));
        Quat { v: phi * k, w: c }
    } else {
        Quat::from_rotation_vector(&phi)
    }
}
