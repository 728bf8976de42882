//! The star tracker's update: the Gibbs residual and its 3-dof kernel.

use super::*;

impl<const H: usize> Mekf<H> {
    /// The star solution as ECI → body.
    pub(super) fn star_body(&self, m: &StarMeasurement) -> Result<Quat, FilterError> {
        let q = Quat::from_array(m.q_eci_to_tracker);
        if !q.is_finite() {
            return Err(FilterError::NonFinite);
        }
        let q = q.normalized().ok_or(FilterError::ZeroLength)?;
        Ok(self.q_mount.inverse().mul(&q))
    }

    pub(super) fn fuse_star(
        &mut self,
        m: &StarMeasurement,
        dx: &mut [f32; 6],
        dx_nonzero: bool,
    ) -> Result<FusionStatus, FilterError> {
        let st = self.state.as_ref().ok_or(FilterError::NotInitialised)?;
        let q_b = self.star_body(m)?;
        let age_us = self.age_us(st, m.t_us)?;
        let win = if age_us > 0 {
            Some(self.window(st, age_us)?)
        } else {
            None
        };
        let q_b = match &win {
            Some(w) => w.delta.mul(&q_b),
            None => q_b,
        };
        // δq = q̂⁻¹ ⊗ q_meas (ECI-axis error); Gibbs residual.
        let d = st.q.inverse().mul(&q_b).canonical();
        if d.w < 0.05 {
            return Err(FilterError::Unlinearisable);
        }
        let nu0 = d.v * (2.0 / d.w);
        // R in ECI axes.
        let s = self.cfg.star.sigma_rad;
        let r = if self.star_isotropic {
            Mat3::identity() * (s[0] * s[0])
        } else {
            // Tracker attitude at the epoch: C A(q̂_m), A(q̂_m) = A(Δ)ᵀ A(q̂).
            let c = mat3_from_rows(&self.cfg.star.dcm_body_to_tracker);
            let a_m = match &win {
                Some(w) => w.a_delta.transpose() * st.att,
                None => st.att,
            };
            let g = c * a_m;
            sym_from_fn(|i, j| (0..3).map(|k| g[(k, i)] * s[k] * s[k] * g[(k, j)]).sum())
        };
        let hb = win.as_ref().map(|w| w.w);
        let mut innov = nu0;
        if dx_nonzero {
            let (da, db) = split(dx);
            innov -= da;
            if let Some(hb) = &hb {
                innov -= hb * db;
            }
        }
        let gate = self.gate3;
        let st = self.state.as_mut().ok_or(FilterError::NotInitialised)?;
        let n = self.corr.n;
        let rows = Rows::Star(hb.as_ref());
        let out = fuse(
            (st, &mut self.cal, &mut self.fusions),
            (&self.cfg, win.as_ref(), rows, n),
            dx,
            |p, x, g, e| {
                let r = e.map_or(r, |e| r + e);
                star_kernel(p, (x, n, g), hb.as_ref(), &r, &innov, gate)
            },
        )?;
        Ok(FusionStatus {
            sensor: SensorId::Star,
            outcome: out.outcome(gate),
            dof: 3,
            innov: innov.into(),
            innov_var: out.s_diag,
            nis: out.nis,
            age_s: win.as_ref().map_or(0.0, |w| w.age_s),
            tangent_axis: 0,
        })
    }
}

/// The star-tracker update, `H = [I, H_β]`, on the (windowed) covariance `p`.
///
/// In the coordinates `z = [δα + H_β δβ, δβ]` the tracker sees `H = [I 0]`; there
/// `P_zz⁺ = M P_zz`, `P_zβ⁺ = M P_zβ` with `M = R S⁻¹`, `P_ββ⁺ = P_ββ − P_zβᵀ S⁻¹ P_zβ`,
/// and the correction is `[innov − R S⁻¹ innov, P_zβᵀ S⁻¹ innov]`; then back to δx.
pub(super) fn star_kernel(
    p: &mut Cov,
    (x, n, gain): (&mut Consider, usize, Option<&mut Option<Gain>>),
    hb: Option<&Mat3>,
    r: &Mat3,
    innov: &Vec3,
    gate: f32,
) -> Result<KernelOut, FilterError> {
    let (az, bz) = match hb {
        Some(hb) => {
            let hc = hb * p.c;
            let bz = p.b + hc;
            let az = sym_from_fn(|i, j| {
                p.a[(i, j)]
                    + hb.row(i).dot(&p.b.row(j))
                    + p.b.row(i).dot(&hb.row(j))
                    + hc.row(i).dot(&hb.row(j))
            });
            (az, bz)
        }
        None => (p.a, p.b),
    };
    let s = az + r;
    let s_inv = spd_inverse3(&s).ok_or(FilterError::Numerical)?;
    let w = s_inv * innov;
    let nis = innov.dot(&w);
    if !nis.is_finite() {
        return Err(FilterError::Numerical);
    }
    let s_diag = [s[(0, 0)], s[(1, 1)], s[(2, 2)]];
    if nis > gate {
        return Ok(KernelOut {
            nis,
            s_diag,
            correction: None,
        });
    }
    if let Some(g) = gain {
        *g = Some(Gain { s_inv, w });
    }
    let m = r * s_inv;
    let az_new = sym_from_fn(|i, j| m.row(i).dot(&az.column(j).transpose()));
    let bz_new = m * bz;
    let g = s_inv * bz;
    let c_new = sym_from_fn(|i, j| p.c[(i, j)] - bz.column(i).dot(&g.column(j)));
    let dz_a = innov - r * w;
    let dz_b = bz.transpose() * w;
    // Cov(δx, c) ← Cov(δx, c) − P Hᵀ S⁻¹ u with u = H Cov(δx, c), in the same z
    // coordinates: z-part M u, bias part − gᵀ u.
    for i in 0..n {
        for k in 0..2 {
            let u = match hb {
                Some(hb) => x.a[i][k] + hb * x.b[i][k],
                None => x.a[i][k],
            };
            let xb = x.b[i][k] - g.tr_mul(&u);
            let za = m * u;
            x.a[i][k] = match hb {
                Some(hb) => za - hb * xb,
                None => za,
            };
            x.b[i][k] = xb;
        }
    }
    let (a_new, b_new, da) = match hb {
        Some(hb) => {
            let b_new = bz_new - hb * c_new;
            let hc = hb * c_new;
            let a_new = sym_from_fn(|i, j| {
                az_new[(i, j)] - hb.row(i).dot(&bz_new.row(j)) - bz_new.row(i).dot(&hb.row(j))
                    + hc.row(i).dot(&hb.row(j))
            });
            (a_new, b_new, dz_a - hb * dz_b)
        }
        None => (az_new, bz_new, dz_a),
    };
    p.a = a_new;
    p.b = b_new;
    p.c = c_new;
    Ok(KernelOut {
        nis,
        s_diag,
        correction: Some([da.x, da.y, da.z, dz_b.x, dz_b.y, dz_b.z]),
    })
}
