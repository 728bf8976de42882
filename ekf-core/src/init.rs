//! Attitude from vector pairs: TRIAD for two, QUEST for two or more (Markley &
//! Crassidis §5.2–5.3), and the covariance of the QUEST attitude ([`quest_covariance`]).
//!
//! Each pair is a unit direction measured in the body frame `b` and the same
//! direction in ECI `r`; the result `q` makes `A(q) r ≈ b`.

use crate::FilterError;
use crate::math::{Mat3, Vec3, normalize3};
use crate::quat::Quat;

/// Below this `|b₁ × b₂|` (sine of the angle between the two directions, ≈ 0.6°) the
/// pair is taken as parallel.
const MIN_SINE: f32 = 0.01;

/// TRIAD: the first pair is matched exactly, the second only fixes the rotation
/// about it, so give the more accurate sensor first.
pub fn triad(b1: &Vec3, r1: &Vec3, b2: &Vec3, r2: &Vec3) -> Result<Quat, FilterError> {
    let frame = |v1: &Vec3, v2: &Vec3| -> Result<Mat3, FilterError> {
        let t1 = normalize3(v1).ok_or(FilterError::ZeroLength)?;
        let v2 = normalize3(v2).ok_or(FilterError::ZeroLength)?;
        let c = t1.cross(&v2);
        if c.norm() < MIN_SINE {
            return Err(FilterError::DegenerateGeometry);
        }
        let t2 = c.normalize();
        let t3 = t1.cross(&t2);
        Ok(Mat3::from_columns(&[t1, t2, t3]))
    };
    let mb = frame(b1, b2)?;
    let mr = frame(r1, r2)?;
    Quat::from_attitude_matrix(&(mb * mr.transpose())).ok_or(FilterError::Numerical)
}

/// One weighted pair for [`quest`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WeightedPair {
    /// Direction in the body frame.
    pub b: Vec3,
    /// Direction in ECI.
    pub r: Vec3,
    /// Weight, e.g. `1/σ²` (only ratios matter).
    pub weight: f32,
}

/// QUEST: the quaternion that minimises Wahba's loss `Σ aᵢ |bᵢ − A rᵢ|²`, as the
/// eigenvector of Davenport's `K = [[S − σI, z], [zᵀ, σ]]` for its largest eigenvalue
/// (`B = Σ aᵢ bᵢ rᵢᵀ`, `S = B + Bᵀ`, `σ = tr B`, `z = Σ aᵢ bᵢ × rᵢ`).
///
/// The eigenvalue comes from Newton's method on `det(K − λI)` started at `Σ aᵢ`; the
/// eigenvector is the largest column of `adj(K − λI)`, which is proportional to
/// `q qᵀ` and so needs none of the classic Gibbs-vector sequential rotations.
pub fn quest(pairs: &[WeightedPair]) -> Result<Quat, FilterError> {
    if pairs.len() < 2 {
        return Err(FilterError::TooFewMeasurements);
    }
    let mut b = Mat3::zeros();
    let mut z = Vec3::zeros();
    let mut total = 0.0;
    for p in pairs {
        if !(p.weight.is_finite() && p.weight > 0.0) {
            return Err(FilterError::NonFinite);
        }
        total += p.weight;
    }
    for p in pairs {
        let bb = normalize3(&p.b).ok_or(FilterError::ZeroLength)?;
        let rr = normalize3(&p.r).ok_or(FilterError::ZeroLength)?;
        let a = p.weight / total;
        b += bb * rr.transpose() * a;
        z += bb.cross(&rr) * a;
    }
    observable(pairs)?;
    let sigma = b.trace();
    let s = b + b.transpose();
    let mut k = nalgebra::Matrix4::<f32>::zeros();
    k.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(s - Mat3::identity() * sigma));
    k.fixed_view_mut::<3, 1>(0, 3).copy_from(&z);
    k.fixed_view_mut::<1, 3>(3, 0).copy_from(&z.transpose());
    k[(3, 3)] = sigma;

    // λmax ≤ Σ aᵢ = 1; Newton from above converges monotonically for this polynomial.
    let mut lambda = 1.0f32;
    for _ in 0..20 {
        let m = k - nalgebra::Matrix4::identity() * lambda;
        let adj = adjugate4(&m);
        let f = m.determinant();
        let df = -adj.trace();
        if df == 0.0 || !df.is_finite() {
            break;
        }
        let step = f / df;
        lambda -= step;
        if libm::fabsf(step) < 1e-7 {
            break;
        }
    }
    let adj = adjugate4(&(k - nalgebra::Matrix4::identity() * lambda));
    let mut best = 0;
    for i in 1..4 {
        if adj.column(i).norm_squared() > adj.column(best).norm_squared() {
            best = i;
        }
    }
    let c = adj.column(best);
    let scale = c.norm();
    // A near-zero adjugate means λmax is (nearly) repeated: the directions do not fix
    // the attitude (all parallel).
    if !(scale.is_finite() && scale > 1e-9) {
        return Err(FilterError::DegenerateGeometry);
    }
    Quat::from_array([c[0], c[1], c[2], c[3]])
        .normalized()
        .map(|q| q.canonical())
        .ok_or(FilterError::Numerical)
}

/// The covariance of the attitude `q` that [`quest`] found from `pairs`, whose weights
/// are here taken as `1/σᵢ²` (rad⁻²) of each body direction's error: Shuster's
/// `P = (Σ σᵢ⁻² (I − b̂ᵢ b̂ᵢᵀ))⁻¹` with `b̂ᵢ = A(q) rᵢ` (Shuster & Oh 1981; Markley &
/// Crassidis §5.5), the Fisher information of the maximum-likelihood attitude under
/// errors isotropic about each direction. The error is the body-frame rotation vector
/// of [`Quat::error_from`] (true from estimated), rad². `DegenerateGeometry` when the
/// pairs leave a rotation unobserved (one direction, or all parallel).
pub fn quest_covariance(pairs: &[WeightedPair], q: &Quat) -> Result<Mat3, FilterError> {
    let a = q.attitude_matrix();
    let mut info = Mat3::zeros();
    for p in pairs {
        if !(p.weight.is_finite() && p.weight > 0.0) {
            return Err(FilterError::NonFinite);
        }
        let r = normalize3(&p.r).ok_or(FilterError::ZeroLength)?;
        let b = a * r;
        info += (Mat3::identity() - b * b.transpose()) * p.weight;
    }
    // One direction leaves a rank-2 information that rounding can make barely
    // positive definite: the geometry is tested as QUEST tests it, not by the inverse.
    observable(pairs)?;
    crate::math::spd_inverse3(&info).ok_or(FilterError::DegenerateGeometry)
}

/// The same geometry test as TRIAD: some pair of body directions must be more than
/// ~0.6° apart, or a rotation is left unobserved.
fn observable(pairs: &[WeightedPair]) -> Result<(), FilterError> {
    let mut widest = 0.0f32;
    for (i, p) in pairs.iter().enumerate() {
        for q in &pairs[i + 1..] {
            if let (Some(u), Some(v)) = (normalize3(&p.b), normalize3(&q.b)) {
                widest = widest.max(u.cross(&v).norm());
            }
        }
    }
    if widest < MIN_SINE {
        return Err(FilterError::DegenerateGeometry);
    }
    Ok(())
}

/// The adjugate (transposed cofactor matrix) of a 4×4 matrix.
fn adjugate4(m: &nalgebra::Matrix4<f32>) -> nalgebra::Matrix4<f32> {
    let mut adj = nalgebra::Matrix4::zeros();
    for i in 0..4 {
        for j in 0..4 {
            let mut minor = Mat3::zeros();
            let mut r = 0;
            for a in 0..4 {
                if a == i {
                    continue;
                }
                let mut c = 0;
                for bcol in 0..4 {
                    if bcol == j {
                        continue;
                    }
                    minor[(r, c)] = m[(a, bcol)];
                    c += 1;
                }
                r += 1;
            }
            let sign = if (i + j) % 2 == 0 { 1.0 } else { -1.0 };
            adj[(j, i)] = sign * minor.determinant();
        }
    }
    adj
}
