//! The body-frame error-state propagation of the textbooks (thesis eqs. 4.9–4.16;
//! Markley & Crassidis 2014, §6.2.4), which the dense baseline runs and the tests check
//! against closed forms. The flight filter keeps its attitude error in ECI axes and
//! needs none of this (docs/filter.md).
//!
//! With `ω̂ = ω̃ − β̂` held constant over a step `Δt` and `θ = |ω̂|Δt`:
//!
//! - quaternion: `q⁺ = δq ⊗ q`, `δq = [sin(θ/2) ω̂/|ω̂|, cos(θ/2)]`, the closed form of
//!   `Ω(ω̂)` (thesis eq. 4.8–4.9);
//! - error-state transition `Φ = [[Φ₁₁, Φ₁₂], [0, I]]` with
//!   `Φ₁₁ = I − [ω̂×] Δt s(θ) + [ω̂×]² Δt² c(θ)`,
//!   `Φ₁₂ = −I Δt + [ω̂×] Δt² c(θ) − [ω̂×]² Δt³ d(θ)`,
//!   where `s = sin θ/θ`, `c = (1 − cos θ)/θ²`, `d = (θ − sin θ)/θ³` (each evaluated
//!   so it keeps its digits as θ → 0);
//! - discrete process noise (`G Q Gᵀ` with `G = diag(−I, I)`):
//!   `Q₁₁ = (σv² Δt + σu² Δt³/3) I`, `Q₁₂ = −(σu² Δt²/2) I`, `Q₂₂ = σu² Δt I`.

use crate::math::{Mat3, Mat6, Vec3, cross_matrix};

/// The three scalar functions of θ in Φ, accurate in f32 for any θ ≥ 0.
#[must_use]
pub fn phi_coefficients(theta: f32) -> (f32, f32, f32) {
    let t2 = theta * theta;
    if theta < 0.5 {
        // Taylor series; the first omitted terms are below 3e-7 of the leading one.
        let s = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0));
        let c = 0.5 - t2 / 24.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0));
        let d = 1.0 / 6.0 - t2 / 120.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0));
        (s, c, d)
    } else {
        let (sn, half) = (libm::sinf(theta), libm::sinf(0.5 * theta));
        (
            sn / theta,
            2.0 * half * half / t2,
            (theta - sn) / (t2 * theta),
        )
    }
}

/// `(Φ₁₁, Φ₁₂)` for rate `omega` (rad/s) over `dt` (s); `Φ₂₁ = 0`, `Φ₂₂ = I`.
#[must_use]
pub fn transition(omega: &Vec3, dt: f32) -> (Mat3, Mat3) {
    let theta = omega.norm() * dt;
    let (s, c, d) = phi_coefficients(theta);
    let w = cross_matrix(omega);
    let w2 = w * w;
    let i = Mat3::identity();
    let phi11 = i - w * (dt * s) + w2 * (dt * dt * c);
    let phi12 = i * (-dt) + w * (dt * dt * c) - w2 * (dt * dt * dt * d);
    (phi11, phi12)
}

/// The scalars `(q11, q12, q22)` of the discrete process noise, each times `I₃`.
#[must_use]
pub fn process_noise(arw: f32, rrw: f32, dt: f32) -> (f32, f32, f32) {
    let (sv2, su2) = (arw * arw, rrw * rrw);
    (
        sv2 * dt + su2 * dt * dt * dt / 3.0,
        -0.5 * su2 * dt * dt,
        su2 * dt,
    )
}

/// `P ← Φ P Φᵀ + G Q Gᵀ`, using `Φ₂₁ = 0`, `Φ₂₂ = I` so only 3×3 blocks are multiplied.
#[must_use]
pub fn covariance(p: &Mat6, phi11: &Mat3, phi12: &Mat3, q: (f32, f32, f32)) -> Mat6 {
    let p11: Mat3 = p.fixed_view::<3, 3>(0, 0).into_owned();
    let p12: Mat3 = p.fixed_view::<3, 3>(0, 3).into_owned();
    let p22: Mat3 = p.fixed_view::<3, 3>(3, 3).into_owned();
    // [Φ₁₁ Φ₁₂] P, split into its two 3×3 column blocks.
    let a = phi11 * p11 + phi12 * p12.transpose();
    let b = phi11 * p12 + phi12 * p22;
    let mut n11 = a * phi11.transpose() + b * phi12.transpose();
    let mut n12 = b;
    let mut n22 = p22;
    for i in 0..3 {
        n11[(i, i)] += q.0;
        n12[(i, i)] += q.1;
        n22[(i, i)] += q.2;
    }
    let mut out = Mat6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&n11);
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&n12);
    out.fixed_view_mut::<3, 3>(3, 0).copy_from(&n12.transpose());
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&n22);
    out
}
