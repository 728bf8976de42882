//! Quaternion algebra in the convention of docs/conventions.md (Markley & Crassidis 2014, §2.9):
//! scalar last, `q` rotates ECI into the body frame, and `⊗` is ordered so that
//! `A(p ⊗ q) = A(p) A(q)`.

use crate::math::{Mat3, Vec3, normalize3};

/// A rotation quaternion `[q1, q2, q3, q4] = [e·sin(θ/2), cos(θ/2)]`, scalar last.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quat {
    /// Vector part `q₁:₃`.
    pub v: Vec3,
    /// Scalar part `q4`.
    pub w: f32,
}

impl Quat {
    /// The identity rotation.
    pub const IDENTITY: Quat = Quat {
        v: Vec3::new(0.0, 0.0, 0.0),
        w: 1.0,
    };

    /// From `[q1, q2, q3, q4]` (scalar last). No normalisation.
    #[must_use]
    pub fn from_array(a: [f32; 4]) -> Quat {
        Quat {
            v: Vec3::new(a[0], a[1], a[2]),
            w: a[3],
        }
    }

    /// As `[q1, q2, q3, q4]` (scalar last).
    #[must_use]
    pub fn to_array(&self) -> [f32; 4] {
        [self.v.x, self.v.y, self.v.z, self.w]
    }

    /// `self ⊗ q = [p4 q + q4 p − p × q ; p4 q4 − p·q]` (Markley & Crassidis eq. 2.82b),
    /// so that `A(self ⊗ q) = A(self) A(q)`.
    #[must_use]
    pub fn mul(&self, q: &Quat) -> Quat {
        Quat {
            v: q.v * self.w + self.v * q.w - self.v.cross(&q.v),
            w: self.w * q.w - self.v.dot(&q.v),
        }
    }

    /// The inverse of a unit quaternion (its conjugate).
    #[must_use]
    pub fn inverse(&self) -> Quat {
        Quat {
            v: -self.v,
            w: self.w,
        }
    }

    /// True when all four components are finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.w.is_finite() && self.v.iter().all(|c| c.is_finite())
    }

    /// The unit quaternion along `self`, or `None` for a zero or non-finite input.
    /// As [`crate::math::normalize3`]: `|q|²` in (1e-36, 1e36) is scaled by its
    /// reciprocal root at once; anything else is divided by its largest component
    /// first, so no finite input overflows.
    #[must_use]
    pub fn normalized(&self) -> Option<Quat> {
        let n2 = self.v.norm_squared() + self.w * self.w;
        if n2 > 1e-36 && n2 < 1e36 {
            let k = crate::math::rsqrt_normal(n2);
            return Some(Quat {
                v: self.v * k,
                w: self.w * k,
            });
        }
        self.normalized_scaled()
    }

    /// [`Quat::normalized`] for inputs near the ends of the f32 range.
    #[inline(never)]
    fn normalized_scaled(&self) -> Option<Quat> {
        if !self.is_finite() {
            return None;
        }
        let mut m = libm::fabsf(self.w);
        for c in self.v.iter() {
            let a = libm::fabsf(*c);
            if a > m {
                m = a;
            }
        }
        if m == 0.0 {
            return None;
        }
        let (v, w) = (self.v / m, self.w / m);
        let k = 1.0 / crate::math::sqrt(v.norm_squared() + w * w);
        Some(Quat { v: v * k, w: w * k })
    }

    /// The same rotation with the scalar part made non-negative.
    #[must_use]
    pub fn canonical(&self) -> Quat {
        if self.w < 0.0 {
            Quat {
                v: -self.v,
                w: -self.w,
            }
        } else {
            *self
        }
    }

    /// Attitude matrix `A(q) = (q4² − |q₁:₃|²) I + 2 q₁:₃ q₁:₃ᵀ − 2 q4 [q₁:₃×]` (docs/conventions.md),
    /// mapping ECI vectors into the body frame.
    #[must_use]
    pub fn attitude_matrix(&self) -> Mat3 {
        // The same expression written out element by element (no temporaries).
        let (x, y, z, w) = (self.v.x, self.v.y, self.v.z, self.w);
        let (x2, y2, z2) = (x + x, y + y, z + z);
        let (xx, yy, zz) = (x * x2, y * y2, z * z2);
        let (xy, xz, yz) = (x * y2, x * z2, y * z2);
        let (wx, wy, wz) = (w * x2, w * y2, w * z2);
        let d = w * w - x * x - y * y - z * z;
        Mat3::new(
            d + xx,
            xy + wz,
            xz - wy,
            xy - wz,
            d + yy,
            yz + wx,
            xz + wy,
            yz - wx,
            d + zz,
        )
    }

    /// `Ξ(q)₁:₃ δα = (q4 I + [q₁:₃×]) δα` and `Ξ(q)₄ δα = −q₁:₃ · δα`: the quaternion
    /// change `½ Ξ(q) δα` for a small body-frame rotation `δα` (Markley & Crassidis
    /// eq. 6.27).
    #[must_use]
    pub fn xi_mul(&self, a: &Vec3) -> Quat {
        Quat {
            v: a * self.w + self.v.cross(a),
            w: -self.v.dot(a),
        }
    }

    /// The rotation by angle `|phi|` about `phi/|phi|`: `[sin(|φ|/2) φ̂, cos(|φ|/2)]`.
    /// For `q_true = from_rotation_vector(δθ) ⊗ q̂`, `A(q_true) ≈ (I − [δθ×]) A(q̂)`.
    #[must_use]
    pub fn from_rotation_vector(phi: &Vec3) -> Quat {
        let angle = phi.norm();
        let half = 0.5 * angle;
        // sin(θ/2)/θ, by series below 1e-3 rad where the quotient loses digits.
        let k = if angle < 1e-3 {
            0.5 - angle * angle / 48.0
        } else {
            libm::sinf(half) / angle
        };
        Quat {
            v: phi * k,
            w: libm::cosf(half),
        }
    }

    /// Attitude error `δθ = 2·vec(self ⊗ other⁻¹)`, sign chosen so the scalar part is
    /// non-negative (docs/conventions.md). Small-angle rotation vector in the body frame.
    #[must_use]
    pub fn error_from(&self, other: &Quat) -> Vec3 {
        self.mul(&other.inverse()).canonical().v * 2.0
    }

    /// Twice the Gibbs vector of `self ⊗ other⁻¹`: `2·vec(δq)/δq4`. To first order it
    /// equals [`Quat::error_from`]; it is the residual that the filter's reset
    /// `normalise(q + ½ Ξ(q) δα)` undoes exactly, whatever the angle. `None` when the
    /// two rotations differ by more than ~174° (`δq4 < 0.05`).
    #[must_use]
    pub fn gibbs_error_from(&self, other: &Quat) -> Option<Vec3> {
        let d = self.mul(&other.inverse()).canonical();
        if d.w < 0.05 {
            None
        } else {
            Some(d.v * (2.0 / d.w))
        }
    }

    /// The quaternion of a direction-cosine matrix `A` in this convention (Shepperd's
    /// method: the largest of the four squared components is extracted first). `None`
    /// if the matrix is not finite or is far from a rotation.
    #[must_use]
    pub fn from_attitude_matrix(a: &Mat3) -> Option<Quat> {
        if !a.iter().all(|c| c.is_finite()) {
            return None;
        }
        let tr = a.trace();
        let (a11, a22, a33) = (a[(0, 0)], a[(1, 1)], a[(2, 2)]);
        // 4·qi² for each component.
        let c = [
            1.0 + 2.0 * a11 - tr,
            1.0 + 2.0 * a22 - tr,
            1.0 + 2.0 * a33 - tr,
            1.0 + tr,
        ];
        let mut i = 0;
        for j in 1..4 {
            if c[j] > c[i] {
                i = j;
            }
        }
        if c[i] <= 0.0 {
            return None;
        }
        let s = libm::sqrtf(c[i]); // 2·|q_i|
        let d23 = a[(1, 2)] - a[(2, 1)]; // 4 q1 q4
        let d31 = a[(2, 0)] - a[(0, 2)]; // 4 q2 q4
        let d12 = a[(0, 1)] - a[(1, 0)]; // 4 q3 q4
        let s12 = a[(0, 1)] + a[(1, 0)]; // 4 q1 q2
        let s13 = a[(0, 2)] + a[(2, 0)]; // 4 q1 q3
        let s23 = a[(1, 2)] + a[(2, 1)]; // 4 q2 q3
        let q = match i {
            0 => [0.5 * s, s12 / (2.0 * s), s13 / (2.0 * s), d23 / (2.0 * s)],
            1 => [s12 / (2.0 * s), 0.5 * s, s23 / (2.0 * s), d31 / (2.0 * s)],
            2 => [s13 / (2.0 * s), s23 / (2.0 * s), 0.5 * s, d12 / (2.0 * s)],
            _ => [d23 / (2.0 * s), d31 / (2.0 * s), d12 / (2.0 * s), 0.5 * s],
        };
        Quat::from_array(q).normalized().map(|q| q.canonical())
    }
}

/// Rotate `b` by `A(q)`: `A(q) b`.
#[must_use]
pub fn rotate(q: &Quat, b: &Vec3) -> Vec3 {
    q.attitude_matrix() * b
}

/// Normalise a 3-vector robustly (see [`normalize3`]); re-exported for callers.
#[must_use]
pub fn unit(v: &Vec3) -> Option<Vec3> {
    normalize3(v)
}
