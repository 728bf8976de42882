//! Gyro scale-factor and misalignment states (docs/filter.md, "Gyro calibration
//! states"): the correction `N` in `ω̂ = (I − N̂)(ω̃ − β̂)`, nine parameters, each
//! estimated or carried as a consider state, and their covariance with the six
//! attitude and bias states.
//!
//! With `δn` the parameter error, the rate error is `δω = −δβ − U(ω̂) δn`, where
//! `U(ω) δn = δN ω`. So the transition gains `Φ_αn = −F U(ω̂)` beside `Φ_αβ = −F`,
//! and no measurement sees `δn` directly (`H_n = 0`). A measurement updates the
//! columns `Cov(δx, n_j)` as a Schmidt filter updates consider columns. An estimated
//! parameter also takes its correction `u_jᵀ S⁻¹ ν` and its variance downdate.
//!
//! With correlated vector-sensor errors (the `consider` module) the terms also carry
//! `Cov(n_j, c_ik)`, so the joint covariance stays that of one linear system: `P Hᵀ`
//! includes the consider columns, and `Cov(n, c)` is updated and decays with `c`.

use super::*;
use crate::config::GyroCalibrationConfig;

/// The parameters, in state order: `(row, column)` of `N`. The three scale factors
/// come first, then the six off-diagonal misalignment terms.
pub const GYRO_CAL_TERMS: [(usize, usize); 9] = [
    (0, 0),
    (1, 1),
    (2, 2),
    (0, 1),
    (0, 2),
    (1, 0),
    (1, 2),
    (2, 0),
    (2, 1),
];

/// Largest scale-factor term (fraction) and misalignment term (rad) a gyro correction
/// set in flight may hold.
pub const GYRO_CORRECTION_LIMITS: (f32, f32) = (0.05, 0.01);

/// True when every term of a gyro correction (by [`GYRO_CAL_TERMS`]) is finite and
/// within [`GYRO_CORRECTION_LIMITS`].
#[must_use]
pub fn gyro_correction_in_range(terms: &[f32; 9]) -> bool {
    terms.iter().enumerate().all(|(j, t)| {
        let limit = if j < 3 {
            GYRO_CORRECTION_LIMITS.0
        } else {
            GYRO_CORRECTION_LIMITS.1
        };
        t.is_finite() && libm::fabsf(*t) <= limit
    })
}

/// The parameter estimate, the cross-covariance columns and `P_nn`.
#[derive(Clone, Copy, Debug)]
pub(super) struct GyroCal {
    pub(super) cfg: Option<GyroCalibrationConfig>,
    /// `N̂` by [`GYRO_CAL_TERMS`].
    pub(super) n: [f32; 9],
    /// `N̂` is applied to the rate: the states are on, or a calibration was set.
    pub(super) correcting: bool,
    /// `Cov(δα, n_j)` (ECI axes) and `Cov(δβ, n_j)`.
    xa: [Vec3; 9],
    xb: [Vec3; 9],
    /// `P_nn`, kept symmetric.
    pnn: nalgebra::SMatrix<f32, 9, 9>,
    /// `Cov(n_j, c_ik)`: `xc[i][k][j]`.
    xc: [[[f32; 9]; 2]; MAX_CORRELATED],
    /// The correction accumulated over a measurement set.
    dn: [f32; 9],
    /// The corrected rate through a first-order low-pass of time constant
    /// [`RATE_SMOOTHING_S`], rad/s: what decides which rate components `U` takes.
    w_smooth: Vec3,
}

/// Time constant of the low-pass that decides which rate components the Jacobian
/// `U(ω̂)` takes, s (docs/filter.md, "The gyro noise in `U`").
pub const RATE_SMOOTHING_S: f32 = 1.0;

/// A rate component enters `U(ω̂)` only while its low-passed value is above this many
/// times that low-pass's own noise, `σ_v / √(2τ)`.
pub const RATE_THRESHOLD_SIGMAS: f32 = 5.0;

/// A measurement's rows as the kernels see them: the star tracker's `[I, H_β]`, or a
/// vector sensor's two rows `[h_j, hb_j]`.
pub(super) enum Rows<'a> {
    Star(Option<&'a Mat3>),
    /// The rows, and the sensor's own consider columns when it has them.
    Vector(&'a [Vec3; 2], Option<&'a [Vec3; 2]>, Option<&'a OwnError>),
}

impl Rows<'_> {
    fn dof(&self) -> usize {
        match self {
            Rows::Star(_) => 3,
            Rows::Vector(..) => 2,
        }
    }

    /// The sensor's own consider columns, if it has them.
    fn own(&self) -> Option<&OwnError> {
        match self {
            Rows::Vector(_, _, own) => *own,
            Rows::Star(_) => None,
        }
    }

    /// Row `d`'s attitude and bias parts.
    fn row(&self, d: usize) -> (Vec3, Vec3) {
        match self {
            Rows::Star(hb) => {
                let mut e = Vec3::zeros();
                e[d] = 1.0;
                (e, hb.map_or(Vec3::zeros(), |m| m.row(d).transpose()))
            }
            Rows::Vector(h, hb, _) => (h[d], hb.map_or(Vec3::zeros(), |m| m[d])),
        }
    }
}

/// `U = P Hᵀ` by column: the attitude and bias parts, and the consider states'
/// `c[i][k][d]`.
pub(super) struct PhT {
    a: [Vec3; 3],
    b: [Vec3; 3],
    c: [[[f32; 3]; 2]; MAX_CORRELATED],
}

impl GyroCal {
    pub(super) fn new(cfg: &FilterConfig) -> GyroCal {
        let mut c = GyroCal {
            cfg: cfg.gyro_calibration,
            n: [0.0; 9],
            correcting: cfg.gyro_calibration.is_some(),
            xa: [Vec3::zeros(); 9],
            xb: [Vec3::zeros(); 9],
            pnn: nalgebra::SMatrix::zeros(),
            xc: [[[0.0; 9]; 2]; MAX_CORRELATED],
            dn: [0.0; 9],
            w_smooth: Vec3::zeros(),
        };
        c.reset_cov();
        c
    }

    /// True when the states are configured.
    #[inline(always)]
    pub(super) fn on(&self) -> bool {
        self.cfg.is_some()
    }

    /// `P_nn` back to its initial diagonal, no correlation with the six states.
    pub(super) fn reset_cov(&mut self) {
        self.xa = [Vec3::zeros(); 9];
        self.xb = [Vec3::zeros(); 9];
        self.pnn = nalgebra::SMatrix::zeros();
        self.xc = [[[0.0; 9]; 2]; MAX_CORRELATED];
        self.dn = [0.0; 9];
        if let Some(c) = self.cfg {
            for j in 0..9 {
                let s = if j < 3 {
                    c.scale_sigma
                } else {
                    c.misalignment_sigma_rad
                };
                self.pnn[(j, j)] = s * s;
            }
        }
    }

    /// `N̂` as a matrix.
    fn matrix(&self) -> Mat3 {
        let mut m = Mat3::zeros();
        for (v, &(r, c)) in self.n.iter().zip(GYRO_CAL_TERMS.iter()) {
            m[(r, c)] = *v;
        }
        m
    }

    /// The rate `U` is built from: the corrected rate `w`, each component whose
    /// low-passed value is within [`RATE_THRESHOLD_SIGMAS`] of that low-pass's noise
    /// (`arw` the gyro's angle random walk, rad/√s) set to zero. With `U(ω̂)` built
    /// from the gyro's noise, the noise the attitude error integrates is correlated
    /// with the Jacobian that couples it to `N`, and the scale terms drift at rest
    /// (docs/filter.md, "The gyro noise in `U`").
    pub(super) fn jacobian_rate(&mut self, w: &Vec3, dt: f32, arw: f32) -> Vec3 {
        let a = dt / (RATE_SMOOTHING_S + dt);
        self.w_smooth += (w - self.w_smooth) * a;
        let limit = RATE_THRESHOLD_SIGMAS * arw / sqrt(2.0 * RATE_SMOOTHING_S);
        Vec3::from_fn(|i, _| {
            if libm::fabsf(self.w_smooth[i]) > limit {
                w[i]
            } else {
                0.0
            }
        })
    }

    /// The corrected rate `(I − N̂) w` (w itself when there is nothing to correct).
    #[inline(always)]
    pub(super) fn correct(&self, w: &Vec3) -> Vec3 {
        if self.correcting {
            w - self.matrix() * w
        } else {
            *w
        }
    }

    /// Replace `N̂` (a ground calibration, checked by [`gyro_correction_in_range`]),
    /// keeping the covariance.
    pub(super) fn set(&mut self, terms: [f32; 9]) {
        self.n = terms;
        self.correcting = true;
    }

    /// The cross-covariance and `P_αα`, `P_αβ` over one step with `F = Δt Āᵀ` and the
    /// corrected rate `w` (module docs), after the six-state step: with
    /// `G = F U(w)` (column j: `F e_r w_c`), `Y = P_αn − F P_βn − ½ G P_nn`,
    /// `P_αα −= Y Gᵀ + G Yᵀ`, `P_αβ −= G P_nβ`, `P_αn ← Y − ½ G P_nn`. The old
    /// `P_αn`, `P_βn` and `P_nn` are unchanged by the six-state step.
    ///
    /// The consider columns, already decayed by the six-state step, gain
    /// `Cov(δα, c) −= G Cov(n, c) φ`, and `Cov(n, c)` decays by the same `φ`.
    #[inline(never)]
    pub(super) fn propagate(
        &mut self,
        (p, x): (&mut Cov, &mut Consider),
        corr: &Correlated,
        (f, w, dt): (&Mat3, &Vec3, f32),
    ) {
        let g: [Vec3; 9] = core::array::from_fn(|j| {
            let (r, c) = GYRO_CAL_TERMS[j];
            f.column(r) * w[c]
        });
        for i in 0..corr.n {
            let phi = decay(dt * corr.inv_tau[i]);
            for k in 0..2 {
                let xc = &mut self.xc[i][k];
                for (j, gj) in g.iter().enumerate() {
                    x.a[i][k] -= gj * (xc[j] * phi);
                    xc[j] *= phi;
                }
            }
        }
        let mut half_gp = [Vec3::zeros(); 9];
        for (j, h) in half_gp.iter_mut().enumerate() {
            for (k, gk) in g.iter().enumerate() {
                *h += gk * (0.5 * self.pnn[(k, j)]);
            }
        }
        let mut m = Mat3::zeros();
        let mut gb = Mat3::zeros();
        for j in 0..9 {
            let y = self.xa[j] - f * self.xb[j] - half_gp[j];
            m += y * g[j].transpose();
            gb += g[j] * self.xb[j].transpose();
            self.xa[j] = y - half_gp[j];
        }
        for i in 0..3 {
            for j in i..3 {
                let v = p.a[(i, j)] - m[(i, j)] - m[(j, i)];
                p.a[(i, j)] = v;
                p.a[(j, i)] = v;
            }
        }
        p.b -= gb;
    }

    /// `P Hᵀ` for `rows`, from the covariance the kernel is about to update, as the
    /// vector kernel forms it (its own consider columns `h_d · d_k` included).
    #[inline(never)]
    pub(super) fn pht(p: &Cov, x: &Consider, n_corr: usize, rows: &Rows<'_>) -> PhT {
        let mut u = PhT {
            a: [Vec3::zeros(); 3],
            b: [Vec3::zeros(); 3],
            c: [[[0.0; 3]; 2]; MAX_CORRELATED],
        };
        let own = rows.own();
        for d in 0..rows.dof() {
            let (ha, hb) = rows.row(d);
            u.a[d] = p.a * ha + p.b * hb;
            u.b[d] = p.b.tr_mul(&ha) + p.c * hb;
            for i in 0..n_corr {
                for k in 0..2 {
                    u.c[i][k][d] = x.a[i][k].dot(&ha) + x.b[i][k].dot(&hb);
                }
            }
            if let Some(o) = own {
                for k in 0..2 {
                    let hc = ha.dot(&o.d[k]);
                    u.a[d] += x.a[o.index][k] * hc;
                    u.b[d] += x.b[o.index][k] * hc;
                    u.c[o.index][k][d] += o.var * hc;
                }
            }
        }
        u
    }

    /// After a fusion with `S⁻¹` and `w = S⁻¹ ν` (module docs): `u_j = H Cov(δx, n_j)`,
    /// `Cov(δx, n_j) −= U S⁻¹ u_j`; estimated, also `δn_j += u_j·w` and
    /// `P_nn −= uᵀ S⁻¹ u`.
    #[inline(never)]
    pub(super) fn fused(
        &mut self,
        (rows, n_corr): (&Rows<'_>, usize),
        pht: &PhT,
        s_inv: &Mat3,
        w: &Vec3,
    ) {
        let dof = rows.dof();
        let own = rows.own();
        let mut u = [Vec3::zeros(); 9];
        for (j, uj) in u.iter_mut().enumerate() {
            for d in 0..dof {
                let (ha, hb) = rows.row(d);
                uj[d] = ha.dot(&self.xa[j]) + hb.dot(&self.xb[j]);
                if let Some(o) = own {
                    for k in 0..2 {
                        uj[d] += self.xc[o.index][k][j] * ha.dot(&o.d[k]);
                    }
                }
            }
        }
        let estimated = self.cfg.is_some_and(|c| !c.consider);
        let mut siu = [Vec3::zeros(); 9];
        for j in 0..9 {
            siu[j] = s_inv * u[j];
            for d in 0..dof {
                self.xa[j] -= pht.a[d] * siu[j][d];
                self.xb[j] -= pht.b[d] * siu[j][d];
            }
            if estimated {
                self.dn[j] += u[j].dot(w);
            }
            // Cov(n_j, c) −= u_jᵀ S⁻¹ U_cᵀ.
            for i in 0..n_corr {
                for k in 0..2 {
                    let uc = &pht.c[i][k];
                    self.xc[i][k][j] -= (0..dof).map(|d| siu[j][d] * uc[d]).sum::<f32>();
                }
            }
        }
        if estimated {
            for j in 0..9 {
                for k in j..9 {
                    let v = self.pnn[(j, k)] - u[j].dot(&siu[k]);
                    self.pnn[(j, k)] = v;
                    self.pnn[(k, j)] = v;
                }
            }
        }
    }

    /// The set's correction into `N̂`.
    #[inline(never)]
    pub(super) fn apply(&mut self) {
        for (n, d) in self.n.iter_mut().zip(self.dn.iter_mut()) {
            *n += *d;
            *d = 0.0;
        }
    }

    /// Scale the attitude row `i` (a ceiling held it, [`super::recovery::ceiling`]).
    pub(super) fn scale_attitude(&mut self, i: usize, s: f32) {
        for x in &mut self.xa {
            x[i] *= s;
        }
    }

    /// Scale the bias row `i`.
    pub(super) fn scale_bias(&mut self, i: usize, s: f32) {
        for x in &mut self.xb {
            x[i] *= s;
        }
    }

    /// Everything finite.
    #[inline(never)]
    pub(super) fn is_finite(&self) -> bool {
        let sum: f32 = self.n.iter().sum::<f32>()
            + self.pnn.sum()
            + self.xc.iter().flatten().flatten().sum::<f32>()
            + self.xa.iter().map(|v| v.sum()).sum::<f32>()
            + self.xb.iter().map(|v| v.sum()).sum::<f32>();
        sum.is_finite()
    }

    /// `1σ` of each parameter.
    pub(super) fn sigma(&self) -> [f32; 9] {
        core::array::from_fn(|j| sqrt(self.pnn[(j, j)].max(0.0)))
    }
}

/// The gyro-calibration estimate: `N̂` of `ω̂ = (I − N̂)(ω̃ − β̂)` and the 1σ of each term.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct GyroCalibration {
    /// The terms by [`GYRO_CAL_TERMS`]: scale factors (fraction) x, y, z, then the
    /// misalignments `N₁₂, N₁₃, N₂₁, N₂₃, N₃₁, N₃₂` (rad).
    pub terms: [f32; 9],
    /// 1σ of each, same order and units; 0 for a correction set by
    /// [`crate::Mekf::set_gyro_calibration`] on a filter without the states.
    pub sigma: [f32; 9],
}
