//! A vector sensor's update (sun sensor, magnetometer): the tangent-plane residual,
//! its 2-dof kernel with the second-order noise term, and the consider states.

use super::*;

impl<const H: usize> Mekf<H> {
    pub(super) fn sensor(&self, slot: u8) -> Result<(&[[f32; 3]; 3], f32), FilterError> {
        match self.cfg.vector_sensors.get(usize::from(slot)) {
            Some(Some(c)) => Ok((&c.dcm_body_to_sensor, c.sigma_rad)),
            _ => Err(FilterError::UnknownSensor { slot }),
        }
    }

    pub(super) fn fuse_vector(
        &mut self,
        m: &VectorMeasurement,
        dx: &mut [f32; 6],
        dx_nonzero: bool,
    ) -> Result<FusionStatus, FilterError> {
        let st = self.state.as_ref().ok_or(FilterError::NotInitialised)?;
        let (mount, sigma_cfg) = self.sensor(m.slot)?;
        let sigma = match m.sigma_rad {
            None => sigma_cfg,
            Some(s) if s.is_finite() && s > 0.0 => s,
            Some(_) => return Err(FilterError::BadSigma),
        };
        let b_s = normalize3(&finite3(&m.dir_sensor)?).ok_or(FilterError::ZeroLength)?;
        let r = normalize3(&finite3(&m.ref_eci)?).ok_or(FilterError::ZeroLength)?;
        let age_us = self.age_us(st, m.t_us)?;
        let win = if age_us > 0 {
            Some(self.window(st, age_us)?)
        } else {
            None
        };
        // A sensor-frame vector in ECI at the measurement's epoch: A_mᵀ Mᵀ v with
        // A_mᵀ = A(q̂)ᵀ A(Δ); for the reading and for its consider columns.
        let aligned = self.aligned & (1 << m.slot) != 0;
        let to_eci = |v: &Vec3| {
            let body = if aligned {
                *v
            } else {
                mounted_to_body(mount, v)
            };
            let body = match &win {
                Some(w) => w.a_delta * body,
                None => body,
            };
            st.att.tr_mul(&body)
        };
        let b_i = to_eci(&b_s);
        let c = r.dot(&b_i);
        if c < -0.995 {
            return Err(FilterError::Unlinearisable);
        }
        let nu = (b_i - r * c) * (2.0 / (1.0 + c));
        // Tangent basis t₁ = r × e_k, t₂ = r × t₁, both of length L.
        let slot = usize::from(m.slot);
        let k = tangent_axis(&r, self.tangent_axis.get(slot).copied().unwrap_or(u8::MAX));
        // t₁ = r × e_k picks two components of r: no arithmetic.
        let t1 = match k {
            0 => Vec3::new(0.0, r.z, -r.y),
            1 => Vec3::new(-r.z, 0.0, r.x),
            _ => Vec3::new(r.y, -r.x, 0.0),
        };
        let t2 = r.cross(&t1);
        let l2 = 1.0 - r[k] * r[k];
        // H rows: t₁ × r = e_k − r r_k, t₂ × r = t₁.
        let mut h1 = r * (-r[k]);
        h1[k] += 1.0;
        let h = [h1, t1];
        let hb = win
            .as_ref()
            .map(|w| [w.w.transpose() * h[0], w.w.transpose() * h[1]]);
        let mut innov = [t1.dot(&nu), t2.dot(&nu)];
        if dx_nonzero {
            let (da, db) = split(dx);
            for j in 0..2 {
                innov[j] -= h[j].dot(&da);
                if let Some(hb) = &hb {
                    innov[j] -= hb[j].dot(&db);
                }
            }
        }
        let own = self.corr.of(m.slot).map(|index| {
            // d_k = A_mᵀ Mᵀ e_k.
            let d = core::array::from_fn(|k| {
                let mut e = Vec3::zeros();
                e[k] = 1.0;
                to_eci(&e)
            });
            OwnError {
                index,
                d,
                var: self.corr.var[index],
            }
        });
        let st = self.state.as_mut().ok_or(FilterError::NotInitialised)?;
        // R = σ² L² + ¼ tr P_αα (tr P_αα − rᵀ P_αα r) L²; the kernel has the last
        // factor as h₁ᵀ P_αα h₁ + h₂ᵀ P_αα h₂ (the rows are orthogonal, of length L,
        // and perpendicular to r).
        let tr = st.p.a[(0, 0)] + st.p.a[(1, 1)] + st.p.a[(2, 2)];
        let r_var = TangentNoise {
            white: sigma * sigma * l2,
            lin: 0.25 * tr,
        };
        let gate = self.gate2;
        let n = self.corr.n;
        let rows = Rows::Vector(&h, hb.as_ref(), own.as_ref());
        let out = fuse(
            (st, &mut self.cal, &mut self.fusions),
            (&self.cfg, win.as_ref(), rows, n),
            dx,
            |p, x, g, e| {
                vector_kernel(
                    p,
                    (x, n, own.as_ref(), g),
                    &h,
                    hb.as_ref(),
                    late_noise(r_var, &h, e),
                    &innov,
                    gate,
                )
            },
        )?;
        let inv_l = rsqrt_near_one(l2);
        if let Some(last) = self.tangent_axis.get_mut(slot) {
            *last = k as u8;
        }
        Ok(FusionStatus {
            sensor: SensorId::Vector(m.slot),
            outcome: out.outcome(gate),
            dof: 2,
            innov: [innov[0] * inv_l, innov[1] * inv_l, 0.0],
            innov_var: [
                out.s_diag[0] * inv_l * inv_l,
                out.s_diag[1] * inv_l * inv_l,
                0.0,
            ],
            nis: out.nis,
            age_s: win.as_ref().map_or(0.0, |w| w.age_s),
            tangent_axis: k as u8,
        })
    }
}

/// A late vector measurement's noise with its window's `E` (ECI axes,
/// [`super::late::WindowNoise`]): `S` gains `H_α E H_αᵀ`, taken as the mean of its two
/// diagonal terms on both (the rows are orthogonal and of one length, and `E` is close
/// to a multiple of I), so that `R` stays isotropic in the tangent plane.
fn late_noise(r: TangentNoise, h: &[Vec3; 2], e: Option<&Mat3>) -> TangentNoise {
    match e {
        Some(e) => TangentNoise {
            white: r.white + 0.5 * (h[0].dot(&(e * h[0])) + h[1].dot(&(e * h[1]))),
            lin: r.lin,
        },
        None => r,
    }
}

/// The ECI axis `e_k` of a vector sensor's tangent basis: the axis the sensor used
/// last while `r_k² ≤ ⅔` (so `L² = 1 − r_k² ≥ ⅓`, `r` at least 35° from it),
/// otherwise the axis least aligned with `r` (`r_k² ≤ ⅓`). The update does not depend on the basis — `R` is isotropic
/// in the tangent plane and both rows have length `L` — but the reported innovation
/// components do, and without the hysteresis a slowly turning reference flips them
/// each time two of its components cross.
fn tangent_axis(r: &Vec3, last: u8) -> usize {
    let k = usize::from(last);
    if k < 3 && r[k] * r[k] <= 2.0 / 3.0 {
        return k;
    }
    let (x, y, z) = (libm::fabsf(r.x), libm::fabsf(r.y), libm::fabsf(r.z));
    if x <= y && x <= z {
        0
    } else if y <= z {
        1
    } else {
        2
    }
}

/// The vector-sensor update: two rows `H_j = [h_j, hb_j]`, `R = r_var I₂`; a rank-2
/// symmetric downdate `P ← P − K S Kᵀ = P − K Uᵀ`.
/// A vector sensor's measurement variance per tangent axis: `white + lin (h₁ᵀ P_αα h₁ +
/// h₂ᵀ P_αα h₂)`.
#[derive(Clone, Copy)]
pub(super) struct TangentNoise {
    pub(super) white: f32,
    pub(super) lin: f32,
}

pub(super) fn vector_kernel(
    p: &mut Cov,
    (x, n, own, gain): (
        &mut Consider,
        usize,
        Option<&OwnError>,
        Option<&mut Option<Gain>>,
    ),
    h: &[Vec3; 2],
    hb: Option<&[Vec3; 2]>,
    noise: TangentNoise,
    innov: &[f32; 2],
    gate: f32,
) -> Result<KernelOut, FilterError> {
    // U = P Hᵀ, split into its attitude and bias rows.
    let mut ua = [p.a * h[0], p.a * h[1]];
    let moved = (h[0].dot(&ua[0]) + h[1].dot(&ua[1])).max(0.0);
    let r_var = noise.white + noise.lin * moved;
    let mut ub = [p.b.tr_mul(&h[0]), p.b.tr_mul(&h[1])];
    if let Some(hb) = hb {
        for j in 0..2 {
            ua[j] += p.b * hb[j];
            ub[j] += p.c * hb[j];
        }
    }
    // Consider states: H_c (this sensor's own columns, `hc[j][k] = h_j · d_k`) and
    // U_c = Cov(c, δx) H_xᵀ + Cov(c) H_cᵀ, `uc[i][k][j]`, both from the old
    // cross-covariance; then U_x gains Cov(δx, c) H_cᵀ.
    let mut uc = [[[0.0f32; 2]; 2]; MAX_CORRELATED];
    for i in 0..n {
        for k in 0..2 {
            for j in 0..2 {
                let mut v = x.a[i][k].dot(&h[j]);
                if let Some(hb) = hb {
                    v += x.b[i][k].dot(&hb[j]);
                }
                uc[i][k][j] = v;
            }
        }
    }
    let hc = own.map(|o| {
        let hc: [[f32; 2]; 2] =
            core::array::from_fn(|j| core::array::from_fn(|k| h[j].dot(&o.d[k])));
        for j in 0..2 {
            for k in 0..2 {
                ua[j] += x.a[o.index][k] * hc[j][k];
                ub[j] += x.b[o.index][k] * hc[j][k];
                uc[o.index][k][j] += o.var * hc[j][k];
            }
        }
        hc
    });
    let mut s = [[0.0f32; 2]; 2];
    for i in 0..2 {
        for j in i..2 {
            let mut v = h[i].dot(&ua[j]);
            if let Some(hb) = hb {
                v += hb[i].dot(&ub[j]);
            }
            if let (Some(o), Some(hc)) = (own, &hc) {
                v += hc[i][0] * uc[o.index][0][j] + hc[i][1] * uc[o.index][1][j];
            }
            s[i][j] = v;
        }
    }
    s[0][0] += r_var;
    s[1][1] += r_var;
    s[1][0] = s[0][1];
    let det = s[0][0] * s[1][1] - s[0][1] * s[0][1];
    if !(s[0][0] > 0.0 && det > 0.0 && det.is_finite()) {
        return Err(FilterError::Numerical);
    }
    let inv_det = 1.0 / det;
    let si = [
        [s[1][1] * inv_det, -s[0][1] * inv_det],
        [-s[0][1] * inv_det, s[0][0] * inv_det],
    ];
    let w = [
        si[0][0] * innov[0] + si[0][1] * innov[1],
        si[1][0] * innov[0] + si[1][1] * innov[1],
    ];
    let nis = innov[0] * w[0] + innov[1] * w[1];
    let s_diag = [s[0][0], s[1][1], 0.0];
    if !nis.is_finite() {
        return Err(FilterError::Numerical);
    }
    if nis > gate {
        return Ok(KernelOut {
            nis,
            s_diag,
            correction: None,
        });
    }
    if let Some(g) = gain {
        *g = Some(Gain {
            s_inv: Mat3::new(
                si[0][0], si[0][1], 0.0, si[1][0], si[1][1], 0.0, 0.0, 0.0, 0.0,
            ),
            w: Vec3::new(w[0], w[1], 0.0),
        });
    }
    // K = U S⁻¹.
    let ka = [
        ua[0] * si[0][0] + ua[1] * si[1][0],
        ua[0] * si[0][1] + ua[1] * si[1][1],
    ];
    let kb = [
        ub[0] * si[0][0] + ub[1] * si[1][0],
        ub[0] * si[0][1] + ub[1] * si[1][1],
    ];
    let da = ua[0] * w[0] + ua[1] * w[1];
    let db = ub[0] * w[0] + ub[1] * w[1];
    for i in 0..3 {
        for j in i..3 {
            let va = ka[0][i] * ua[0][j] + ka[1][i] * ua[1][j];
            let vc = kb[0][i] * ub[0][j] + kb[1][i] * ub[1][j];
            p.a[(i, j)] -= va;
            p.c[(i, j)] -= vc;
            if i != j {
                p.a[(j, i)] = p.a[(i, j)];
                p.c[(j, i)] = p.c[(i, j)];
            }
        }
        for j in 0..3 {
            p.b[(i, j)] -= ka[0][i] * ub[0][j] + ka[1][i] * ub[1][j];
        }
    }
    // Cov(δx, c) ← Cov(δx, c) − K U_cᵀ.
    for i in 0..n {
        for k in 0..2 {
            let [u0, u1] = uc[i][k];
            x.a[i][k] -= ka[0] * u0 + ka[1] * u1;
            x.b[i][k] -= kb[0] * u0 + kb[1] * u1;
        }
    }
    Ok(KernelOut {
        nis,
        s_diag,
        correction: Some([da.x, da.y, da.z, db.x, db.y, db.z]),
    })
}

/// `Mᵀ b`: a sensor-frame direction in the body frame.
pub(super) fn mounted_to_body(m: &[[f32; 3]; 3], b: &Vec3) -> Vec3 {
    Vec3::new(
        m[0][0] * b.x + m[1][0] * b.y + m[2][0] * b.z,
        m[0][1] * b.x + m[1][1] * b.y + m[2][1] * b.z,
        m[0][2] * b.x + m[1][2] * b.y + m[2][2] * b.z,
    )
}
