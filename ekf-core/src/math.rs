//! Small fixed-size linear algebra helpers on top of nalgebra.

/// 3-vector of f32.
pub type Vec3 = nalgebra::Vector3<f32>;
/// 3×3 matrix of f32.
pub type Mat3 = nalgebra::Matrix3<f32>;
/// 6-vector of f32 (the error state).
pub type Vec6 = nalgebra::Vector6<f32>;
/// 6×6 matrix of f32 (the error-state covariance).
pub type Mat6 = nalgebra::Matrix6<f32>;
/// 6×3 matrix of f32 (a gain or `P Hᵀ`).
pub type Mat6x3 = nalgebra::Matrix6x3<f32>;

/// Cross-product matrix `[v×]`, so that `[v×] u = v × u`.
#[must_use]
pub fn cross_matrix(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The unit vector along `v`, or `None` if `v` is zero or not finite.
///
/// When `|v|²` lies in (1e-36, 1e36) — so every component is finite and no square
/// overflows or loses digits that matter — `v` is scaled by [`rsqrt_normal`] of it:
/// one product, two comparisons and the reciprocal root. Any other input (zero,
/// non-finite, or a largest component outside about [1e-18, 1e18]) takes
/// [`normalize3_scaled`], which divides by the largest component first so that no
/// finite input overflows.
#[must_use]
pub fn normalize3(v: &Vec3) -> Option<Vec3> {
    let n2 = v.norm_squared();
    if n2 > 1e-36 && n2 < 1e36 {
        return Some(v * rsqrt_normal(n2));
    }
    normalize3_scaled(v)
}

/// [`normalize3`] for inputs near the ends of the f32 range: `None` for a zero or
/// non-finite `v`, otherwise `v` divided by its largest component, then normalised.
#[must_use]
#[inline(never)]
pub fn normalize3_scaled(v: &Vec3) -> Option<Vec3> {
    if !v.iter().all(|c| c.is_finite()) {
        return None;
    }
    let (x, y, z) = (libm::fabsf(v.x), libm::fabsf(v.y), libm::fabsf(v.z));
    let m = if x > y { x } else { y };
    let m = if m > z { m } else { z };
    if m == 0.0 {
        return None;
    }
    let s = v / m;
    Some(s * (1.0 / sqrt(s.norm_squared())))
}

/// `1/√x` for `x` in (1e-36, 1e36), the range [`normalize3`] and
/// [`crate::quat::Quat::normalized`] hand it. With a hardware FPU: the
/// exponent-halving estimate of [`sqrt_newton`] (relative error ≤ 1.8e-3) and three
/// Newton steps, within 2 ulp of the correctly rounded value
/// (`cargo test -p ekf-core --test closed_form`); in soft float, `1/libm::sqrtf(x)`.
#[must_use]
#[inline(always)]
pub fn rsqrt_normal(x: f32) -> f32 {
    #[cfg(any(target_abi = "eabihf", not(target_arch = "arm")))]
    {
        let mut r = f32::from_bits(0x5f37_5a86_u32.wrapping_sub(x.to_bits() >> 1));
        let h = 0.5 * x;
        r *= 1.5 - h * r * r;
        r *= 1.5 - h * r * r;
        r *= 1.5 - h * r * r;
        r
    }
    #[cfg(not(any(target_abi = "eabihf", not(target_arch = "arm"))))]
    {
        1.0 / libm::sqrtf(x)
    }
}

/// A matrix from a row-major array.
#[must_use]
pub fn mat3_from_rows(r: &[[f32; 3]; 3]) -> Mat3 {
    Mat3::new(
        r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
    )
}

/// Inverse of a symmetric 3×3 matrix by its adjugate, `None` unless it is positive
/// definite (all leading minors positive) and the inverse is finite: the one the
/// filter's updates use (no square roots, 3×3 only).
#[must_use]
pub fn spd_inverse3(s: &Mat3) -> Option<Mat3> {
    let (a, b, c) = (s[(0, 0)], s[(0, 1)], s[(0, 2)]);
    let (d, e, f) = (s[(1, 1)], s[(1, 2)], s[(2, 2)]);
    let c00 = d * f - e * e;
    let c01 = c * e - b * f;
    let c02 = b * e - c * d;
    let det = a * c00 + b * c01 + c * c02;
    if !(a > 0.0 && a * d - b * b > 0.0 && det > 0.0 && det.is_finite()) {
        return None;
    }
    let k = 1.0 / det;
    let c11 = a * f - c * c;
    let c12 = b * c - a * e;
    let c22 = a * d - b * b;
    let inv = Mat3::new(
        c00 * k,
        c01 * k,
        c02 * k,
        c01 * k,
        c11 * k,
        c12 * k,
        c02 * k,
        c12 * k,
        c22 * k,
    );
    inv.iter().all(|x| x.is_finite()).then_some(inv)
}

/// Square root of a non-negative f32, the one every part of the filter uses.
///
/// `libm::sqrtf` is a bit-by-bit integer routine on every Arm target (libm has no
/// VSQRT path for `thumbv7em`). Where the target has a hardware FPU
/// (`target_abi = "eabihf"`, and the host) this is [`sqrt_newton`], within 1 ulp of the
/// correctly rounded value and 30–42 instructions on Cortex-M4F against libm's 54;
/// soft-float targets keep `libm`, whose integer loop is the cheaper there (417
/// instructions on Cortex-M0 against 2 238 for the Newton routine in soft float; both
/// measured by `cargo xtask bench`).
#[must_use]
#[inline(always)]
pub fn sqrt(x: f32) -> f32 {
    #[cfg(any(target_abi = "eabihf", not(target_arch = "arm")))]
    {
        sqrt_newton(x)
    }
    #[cfg(not(any(target_abi = "eabihf", not(target_arch = "arm"))))]
    {
        libm::sqrtf(x)
    }
}

/// The reciprocal square root from the exponent-halving bit estimate (Lomont 2003),
/// three Newton steps, then `y = x r` with one residual correction `y + ½ r (x − y²)`:
/// within 1 ulp of the correctly rounded root for every normal input below
/// `f32::MAX`. Zero, subnormal, negative and non-finite inputs go to `libm::sqrtf`.
#[must_use]
#[inline(always)]
pub fn sqrt_newton(x: f32) -> f32 {
    if x > f32::MIN_POSITIVE && x < f32::MAX {
        let mut r = f32::from_bits(0x5f37_5a86_u32.wrapping_sub(x.to_bits() >> 1));
        let h = 0.5 * x;
        r *= 1.5 - h * r * r;
        r *= 1.5 - h * r * r;
        r *= 1.5 - h * r * r;
        let y = x * r;
        return y + 0.5 * r * (x - y * y);
    }
    libm::sqrtf(x)
}
