//! Shared test support: an f64 truth generator and an f64 reference MEKF, both
//! written here independently of the f32 filter under test.
#![allow(dead_code)]

pub mod reference;
pub mod truth;

use nalgebra::{Matrix3, Vector3, Vector4};

/// f64 quaternion, scalar last.
pub type Q64 = Vector4<f64>;
/// f64 3-vector.
pub type V3 = Vector3<f64>;
/// f64 3×3 matrix.
pub type M3 = Matrix3<f64>;

/// `[v×]`.
pub fn skew(v: &V3) -> M3 {
    M3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// `p ⊗ q` in the ordering where `A(p ⊗ q) = A(p) A(q)`, written out as the 4×4
/// matrix `[p⊗]` of Markley & Crassidis eq. 2.85 (a different route from the f32
/// filter's cross-product form).
pub fn qmul(p: &Q64, q: &Q64) -> Q64 {
    let (p1, p2, p3, p4) = (p[0], p[1], p[2], p[3]);
    let m = nalgebra::Matrix4::new(
        p4, p3, -p2, p1, //
        -p3, p4, p1, p2, //
        p2, -p1, p4, p3, //
        -p1, -p2, -p3, p4,
    );
    m * q
}

/// Conjugate.
pub fn qinv(q: &Q64) -> Q64 {
    Q64::new(-q[0], -q[1], -q[2], q[3])
}

/// Attitude matrix from the element-wise formula (Markley & Crassidis eq. 2.125).
pub fn dcm(q: &Q64) -> M3 {
    let (a, b, c, d) = (q[0], q[1], q[2], q[3]);
    M3::new(
        a * a - b * b - c * c + d * d,
        2.0 * (a * b + c * d),
        2.0 * (a * c - b * d),
        2.0 * (a * b - c * d),
        -a * a + b * b - c * c + d * d,
        2.0 * (b * c + a * d),
        2.0 * (a * c + b * d),
        2.0 * (b * c - a * d),
        -a * a - b * b + c * c + d * d,
    )
}

/// Rotation by `|phi|` about `phi`: `[sin(|φ|/2) φ̂, cos(|φ|/2)]`.
pub fn qexp(phi: &V3) -> Q64 {
    let a = phi.norm();
    if a < 1e-12 {
        return Q64::new(0.5 * phi.x, 0.5 * phi.y, 0.5 * phi.z, 1.0).normalize();
    }
    let s = (0.5 * a).sin() / a;
    Q64::new(phi.x * s, phi.y * s, phi.z * s, (0.5 * a).cos())
}

/// Attitude error `2·vec(q_true ⊗ q_est⁻¹)` with the scalar part made ≥ 0, rad.
pub fn att_error(q_true: &Q64, q_est: &Q64) -> V3 {
    let d = qmul(q_true, &qinv(q_est));
    let s = if d[3] < 0.0 { -2.0 } else { 2.0 };
    V3::new(d[0], d[1], d[2]) * s
}

/// Seconds to the filter's µs time stamp.
pub fn us(t: f64) -> u64 {
    ekf_core::time::us_from_secs(t).expect("non-negative time")
}

/// f32 array to f64 quaternion.
pub fn q64(a: [f32; 4]) -> Q64 {
    Q64::new(a[0] as f64, a[1] as f64, a[2] as f64, a[3] as f64)
}

/// f64 quaternion to f32 array.
pub fn q32(q: &Q64) -> [f32; 4] {
    [q[0] as f32, q[1] as f32, q[2] as f32, q[3] as f32]
}

/// f64 vector to f32 array.
pub fn v32(v: &V3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// `R_y(a)` of docs/conventions.md, a in degrees.
pub fn rot_y(a_deg: f64) -> M3 {
    let a = a_deg.to_radians();
    M3::new(a.cos(), 0.0, -a.sin(), 0.0, 1.0, 0.0, a.sin(), 0.0, a.cos())
}

/// The two-sided 95 % band of `χ²(n)/n` from the Wilson–Hilferty approximation
/// (within 1 % of the exact quantiles for n ≥ 30). For the mean NEES of N runs of an
/// m-dimensional state the band is `m · chi2_mean_band(N·m)`.
pub fn chi2_mean_band(n: f64) -> (f64, f64) {
    let z = 1.959_964;
    let f = |sign: f64| {
        let c = 2.0 / (9.0 * n);
        (1.0 - c + sign * z * c.sqrt()).powi(3)
    };
    (f(-1.0), f(1.0))
}

/// A filter for `cfg` with P₀ of `sig_att` rad and `sig_bias` rad/s, started with errors
/// drawn from that P₀ (q̂ = exp(−δ) ⊗ q so that δθ(0) = δ) at the truth's t = 0.
pub fn start_from_p0(
    truth: &mut truth::Truth,
    mut cfg: ekf_core::FilterConfig,
    sig_att: f64,
    sig_bias: f64,
) -> ekf_core::Mekf {
    cfg.initial_sigma.attitude_rad = sig_att as f32;
    cfg.initial_sigma.bias_rad_s = sig_bias as f32;
    let mut f = ekf_core::Mekf::new(cfg).unwrap();
    let da = truth.randn3() * sig_att;
    let db = truth.randn3() * sig_bias;
    let bias0 = truth.cfg.bias0;
    f.init(q32(&qmul(&qexp(&(-da)), &truth.q())), v32(&(bias0 - db)), 0)
        .unwrap();
    f
}

/// The 6-state NEES of the filter (body-axis attitude error, bias error) against a
/// truth sample.
pub fn nees(f: &ekf_core::Mekf, s: &truth::Sample) -> f64 {
    let e = f.estimate().unwrap();
    let p = nalgebra::Matrix6::from_fn(|i, j| f.covariance().unwrap()[i][j] as f64);
    let att = att_error(&s.q, &q64(e.q_eci_to_body));
    let b = s.bias - V3::from(e.gyro_bias_rad_s.map(f64::from));
    let dx = nalgebra::Vector6::new(att.x, att.y, att.z, b.x, b.y, b.z);
    (dx.transpose() * p.try_inverse().unwrap() * dx)[(0, 0)]
}

/// Star-tracker solutions of a truth run, imaged every `every` steps and delivered
/// `late` steps after, tagged with the image time.
pub struct LateStars {
    every: usize,
    late: usize,
    pending: std::collections::VecDeque<(usize, ekf_core::StarMeasurement)>,
}

impl LateStars {
    /// Images every `every` steps, each delivered `late` steps after it is taken.
    pub fn new(every: usize, late: usize) -> LateStars {
        LateStars {
            every,
            late,
            pending: std::collections::VecDeque::new(),
        }
    }

    /// Step `k` with its truth sample: take an image if one is due, and return the
    /// solutions delivered at this step.
    pub fn step(&mut self, k: usize, s: &truth::Sample) -> Vec<ekf_core::StarMeasurement> {
        if k.is_multiple_of(self.every) {
            self.pending.push_back((
                k + self.late,
                ekf_core::StarMeasurement {
                    q_eci_to_tracker: q32(&s.star),
                    t_us: us(s.t),
                },
            ));
        }
        let mut out = Vec::new();
        while self.pending.front().is_some_and(|(due, _)| *due == k) {
            if let Some((_, m)) = self.pending.pop_front() {
                out.push(m);
            }
        }
        out
    }
}
