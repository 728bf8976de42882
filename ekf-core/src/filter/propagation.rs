//! Propagation: the quaternion by the gyro's increment, the error covariance by
//! `Φ = [[I, Φ₁₂], [0, I]]` and the step's process noise (docs/filter.md).

use super::*;

impl<const H: usize> Mekf<H> {
    /// Propagate to the sample's time stamp `t_us` with the gyro sample `gyro_rad_s`
    /// (body frame, rad/s, bias included), held over `(t_prev, t_us]`: quaternion,
    /// covariance and clock (thesis eq. 4.9–4.16 in the ECI-axis error form above).
    ///
    /// A refused sample (`Err`) changes nothing but [`Health::refused_samples`]; the
    /// next good sample covers the whole interval since the last accepted one. A gap
    /// longer than [`FilterConfig::max_dt_s`] is not integrated: the clock jumps to
    /// `t_us` and the recovery path runs ([`RecoveryCause::TimeGap`]).
    pub fn propagate(&mut self, gyro_rad_s: [f32; 3], t_us: u64) -> Result<(), FilterError> {
        let Some(st) = self.state.as_mut() else {
            return Err(FilterError::NotInitialised);
        };
        let verdict = if !gyro_rad_s.iter().all(|c| c.is_finite()) {
            Err(FilterError::NonFinite)
        } else if gyro_rad_s
            .iter()
            .any(|c| libm::fabsf(*c) > self.cfg.max_rate_rad_s)
        {
            Err(FilterError::RateOutOfRange)
        } else if t_us <= st.t_us {
            Err(FilterError::BadTimeStep)
        } else {
            Ok(t_us - st.t_us)
        };
        let dt_us = match verdict {
            Ok(d) => d,
            Err(e) => {
                self.health.refused_samples = self.health.refused_samples.wrapping_add(1);
                return Err(e);
            }
        };
        let gyro = Vec3::from(gyro_rad_s);
        if dt_us > self.max_dt_us {
            st.t_us = t_us;
            st.last_gyro = gyro;
            self.history.clear();
            recover(
                st,
                &mut self.cal,
                &self.cfg,
                &mut self.health,
                RecoveryCause::TimeGap,
            );
            return Ok(());
        }
        // dt_us ≤ max_dt_us, far below 2³²: a single-precision conversion.
        let dt = dt_us as u32 as f32 * 1e-6;
        let omega = self.cal.correct(&(gyro - st.bias));
        let dq = propagate::increment(&omega, dt);
        let q1 = renormalise(&dq.mul(&st.q));
        let a1 = q1.attitude_matrix();
        // F = Δt Āᵀ = −Φ₁₂.
        let half = 0.5 * dt;
        let f = Mat3::from_fn(|i, j| half * (st.att[(j, i)] + a1[(j, i)]));
        let g = self.cfg.gyro;
        let (sv2, su2) = (
            g.arw_rad_sqrt_s * g.arw_rad_sqrt_s,
            g.rrw_rad_s_sqrt_s * g.rrw_rad_s_sqrt_s,
        );
        let q11 = sv2 * dt + su2 * dt * dt * dt / 3.0;
        let q22 = su2 * dt;
        let k12 = 0.5 * su2 * dt;
        propagate_cov(&mut st.p, &f, q11, k12, q22);
        for i in 0..self.corr.n {
            // Cov(δx, c) ← Φ Cov(δx, c) e^{−Δt/τ}.
            let phi = decay(dt * self.corr.inv_tau[i]);
            for k in 0..2 {
                let xb = st.x.b[i][k];
                st.x.a[i][k] = (st.x.a[i][k] - f * xb) * phi;
                st.x.b[i][k] = xb * phi;
            }
        }
        if self.cal.on() {
            let w_u = self.cal.jacobian_rate(&omega, dt, g.arw_rad_sqrt_s);
            self.cal
                .propagate((&mut st.p, &mut st.x), &self.corr, (&f, &w_u, dt));
        }
        let held = ceiling(
            &mut st.p,
            (&mut st.x, &mut self.cal),
            self.corr.n,
            &self.cfg.p_ceiling,
        );
        if held > 0 {
            st.t_settled_us = t_us;
        }
        self.health.ceilings_applied += held;
        st.q = q1.canonical();
        st.att = a1;
        st.t_us = t_us;
        st.last_gyro = gyro;
        st.tol_us = dt_us / 4;
        if self.history.is_full() {
            self.history.pop_front();
        }
        // Not full after the pop above.
        let _ = self.history.push_back(Step {
            gyro: gyro_rad_s,
            dt_us: u32::try_from(dt_us).unwrap_or(u32::MAX),
        });
        self.health.propagations = self.health.propagations.wrapping_add(1);
        if !cov_finite(&st.p) {
            recover(
                st,
                &mut self.cal,
                &self.cfg,
                &mut self.health,
                RecoveryCause::NonFinite,
            );
        }
        Ok(())
    }
}

/// `P ← Φ P Φᵀ + Q` with `Φ = [[I, −F], [0, I]]`, `Q₁₂ = −k₁₂ F`, upper triangles only.
///
/// With `T = F P_ββ` and `M = F (P_αβ − ½T)ᵀ`:
/// `P_αα ← P_αα − M − Mᵀ + q₁₁ I` (`= P_αα − F P_αβᵀ − P_αβ Fᵀ + F P_ββ Fᵀ + q₁₁ I`),
/// `P_αβ ← P_αβ − T − k₁₂ F`, `P_ββ ← P_ββ + q₂₂ I`.
pub(super) fn propagate_cov(p: &mut Cov, f: &Mat3, q11: f32, k12: f32, q22: f32) {
    let t = f * p.c;
    let y = p.b - t * 0.5;
    let m = f * y.transpose();
    for i in 0..3 {
        for j in i..3 {
            let v = p.a[(i, j)] - m[(i, j)] - m[(j, i)];
            p.a[(i, j)] = v;
            p.a[(j, i)] = v;
        }
        p.a[(i, i)] += q11;
        p.c[(i, i)] += q22;
    }
    p.b -= t + f * k12;
}
