//! f64 vectors and quaternions for the truth models (the conventions of docs/conventions.md: scalar last,
//! `q` maps ECI to body, `A(p ⊗ q) = A(p) A(q)`).

pub use nalgebra::{Matrix3 as M3g, Vector3 as V3g};

/// 3-vector.
pub type V3 = nalgebra::Vector3<f64>;
/// 3×3 matrix.
pub type M3 = nalgebra::Matrix3<f64>;
/// Quaternion `[q1, q2, q3, q4]`, scalar last.
pub type Q = nalgebra::Vector4<f64>;

/// `[v×]`.
pub fn skew(v: &V3) -> M3 {
    M3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// `p ⊗ q = [p4 q + q4 p − p × q ; p4 q4 − p·q]`.
pub fn qmul(p: &Q, q: &Q) -> Q {
    let pv = V3::new(p[0], p[1], p[2]);
    let qv = V3::new(q[0], q[1], q[2]);
    let v = qv * p[3] + pv * q[3] - pv.cross(&qv);
    Q::new(v.x, v.y, v.z, p[3] * q[3] - pv.dot(&qv))
}

/// Conjugate.
pub fn qconj(q: &Q) -> Q {
    Q::new(-q[0], -q[1], -q[2], q[3])
}

/// Identity.
pub fn qid() -> Q {
    Q::new(0.0, 0.0, 0.0, 1.0)
}

/// `A(q) = (q4² − |e|²) I + 2 e eᵀ − 2 q4 [e×]`.
pub fn dcm(q: &Q) -> M3 {
    let e = V3::new(q[0], q[1], q[2]);
    M3::identity() * (q[3] * q[3] - e.norm_squared()) + e * e.transpose() * 2.0
        - skew(&e) * (2.0 * q[3])
}

/// Quaternion of a rotation vector φ (rotation of the frame by |φ| about φ̂).
pub fn qexp(phi: &V3) -> Q {
    let a = phi.norm();
    let (s, c) = ((0.5 * a).sin(), (0.5 * a).cos());
    let k = if a < 1e-9 { 0.5 } else { s / a };
    Q::new(phi.x * k, phi.y * k, phi.z * k, c)
}

/// Attitude error `2·vec(q_true ⊗ q_est⁻¹)`, scalar part made ≥ 0, rad.
pub fn att_error(q_true: &Q, q_est: &Q) -> V3 {
    let d = qmul(q_true, &qconj(q_est));
    let s = if d[3] < 0.0 { -2.0 } else { 2.0 };
    V3::new(d[0], d[1], d[2]) * s
}

/// Quaternion of an attitude matrix in this convention (Shepperd).
pub fn dcm_to_q(a: &M3) -> Q {
    let tr = a.trace();
    let c = [
        1.0 + 2.0 * a[(0, 0)] - tr,
        1.0 + 2.0 * a[(1, 1)] - tr,
        1.0 + 2.0 * a[(2, 2)] - tr,
        1.0 + tr,
    ];
    let i = (0..4).max_by(|&x, &y| c[x].total_cmp(&c[y])).unwrap_or(3);
    let s = c[i].max(0.0).sqrt();
    let d23 = a[(1, 2)] - a[(2, 1)];
    let d31 = a[(2, 0)] - a[(0, 2)];
    let d12 = a[(0, 1)] - a[(1, 0)];
    let s12 = a[(0, 1)] + a[(1, 0)];
    let s13 = a[(0, 2)] + a[(2, 0)];
    let s23 = a[(1, 2)] + a[(2, 1)];
    let h = 2.0 * s;
    let q = match i {
        0 => Q::new(0.5 * s, s12 / h, s13 / h, d23 / h),
        1 => Q::new(s12 / h, 0.5 * s, s23 / h, d31 / h),
        2 => Q::new(s13 / h, s23 / h, 0.5 * s, d12 / h),
        _ => Q::new(d23 / h, d31 / h, d12 / h, 0.5 * s),
    };
    let q = q.normalize();
    if q[3] < 0.0 { -q } else { q }
}

/// Frame rotation about x by `a` rad.
pub fn r1(a: f64) -> M3 {
    let (s, c) = a.sin_cos();
    M3::new(1.0, 0.0, 0.0, 0.0, c, s, 0.0, -s, c)
}

/// Frame rotation about y by `a` rad (the `R_y` of docs/conventions.md).
pub fn r2(a: f64) -> M3 {
    let (s, c) = a.sin_cos();
    M3::new(c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c)
}

/// Frame rotation about z by `a` rad.
pub fn r3(a: f64) -> M3 {
    let (s, c) = a.sin_cos();
    M3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Slerp between unit quaternions (shortest path), `t` ∈ [0, 1].
pub fn slerp(a: &Q, b: &Q, t: f64) -> Q {
    let mut b = *b;
    let mut d = a.dot(&b);
    if d < 0.0 {
        b = -b;
        d = -d;
    }
    if d > 0.9995 {
        return (a + (b - a) * t).normalize();
    }
    let th = d.acos();
    ((a * ((1.0 - t) * th).sin() + b * (t * th).sin()) / th.sin()).normalize()
}
