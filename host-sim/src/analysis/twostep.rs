//! Attitude-independent magnetometer calibration: bias, scale and non-orthogonality from
//! field readings and the reference field's magnitude alone (Alonso & Shuster, "TWOSTEP:
//! a fast robust algorithm for attitude-independent magnetometer-bias determination",
//! and its extension to the full calibration, J. Astronaut. Sci. 50(4), 2002).
//!
//! Model: a reading `B_k` of the true field `H_k` (body axes) is
//! `B_k = (I + D)⁻¹ (H_k + b + ε_k)`, `D` symmetric (scale factors on its diagonal,
//! non-orthogonality off it), `b` the bias, `ε_k` white noise of σ per axis. Whatever
//! the attitude, `|(I + D) B_k − b|² = |H_k|²` up to the noise, so each reading gives one
//! scalar equation `z_k = |B_k|² − |H_k|² = −B_kᵀ E B_k + 2 B_kᵀ c − |b|² + v_k` in
//! `E = 2D + D²` and `c = (I + D) b`, with `var v_k ≈ 4 σ² |H_k|²`.
//!
//! Step 1 solves that equation by weighted linear least squares, taking `|b|²` as a tenth
//! unknown (the "centred" step of TWOSTEP does the same by subtracting weighted means).
//! Step 2 is Gauss–Newton on the exact residual `|(I + D) B_k − b|² − |H_k|²` in the nine
//! parameters `(b, D)` from that start. The covariance is the inverse of its Fisher
//! information at the solution.
//!
//! An error of the reference field (the on-board model's, the external field it leaves
//! out) is not white: in orbit it is correlated over tens of minutes, and a record of an
//! orbit holds only a few independent draws of it. [`calibrate_with_field_error`] keeps
//! the white-noise weights and adds that error's share to the covariance: with the
//! reference error `δ_k` a Gauss–Markov process in inertial axes, 1σ `σ_f` per axis and
//! correlation time `τ`, it moves `r_k` by `2 H_kᵀ δ_k`, so the estimate moves by
//! `−J⁻¹ Σ_k j_k w_k 2 H_kᵀ δ_k` (`J = Σ j_k w_k j_kᵀ`), of covariance
//! `4 σ_f² J⁻¹ (Σ_k Σ_l e^{−|t_k − t_l|/τ} a_k a_lᵀ) J⁻¹` with `a_k = j_k w_k H_kᵀ`.
//! The double sum is one pass in time order: `U_k = e^{−(t_k − t_{k−1})/τ} (U_{k−1} +
//! a_{k−1})` and the sum is `Σ_k (a_k a_kᵀ + a_k U_kᵀ + U_k a_kᵀ)`.

use crate::truth::math::{M3, V3};

/// The six terms of `D`, in parameter order after `b` x, y, z: `D₁₁, D₂₂, D₃₃, D₁₂,
/// D₁₃, D₂₃`.
pub const SYM: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];

type M9 = nalgebra::SMatrix<f64, 9, 9>;
type V9 = nalgebra::SVector<f64, 9>;

/// A calibration and its uncertainty.
#[derive(Debug, Clone, PartialEq)]
pub struct MagCalibration {
    /// Bias `b`, body axes, T.
    pub bias_t: V3,
    /// `D` (symmetric, dimensionless).
    pub d: M3,
    /// 1σ of `b`, T.
    pub bias_sigma_t: V3,
    /// 1σ of `D₁₁, D₂₂, D₃₃, D₁₂, D₁₃, D₂₃`.
    pub d_sigma: [f64; 6],
    /// Readings used.
    pub n: usize,
    /// RMS of the magnitude residual `|(I + D) B − b| − |H|` at the solution, T.
    pub residual_rms_t: f64,
}

impl MagCalibration {
    /// The correction that turns a reading into the field: `H = M (B − b′)`, with
    /// `M = I + D` and `b′ = M⁻¹ b`.
    pub fn correction(&self) -> Option<(M3, V3)> {
        let m = M3::identity() + self.d;
        let inv = m.try_inverse()?;
        Some((m, inv * self.bias_t))
    }
}

/// An error of the reference field, correlated in time: a first-order Gauss–Markov
/// process per inertial axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldError {
    /// 1σ per axis, T.
    pub sigma_t: f64,
    /// Correlation time, s.
    pub tau_s: f64,
}

/// One reading for [`calibrate_with_field_error`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// Time, s.
    pub t: f64,
    /// The reading, body axes, T.
    pub b: V3,
    /// The reference field at the same instant, inertial axes, T.
    pub h: V3,
}

/// Why a calibration could not be made.
#[derive(Debug, Clone, PartialEq)]
pub enum TwostepError {
    /// Fewer readings than parameters (or than the conditioning needs).
    TooFewReadings(usize),
    /// The readings do not span enough directions to separate the parameters (the
    /// normal matrix is singular): turn the spacecraft through more attitudes.
    Unobservable,
    /// A reading or reference was not finite.
    NonFinite,
}

impl std::fmt::Display for TwostepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TwostepError::TooFewReadings(n) => {
                write!(
                    f,
                    "{n} readings: at least 30 are needed for nine parameters"
                )
            }
            TwostepError::Unobservable => f.write_str(
                "the readings do not span enough field directions to separate bias, scale and \
                 non-orthogonality (fly a manoeuvre or a longer arc)",
            ),
            TwostepError::NonFinite => f.write_str("a reading or reference is not finite"),
        }
    }
}

/// `D` from its six parameters.
fn d_of(p: &V9) -> M3 {
    let mut d = M3::zeros();
    for (k, &(i, j)) in SYM.iter().enumerate() {
        d[(i, j)] = p[3 + k];
        d[(j, i)] = p[3 + k];
    }
    d
}

/// Calibrate from readings `b` (T, body axes) and the reference field magnitudes `h`
/// (T) at the same instants, the readings' white noise `sigma_t` per axis.
pub fn calibrate(b: &[V3], h: &[f64], sigma_t: f64) -> Result<MagCalibration, TwostepError> {
    let n = b.len().min(h.len());
    if n < 30 {
        return Err(TwostepError::TooFewReadings(n));
    }
    if !(b.iter().all(|v| v.iter().all(|c| c.is_finite())) && h.iter().all(|x| x.is_finite())) {
        return Err(TwostepError::NonFinite);
    }
    let mut p = linear_start(&b[..n], &h[..n], sigma_t)?;
    let mut info = M9::zeros();
    for _ in 0..20 {
        let (jtj, jtr) = normal(&p, &b[..n], &h[..n], sigma_t);
        let step = jtj.try_inverse().ok_or(TwostepError::Unobservable)? * jtr;
        p -= step;
        info = jtj;
        if step.norm() < 1e-12 {
            break;
        }
    }
    let cov = info.try_inverse().ok_or(TwostepError::Unobservable)?;
    let d = d_of(&p);
    let bias = V3::new(p[0], p[1], p[2]);
    let m = M3::identity() + d;
    let res2: f64 = (0..n)
        .map(|k| ((m * b[k] - bias).norm() - h[k]).powi(2))
        .sum();
    Ok(MagCalibration {
        bias_t: bias,
        d,
        bias_sigma_t: V3::new(cov[(0, 0)].sqrt(), cov[(1, 1)].sqrt(), cov[(2, 2)].sqrt()),
        d_sigma: std::array::from_fn(|k| cov[(3 + k, 3 + k)].sqrt()),
        n,
        residual_rms_t: (res2 / n as f64).sqrt(),
    })
}

/// [`calibrate`], its covariance also carrying a reference-field error correlated in
/// time (module docs). The readings in time order.
pub fn calibrate_with_field_error(
    readings: &[Reading],
    sigma_t: f64,
    field: FieldError,
) -> Result<MagCalibration, TwostepError> {
    let b: Vec<V3> = readings.iter().map(|r| r.b).collect();
    let h: Vec<f64> = readings.iter().map(|r| r.h.norm()).collect();
    let mut cal = calibrate(&b, &h, sigma_t)?;
    if !(field.sigma_t > 0.0 && field.tau_s > 0.0) {
        return Ok(cal);
    }
    let p = params(&cal);
    let (jtj, _) = normal(&p, &b, &h, sigma_t);
    let inv = jtj.try_inverse().ok_or(TwostepError::Unobservable)?;
    let mut sum = M9::zeros();
    let mut u = nalgebra::SMatrix::<f64, 9, 3>::zeros();
    let mut prev: Option<(f64, nalgebra::SMatrix<f64, 9, 3>)> = None;
    for (k, r) in readings.iter().enumerate() {
        let (j, w) = jacobian(&p, &b[k], sigma_t);
        let a = j * (r.h.transpose() * w);
        if let Some((t0, a0)) = prev {
            u = (u + a0) * (-(r.t - t0).abs() / field.tau_s).exp();
        }
        sum += a * a.transpose() + a * u.transpose() + u * a.transpose();
        prev = Some((r.t, a));
    }
    let cov = inv + inv * sum * inv * (4.0 * field.sigma_t * field.sigma_t);
    cal.bias_sigma_t = V3::new(cov[(0, 0)].sqrt(), cov[(1, 1)].sqrt(), cov[(2, 2)].sqrt());
    cal.d_sigma = std::array::from_fn(|k| cov[(3 + k, 3 + k)].sqrt());
    Ok(cal)
}

/// The nine parameters of a calibration.
fn params(cal: &MagCalibration) -> V9 {
    let mut p = V9::zeros();
    for i in 0..3 {
        p[i] = cal.bias_t[i];
    }
    for (k, &(i, j)) in SYM.iter().enumerate() {
        p[3 + k] = cal.d[(i, j)];
    }
    p
}

/// Step 1: weighted linear least squares of `z = −Bᵀ E B + 2 Bᵀ c − |b|²` in
/// `(c, E, |b|²)`, then `D = √(I + E) − I` and `b = (I + D)⁻¹ c`.
fn linear_start(b: &[V3], h: &[f64], sigma_t: f64) -> Result<V9, TwostepError> {
    type M10 = nalgebra::SMatrix<f64, 10, 10>;
    type V10 = nalgebra::SVector<f64, 10>;
    let (mut ata, mut atz) = (M10::zeros(), V10::zeros());
    for (bk, hk) in b.iter().zip(h) {
        let w = 1.0 / (4.0 * sigma_t * sigma_t * hk * hk).max(1e-30);
        let mut a = V10::zeros();
        for i in 0..3 {
            a[i] = 2.0 * bk[i];
        }
        for (k, &(i, j)) in SYM.iter().enumerate() {
            let f = if i == j { 1.0 } else { 2.0 };
            a[3 + k] = -f * bk[i] * bk[j];
        }
        a[9] = -1.0;
        let z = bk.norm_squared() - hk * hk;
        ata += a * a.transpose() * w;
        atz += a * (z * w);
    }
    let x = ata.try_inverse().ok_or(TwostepError::Unobservable)? * atz;
    let mut e = M3::zeros();
    for (k, &(i, j)) in SYM.iter().enumerate() {
        e[(i, j)] = x[3 + k];
        e[(j, i)] = x[3 + k];
    }
    // D = √(I + E) − I by the symmetric eigen-decomposition (I + E is near I).
    let eig = (M3::identity() + e).symmetric_eigen();
    if eig.eigenvalues.iter().any(|l| *l <= 0.0) {
        return Err(TwostepError::Unobservable);
    }
    let root = eig.eigenvectors
        * M3::from_diagonal(&eig.eigenvalues.map(f64::sqrt))
        * eig.eigenvectors.transpose();
    let d = root - M3::identity();
    let bias = root.try_inverse().ok_or(TwostepError::Unobservable)? * V3::new(x[0], x[1], x[2]);
    let mut p = V9::zeros();
    p[0] = bias.x;
    p[1] = bias.y;
    p[2] = bias.z;
    for (k, &(i, j)) in SYM.iter().enumerate() {
        p[3 + k] = d[(i, j)];
    }
    Ok(p)
}

/// Gauss–Newton's `(JᵀWJ, JᵀWr)` for `r_k = |(I + D) B_k − b|² − |H_k|²`.
fn normal(p: &V9, b: &[V3], h: &[f64], sigma_t: f64) -> (M9, V9) {
    let m = M3::identity() + d_of(p);
    let bias = V3::new(p[0], p[1], p[2]);
    let (mut jtj, mut jtr) = (M9::zeros(), V9::zeros());
    for (bk, hk) in b.iter().zip(h) {
        let (j, w) = jacobian(p, bk, sigma_t);
        let r = (m * bk - bias).norm_squared() - hk * hk;
        jtj += j * j.transpose() * w;
        jtr += j * (r * w);
    }
    (jtj, jtr)
}

/// `∂r/∂p` of one reading and its white-noise weight `1/(4 σ² |u|²)`, `u = (I + D) B − b`.
fn jacobian(p: &V9, bk: &V3, sigma_t: f64) -> (V9, f64) {
    let m = M3::identity() + d_of(p);
    let u = m * bk - V3::new(p[0], p[1], p[2]);
    let w = 1.0 / (4.0 * sigma_t * sigma_t * u.norm_squared()).max(1e-30);
    let mut j = V9::zeros();
    for i in 0..3 {
        j[i] = -2.0 * u[i];
    }
    for (k, &(i, l)) in SYM.iter().enumerate() {
        // ∂u/∂D_il = e_i B_l + e_l B_i (once when i = l).
        j[3 + k] = if i == l {
            2.0 * u[i] * bk[i]
        } else {
            2.0 * (u[i] * bk[l] + u[l] * bk[i])
        };
    }
    (j, w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng, rngs::StdRng};
    use rand_distr::StandardNormal;

    /// Readings of a 20–50 µT field over many attitudes with a known calibration.
    fn readings(seed: u64, n: usize, sigma: f64) -> (Vec<V3>, Vec<f64>, M3, V3) {
        let mut rng = StdRng::seed_from_u64(seed);
        let d = M3::new(
            0.02, 0.003, -0.002, 0.003, -0.015, 0.001, -0.002, 0.001, 0.01,
        );
        let bias = V3::new(4e-7, -2.5e-7, 1e-7);
        let inv = (M3::identity() + d).try_inverse().unwrap();
        let mut bs = Vec::new();
        let mut hs = Vec::new();
        for k in 0..n {
            let mut dir = V3::new(
                rng.sample(StandardNormal),
                rng.sample(StandardNormal),
                rng.sample(StandardNormal),
            );
            dir /= dir.norm();
            let mag = 20e-6 + 30e-6 * (k as f64 / n as f64);
            let hk = dir * mag;
            let noise = V3::new(
                rng.sample::<f64, _>(StandardNormal),
                rng.sample(StandardNormal),
                rng.sample(StandardNormal),
            ) * sigma;
            bs.push(inv * (hk + bias + noise));
            hs.push(mag);
        }
        (bs, hs, d, bias)
    }

    #[test]
    fn twostep_recovers_bias_scale_and_non_orthogonality_within_their_sigma() {
        // Over 20 noise draws each parameter is inside 3σ in at least 18.
        let sigma = 1.25e-7;
        let mut inside = [0usize; 9];
        for seed in 0..20 {
            let (b, h, d, bias) = readings(seed, 2000, sigma);
            let c = calibrate(&b, &h, sigma).unwrap();
            for i in 0..3 {
                inside[i] += usize::from((c.bias_t[i] - bias[i]).abs() < 3.0 * c.bias_sigma_t[i]);
            }
            for (k, &(i, j)) in SYM.iter().enumerate() {
                inside[3 + k] += usize::from((c.d[(i, j)] - d[(i, j)]).abs() < 3.0 * c.d_sigma[k]);
            }
            // The residual is the noise: σ per axis projects to σ along the field.
            assert!(
                (c.residual_rms_t / sigma - 1.0).abs() < 0.1,
                "{}",
                c.residual_rms_t
            );
        }
        assert!(inside.iter().all(|&k| k >= 18), "{inside:?}");
    }

    #[test]
    fn a_correction_turns_the_readings_back_into_the_field() {
        let (b, h, _, _) = readings(3, 500, 1e-9);
        let c = calibrate(&b, &h, 1e-9).unwrap();
        let (m, b0) = c.correction().unwrap();
        for (bk, hk) in b.iter().zip(&h) {
            // Left: the 1 nT noise itself (at most about 4σ over 500 readings).
            assert!(((m * (bk - b0)).norm() - hk).abs() < 5e-9);
        }
    }

    #[test]
    fn too_few_or_one_direction_is_refused() {
        let (b, h, _, _) = readings(4, 20, 1e-7);
        assert_eq!(
            calibrate(&b, &h, 1e-7),
            Err(TwostepError::TooFewReadings(20))
        );
        let same = vec![V3::new(3e-5, 0.0, 0.0); 100];
        assert!(calibrate(&same, &[3e-5; 100], 1e-7).is_err());
    }

    /// Readings along a 95-minute orbit of a tumbling body: the inertial field turns
    /// once per orbit (a dipole seen from a polar orbit), the body once every 400 s
    /// about a tilted axis, and the reference misses a Gauss–Markov field error of
    /// `field` per axis.
    fn orbit_readings(seed: u64, field: FieldError, sigma: f64) -> (Vec<Reading>, M3, V3) {
        let mut rng = StdRng::seed_from_u64(seed);
        let mut n3 = |s: f64| {
            V3::new(
                rng.sample::<f64, _>(StandardNormal),
                rng.sample(StandardNormal),
                rng.sample(StandardNormal),
            ) * s
        };
        let d = M3::new(
            0.02, 0.003, -0.002, 0.003, -0.015, 0.001, -0.002, 0.001, 0.01,
        );
        let bias = V3::new(4e-7, -2.5e-7, 1e-7);
        let inv = (M3::identity() + d).try_inverse().unwrap();
        let dt = 2.0;
        let phi = (-dt / field.tau_s).exp();
        let mut delta = n3(field.sigma_t);
        let axis = nalgebra::Unit::new_normalize(V3::new(0.3, -0.5, 0.8));
        let mut out = Vec::new();
        for k in 0..2840 {
            let t = k as f64 * dt;
            let u = 2.0 * std::f64::consts::PI * t / 5677.0;
            // A dipole's field along a polar orbit: 2 sin u radial, cos u along track.
            let h = (V3::new(u.cos(), 0.0, u.sin()) * 2.0 * u.sin()
                + V3::new(-u.sin(), 0.0, u.cos()) * u.cos())
                * 2.5e-5;
            let a =
                nalgebra::Rotation3::from_axis_angle(&axis, t * 2.0 * std::f64::consts::PI / 400.0);
            let body = a * (h + delta);
            out.push(Reading {
                t,
                b: inv * (body + bias + n3(sigma)),
                h,
            });
            delta = delta * phi + n3(field.sigma_t * (1.0 - phi * phi).sqrt());
        }
        (out, d, bias)
    }

    #[test]
    fn a_correlated_field_error_is_in_the_bias_sigma() {
        // 60 nT per axis over 30 min (the `realistic` external field) against 125 nT of
        // white noise at 0.5 Hz. Over 60 draws, the mean of ((b̂ − b)/σ)² over the three
        // bias axes (180 values; a χ²(180)/180 variable, 95 % in 0.80–1.21 when σ is
        // right) is near 1 with the field error in σ; with white weights alone the
        // covariance is far too small.
        let (sigma, field) = (
            1.25e-7,
            FieldError {
                sigma_t: 6e-8,
                tau_s: 1800.0,
            },
        );
        let (mut with, mut white) = (0.0, 0.0);
        let draws = 60;
        for seed in 0..draws {
            let (r, _, bias) = orbit_readings(seed, field, sigma);
            let c = calibrate_with_field_error(&r, sigma, field).unwrap();
            let b: Vec<V3> = r.iter().map(|x| x.b).collect();
            let h: Vec<f64> = r.iter().map(|x| x.h.norm()).collect();
            let w = calibrate(&b, &h, sigma).unwrap();
            assert_eq!(w.bias_t, c.bias_t);
            for i in 0..3 {
                let e = c.bias_t[i] - bias[i];
                with += (e / c.bias_sigma_t[i]).powi(2) / (3 * draws) as f64;
                white += (e / w.bias_sigma_t[i]).powi(2) / (3 * draws) as f64;
            }
        }
        println!("mean squared bias error in σ: {with:.3} with the field error, {white:.1} white");
        assert!((0.75..1.3).contains(&with), "{with}");
        assert!(white > 3.0, "{white}");
    }
}
