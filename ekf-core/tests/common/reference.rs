//! An f64 reference MEKF written plainly: full matrices, full Joseph form, direct
//! trigonometric transition matrix — none of the f32 filter's block shortcuts.
//!
//! A sensor with a correlated error (`ekf_core::CorrelatedError`) adds two consider
//! states, the error's rotations about the sensor's x and y axes, appended to the
//! state as a Gauss–Markov process (`e^{−Δt/τ}` by `exp`). The Schmidt update is
//! written here as the Joseph form with the consider rows of the gain set to zero:
//! the covariance of any gain, so nothing of the f32 filter's cross-covariance
//! bookkeeping is shared.
//!
//! With `ekf_core::GyroCalibrationConfig` (and `N` = [`N_CAL`]) nine more states
//! follow at [`CAL`]: the terms of `N` in `ω̂ = (I − N̂)(ω̃ − β̂)`, random constants.
//! The body-frame rate error is `δω = −δβ − U(ω̂) δn`, so their transition block is
//! `Φ_αn = Φ_αβ U(ω̂)` (the same integral as the bias's, with `U` held over the step;
//! `U` built from the components of `ω̂` whose low-pass stands above its noise, as the
//! filter does);
//! no measurement sees them directly.

use super::{M3, Q64, V3, dcm, skew};
use nalgebra::{Matrix4, SMatrix, SVector};

/// State size: 6 error states and room for two correlated sensors' consider states
/// (unused ones keep zero covariance and zero columns, so they change nothing).
pub const N6: usize = 10;
/// With the nine gyro-calibration states after them.
pub const N_CAL: usize = 19;
/// First index of the gyro-calibration states.
pub const CAL: usize = 10;

/// A measurement for the reference filter.
#[derive(Clone, Copy, Debug)]
pub enum RefMeas {
    /// Star-tracker quaternion.
    Star(Q64),
    /// Vector sensor: sensor-frame direction, ECI reference, mounting, σ (rad), slot.
    Vector(V3, V3, M3, f64, u8),
}

/// The reference filter.
pub struct RefMekf<const N: usize = N6> {
    pub q: Q64,
    pub bias: V3,
    /// `N̂` by `ekf_core::GYRO_CAL_TERMS` (zero without the states).
    pub n: [f64; 9],
    /// Gyro-calibration states carried as consider states.
    pub cal_consider: bool,
    /// 6 error states, then two consider states per correlated sensor, then the gyro
    /// calibration when `N` = [`N_CAL`].
    pub p: SMatrix<f64, N, N>,
    /// Per correlated sensor: its slot, σ² (rad²) and τ (s), in slot order.
    pub consider: Vec<(u8, f64, f64)>,
    pub arw: f64,
    pub rrw: f64,
    /// The low-passed corrected rate that decides which components `U` takes.
    pub w_smooth: V3,
    pub star_sigma: f64,
    /// χ² gates: 3 dof (star tracker), 2 dof (vector sensors).
    pub gate3: f64,
    pub gate2: f64,
}

impl<const N: usize> RefMekf<N> {
    /// Start at `q`, `bias` with diagonal P₀, noise figures and gate from the same
    /// configuration the f32 filter is given (widened to f64).
    pub fn new(q: Q64, bias: V3, cfg: &ekf_core::FilterConfig) -> RefMekf<N> {
        let (sig_att, sig_bias) = (
            cfg.initial_sigma.attitude_rad as f64,
            cfg.initial_sigma.bias_rad_s as f64,
        );
        let consider: Vec<(u8, f64, f64)> = cfg
            .vector_sensors
            .iter()
            .enumerate()
            .filter_map(|(slot, s)| {
                s.and_then(|s| s.correlated)
                    .map(|e| (slot as u8, (e.sigma_rad as f64).powi(2), e.tau_s as f64))
            })
            .collect();
        assert!(consider.len() <= 2, "at most two correlated sensors");
        let mut p = SMatrix::<f64, N, N>::zeros();
        for i in 0..3 {
            p[(i, i)] = sig_att * sig_att;
            p[(i + 3, i + 3)] = sig_bias * sig_bias;
        }
        let cal = cfg.gyro_calibration;
        if let Some(c) = cal {
            assert_eq!(N, N_CAL, "gyro calibration needs RefMekf::<N_CAL>");
            for j in 0..9 {
                let s = if j < 3 {
                    c.scale_sigma
                } else {
                    c.misalignment_sigma_rad
                };
                p[(CAL + j, CAL + j)] = f64::from(s).powi(2);
            }
        }
        for (c, (_, var, _)) in consider.iter().enumerate() {
            p[(6 + 2 * c, 6 + 2 * c)] = *var;
            p[(7 + 2 * c, 7 + 2 * c)] = *var;
        }
        RefMekf {
            q: q.normalize(),
            bias,
            n: [0.0; 9],
            cal_consider: cal.is_some_and(|c| c.consider),
            p,
            consider,
            arw: cfg.gyro.arw_rad_sqrt_s as f64,
            rrw: cfg.gyro.rrw_rad_s_sqrt_s as f64,
            w_smooth: V3::zeros(),
            star_sigma: cfg.star.sigma_rad[0] as f64,
            gate3: ekf_core::chi2_quantile(3, cfg.gate_probability as f64),
            gate2: ekf_core::chi2_quantile(2, cfg.gate_probability as f64),
        }
    }

    /// `N̂` as a matrix.
    pub fn n_matrix(&self) -> M3 {
        let mut m = M3::zeros();
        for (v, &(r, c)) in self.n.iter().zip(ekf_core::GYRO_CAL_TERMS.iter()) {
            m[(r, c)] = *v;
        }
        m
    }

    /// Propagate over `dt` with the gyro sample.
    pub fn propagate(&mut self, gyro: &V3, dt: f64) {
        let w = (M3::identity() - self.n_matrix()) * (gyro - self.bias);
        let wn = w.norm();
        let wx = skew(&w);
        let i3 = M3::identity();
        let (phi11, phi12) = if wn * dt < 1e-9 {
            (i3 - wx * dt, -i3 * dt + wx * (dt * dt / 2.0))
        } else {
            let th = wn * dt;
            (
                i3 - wx * (th.sin() / wn) + wx * wx * ((1.0 - th.cos()) / (wn * wn)),
                wx * ((1.0 - th.cos()) / (wn * wn))
                    - i3 * dt
                    - wx * wx * ((th - th.sin()) / (wn * wn * wn)),
            )
        };
        let mut phi = SMatrix::<f64, N, N>::identity();
        phi.fixed_view_mut::<3, 3>(0, 0).copy_from(&phi11);
        phi.fixed_view_mut::<3, 3>(0, 3).copy_from(&phi12);
        if N == N_CAL {
            // Φ_αn = Φ_αβ U(ω_u): column j is Φ_αβ e_r ω_u,c, where ω_u keeps the
            // components of ω̂ whose low-pass stands above its own noise.
            let tau = f64::from(ekf_core::RATE_SMOOTHING_S);
            self.w_smooth += (w - self.w_smooth) * (dt / (tau + dt));
            let limit = f64::from(ekf_core::RATE_THRESHOLD_SIGMAS) * self.arw / (2.0 * tau).sqrt();
            let w_u = V3::from_fn(|i, _| {
                if self.w_smooth[i].abs() > limit {
                    w[i]
                } else {
                    0.0
                }
            });
            for (j, &(r, c)) in ekf_core::GYRO_CAL_TERMS.iter().enumerate() {
                let col = phi12.column(r) * w_u[c];
                phi.fixed_view_mut::<3, 1>(0, CAL + j).copy_from(&col);
            }
        }
        let (sv2, su2) = (self.arw * self.arw, self.rrw * self.rrw);
        let mut q = SMatrix::<f64, N, N>::zeros();
        for i in 0..3 {
            q[(i, i)] = sv2 * dt + su2 * dt.powi(3) / 3.0;
            q[(i, i + 3)] = -su2 * dt * dt / 2.0;
            q[(i + 3, i)] = -su2 * dt * dt / 2.0;
            q[(i + 3, i + 3)] = su2 * dt;
        }
        for (c, (_, var, tau)) in self.consider.iter().enumerate() {
            let e = (-dt / tau).exp();
            for i in [6 + 2 * c, 7 + 2 * c] {
                phi[(i, i)] = e;
                q[(i, i)] = var * (1.0 - e * e);
            }
        }
        self.p = phi * self.p * phi.transpose() + q;
        // Ω̄(ω) as a 4×4 matrix acting on q (Markley & Crassidis eq. 6.60).
        let c = (0.5 * wn * dt).cos();
        let psi = if wn > 0.0 {
            w * ((0.5 * wn * dt).sin() / wn)
        } else {
            V3::zeros()
        };
        let mut om = Matrix4::zeros();
        om.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(i3 * c - skew(&psi)));
        om.fixed_view_mut::<3, 1>(0, 3).copy_from(&psi);
        om.fixed_view_mut::<1, 3>(3, 0)
            .copy_from(&(-psi.transpose()));
        om[(3, 3)] = c;
        self.q = (om * self.q).normalize();
    }

    /// Sequential update with one reset; returns (used, gated).
    pub fn update(&mut self, ms: &[RefMeas]) -> (usize, usize) {
        let a = dcm(&self.q);
        let mut dx = SVector::<f64, N>::zeros();
        let n = N;
        let (mut used, mut gated) = (0, 0);
        for m in ms {
            let mut h = SMatrix::<f64, 3, N>::zeros();
            let (resid, r, gate) = match m {
                RefMeas::Star(qm) => {
                    h.fixed_view_mut::<3, 3>(0, 0).copy_from(&M3::identity());
                    {
                        // 2·vec(δq)/δq4, the residual that the reset below undoes exactly.
                        let d = super::qmul(qm, &super::qinv(&self.q));
                        (
                            V3::new(d[0], d[1], d[2]) * (2.0 / d[3]),
                            self.star_sigma.powi(2),
                            self.gate3,
                        )
                    }
                }
                RefMeas::Vector(b, r_eci, mount, sigma, slot) => {
                    // Predicted ĥ = M A(q̂) r, H = [M [A(q̂) r ×] 0], residual in the
                    // tangent plane at ĥ with length 2 tan(angle/2), and R widened by the
                    // linearisation term ¼ tr P_αα (tr P_αα − r̂ᵀ P_αα r̂).
                    let b = b.normalize();
                    let ar = a * r_eci.normalize();
                    let hh = mount * ar;
                    let c = hh.dot(&b);
                    h.fixed_view_mut::<3, 3>(0, 0)
                        .copy_from(&(mount * skew(&ar)));
                    // The reading is turned by the error c: b = (I − [c×]) M A r, so
                    // ∂b/∂c_k = ĥ × e_k.
                    if let Some(c) = self.consider.iter().position(|(s, _, _)| s == slot) {
                        for k in 0..2 {
                            let col = hh.cross(&V3::ith(k, 1.0));
                            h.fixed_view_mut::<3, 1>(0, 6 + 2 * c + k).copy_from(&col);
                        }
                    }
                    let tr = self.p[(0, 0)] + self.p[(1, 1)] + self.p[(2, 2)];
                    let along = ar.dot(&(self.p.fixed_view::<3, 3>(0, 0) * ar));
                    (
                        (b - hh * c) * (2.0 / (1.0 + c)),
                        sigma * sigma + 0.25 * tr * (tr - along).max(0.0),
                        self.gate2,
                    )
                }
            };
            let rm = M3::identity() * r;
            let innov = resid - h * dx;
            let s = h * self.p * h.transpose() + rm;
            let s_inv = s.try_inverse().expect("S invertible");
            let nis = (innov.transpose() * s_inv * innov)[(0, 0)];
            if nis > gate {
                gated += 1;
                continue;
            }
            let mut k = self.p * h.transpose() * s_inv;
            // Schmidt: the consider states are not corrected.
            let schmidt_end = if self.cal_consider { n } else { n.min(CAL) };
            for i in 6..schmidt_end {
                k.row_mut(i).fill(0.0);
            }
            dx += k * innov;
            let ikh = SMatrix::<f64, N, N>::identity() - k * h;
            self.p = ikh * self.p * ikh.transpose() + k * rm * k.transpose();
            used += 1;
        }
        if used > 0 {
            let da = V3::new(dx[0], dx[1], dx[2]);
            let xi = nalgebra::Matrix4x3::new(
                self.q[3], -self.q[2], self.q[1], //
                self.q[2], self.q[3], -self.q[0], //
                -self.q[1], self.q[0], self.q[3], //
                -self.q[0], -self.q[1], -self.q[2],
            );
            self.q = (self.q + xi * da * 0.5).normalize();
            self.bias += V3::new(dx[3], dx[4], dx[5]);
            if N == N_CAL {
                for j in 0..9 {
                    self.n[j] += dx[CAL + j];
                }
            }
        }
        (used, gated)
    }

    /// 1σ attitude per axis, rad.
    pub fn sigma_att(&self) -> V3 {
        V3::new(
            self.p[(0, 0)].sqrt(),
            self.p[(1, 1)].sqrt(),
            self.p[(2, 2)].sqrt(),
        )
    }
}
