//! The multiplicative quaternion EKF.

use heapless::Deque;

use crate::config::{FilterConfig, MAX_VECTOR_SENSORS};
use crate::error::{ConfigError, FilterError};
use crate::init::{WeightedPair, quest, triad};
use crate::math::{
    Mat3, Mat6, Mat6x3, Vec3, Vec6, cross_matrix, mat3_from_rows, normalize3, spd_inverse3,
};
use crate::propagate;
use crate::quat::Quat;
use crate::types::{Estimate, Health, Measurement, SensorHealth, UpdateReport};

/// Error-state layout, the one table every accessor uses.
///
/// | index | size | quantity | units |
/// |---|---|---|---|
/// | [`ATT`](layout::ATT) | 3 | attitude error δα (body frame) | rad |
/// | [`BIAS`](layout::BIAS) | 3 | gyro-bias error δβ | rad/s |
pub mod layout {
    /// First index of the attitude error δα.
    pub const ATT: usize = 0;
    /// First index of the gyro-bias error δβ.
    pub const BIAS: usize = 3;
    /// Error-state dimension.
    pub const N: usize = 6;
}

/// Steps of gyro history kept for time-tagged measurements (3.2 s at 20 Hz).
pub const HISTORY_LEN: usize = 64;

/// Tolerance when comparing time tags with the filter clock, s.
const TIME_EPS: f64 = 1e-6;

#[derive(Clone, Copy, Debug)]
struct Step {
    omega: Vec3,
    dt: f32,
    t_end: f64,
}

/// The filter state after initialisation.
#[derive(Clone, Copy, Debug)]
struct State {
    q: Quat,
    bias: Vec3,
    p: Mat6,
    t: f64,
    last_gyro: Vec3,
}

/// A multiplicative quaternion extended Kalman filter (MEKF) for attitude and gyro
/// bias, f32, fixed memory (SPEC §3).
///
/// Call order: [`Mekf::new`], one of the `init_*` functions, then per gyro sample
/// [`Mekf::propagate`] followed by [`Mekf::update`] with whatever measurements are
/// available. Every method that takes data returns `Result`; on `Err` nothing changed.
#[derive(Clone, Debug)]
pub struct Mekf {
    cfg: FilterConfig,
    mounts: [Mat3; MAX_VECTOR_SENSORS],
    state: Option<State>,
    history: Deque<Step, HISTORY_LEN>,
    health: Health,
}

/// A measurement after validation, carried to the filter's epoch and in body-free form.
#[derive(Clone, Copy)]
enum Prepared {
    Star {
        q: Quat,
        extra_var: f32,
    },
    Vector {
        slot: usize,
        b: Vec3,
        r: Vec3,
        sigma: f32,
        extra_var: f32,
    },
}

impl Mekf {
    /// A filter for `cfg`, not yet initialised.
    pub fn new(cfg: FilterConfig) -> Result<Mekf, ConfigError> {
        cfg.validate()?;
        let mut mounts = [Mat3::identity(); MAX_VECTOR_SENSORS];
        for (m, s) in mounts.iter_mut().zip(cfg.vector_sensors.iter()) {
            if let Some(s) = s {
                *m = mat3_from_rows(&s.dcm_body_to_sensor);
            }
        }
        Ok(Mekf {
            cfg,
            mounts,
            state: None,
            history: Deque::new(),
            health: Health::default(),
        })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &FilterConfig {
        &self.cfg
    }

    /// True once an `init_*` call has succeeded.
    #[must_use]
    pub fn is_initialised(&self) -> bool {
        self.state.is_some()
    }

    /// Start from a given attitude and bias at time `t_s`, with P₀ from
    /// [`FilterConfig::initial_sigma`]. Clears the gyro history, keeps the health counts.
    pub fn init(
        &mut self,
        q_eci_to_body: [f32; 4],
        gyro_bias_rad_s: [f32; 3],
        t_s: f64,
    ) -> Result<(), FilterError> {
        let q = Quat::from_array(q_eci_to_body);
        let bias = Vec3::from(gyro_bias_rad_s);
        if !q.is_finite() || !bias.iter().all(|c| c.is_finite()) || !t_s.is_finite() {
            return Err(FilterError::NonFinite);
        }
        let q = q.normalized().ok_or(FilterError::ZeroLength)?;
        if bias.norm() > self.cfg.max_rate_rad_s {
            return Err(FilterError::RateOutOfRange);
        }
        let s = self.cfg.initial_sigma;
        let mut p = Mat6::zeros();
        for i in 0..3 {
            p[(layout::ATT + i, layout::ATT + i)] = s.attitude_rad * s.attitude_rad;
            p[(layout::BIAS + i, layout::BIAS + i)] = s.bias_rad_s * s.bias_rad_s;
        }
        self.state = Some(State {
            q: q.canonical(),
            bias,
            p,
            t: t_s,
            last_gyro: bias,
        });
        self.history.clear();
        self.health.trace_p = p.trace();
        Ok(())
    }

    /// Start from a star-tracker solution (SPEC §3: never from an assumed identity).
    pub fn init_from_star(
        &mut self,
        m: &crate::StarMeasurement,
        gyro_bias_rad_s: [f32; 3],
    ) -> Result<(), FilterError> {
        self.init(m.q_eci_to_body, gyro_bias_rad_s, m.t_s)
    }

    /// Start from two or more simultaneous vector measurements: TRIAD for two (the
    /// first given is matched exactly, so give the more accurate first), QUEST
    /// weighted by `1/σ²` for more. The filter time becomes the first one's time tag.
    pub fn init_from_vectors(
        &mut self,
        ms: &[crate::VectorMeasurement],
        gyro_bias_rad_s: [f32; 3],
    ) -> Result<(), FilterError> {
        const MAX: usize = 8;
        if ms.len() < 2 {
            return Err(FilterError::TooFewMeasurements);
        }
        let mut pairs: heapless::Vec<WeightedPair, MAX> = heapless::Vec::new();
        for m in ms.iter().take(MAX) {
            let (slot, cfg) = self.sensor(m.slot)?;
            let b_s = finite3(&m.dir_sensor)?;
            let r = finite3(&m.ref_eci)?;
            let b =
                self.mounts[slot].transpose() * normalize3(&b_s).ok_or(FilterError::ZeroLength)?;
            let r = normalize3(&r).ok_or(FilterError::ZeroLength)?;
            // Capacity is MAX and at most MAX are taken.
            let _ = pairs.push(WeightedPair {
                b,
                r,
                weight: 1.0 / (cfg.sigma_rad * cfg.sigma_rad),
            });
        }
        let q = if pairs.len() == 2 {
            triad(&pairs[0].b, &pairs[0].r, &pairs[1].b, &pairs[1].r)?
        } else {
            quest(&pairs)?
        };
        let t = ms[0].t_s;
        if !t.is_finite() {
            return Err(FilterError::NonFinite);
        }
        self.init(q.to_array(), gyro_bias_rad_s, t)
    }

    /// Propagate over `dt_s` with the gyro sample `gyro_rad_s` (body frame, rad/s,
    /// bias included): quaternion, covariance and clock (thesis eq. 4.9–4.16).
    pub fn propagate(&mut self, gyro_rad_s: [f32; 3], dt_s: f32) -> Result<(), FilterError> {
        let st = self.state.as_ref().ok_or(FilterError::NotInitialised)?;
        let gyro = finite3(&gyro_rad_s)?;
        if !dt_s.is_finite() {
            return Err(FilterError::NonFinite);
        }
        if !(dt_s > 0.0 && dt_s <= self.cfg.max_dt_s) {
            return Err(FilterError::BadTimeStep);
        }
        if gyro.amax() > self.cfg.max_rate_rad_s {
            return Err(FilterError::RateOutOfRange);
        }
        let omega = gyro - st.bias;
        let (phi11, phi12) = propagate::transition(&omega, dt_s);
        let g = self.cfg.gyro;
        let qd = propagate::process_noise(g.arw_rad_sqrt_s, g.rrw_rad_s_sqrt_s, dt_s);
        let mut p = propagate::covariance(&st.p, &phi11, &phi12, qd);
        let q = propagate::increment(&omega, dt_s)
            .mul(&st.q)
            .normalized()
            .ok_or(FilterError::Numerical)?;
        let floors = condition(&mut p, &self.cfg.p_floor);
        if !p.iter().all(|c| c.is_finite()) {
            return Err(FilterError::Numerical);
        }
        let t = st.t + f64::from(dt_s);
        if self.history.is_full() {
            self.history.pop_front();
        }
        // Not full after the pop above.
        let _ = self.history.push_back(Step {
            omega,
            dt: dt_s,
            t_end: t,
        });
        self.state = Some(State {
            q: q.canonical(),
            bias: st.bias,
            p,
            t,
            last_gyro: gyro,
        });
        self.health.floors_applied += floors;
        self.health.propagations = self.health.propagations.wrapping_add(1);
        self.health.trace_p = p.trace();
        Ok(())
    }

    /// Apply a set of measurements by Murrell's sequential method (thesis §V.C): each
    /// measurement in turn with its own 3×6 `H` and 3×3 `R`, accumulating the error
    /// state `δx`, then one reset. Measurements time-tagged earlier than the filter
    /// clock (up to [`FilterConfig::max_latency_s`]) are first carried forward to it.
    ///
    /// Per measurement (residual `ν₀`, attitude block `H_α` of `H = [H_α 0]`):
    ///
    /// - star tracker: `ν₀ = 2·vec(δq)/δq4` with `δq = q_meas ⊗ q̂⁻¹` (to first order the
    ///   SPEC's `2·vec(δq)`; this form is the one the reset undoes exactly, so a 30°
    ///   initial error is removed in one update instead of leaving ~1° behind),
    ///   `H_α = I`;
    /// - vector sensor `i`: predicted `ĥ = Mᵢ A(q̂) r`, measured `b` (sensor frame, unit),
    ///   `H_α = Mᵢ [A(q̂) r ×]` (SPEC §3) and `ν₀ = 2 (b − ĥ (ĥ·b))/(1 + ĥ·b)`: the
    ///   tangent-plane residual at `ĥ`, of length `2 tan(angle/2)` — first-order equal to
    ///   `b − ĥ`, without the second-order component along `ĥ` that `H` cannot explain,
    ///   and the rotation the reset applies exactly. `R = (σ² + (½ tr P_αα)²) I`: the
    ///   second term bounds the linearisation error `½|δα|²`, so from a large initial
    ///   error the first updates do not collapse P around a wrong attitude (and, with it,
    ///   make the rotation about the line of sight look observable); once the attitude
    ///   is known to a degree it is below 0.1 % of a 0.24° sensor's variance.
    ///
    /// Then `innov = ν₀ − H δx`, `S = H P Hᵀ + R`, NIS `= innovᵀ S⁻¹ innov` against the
    /// gate, `K = P Hᵀ S⁻¹`, `δx ← δx + K innov`, `P ← (I − KH) P (I − KH)ᵀ + K R Kᵀ`.
    ///
    /// Either the whole set is checked and applied, or an error is returned and nothing
    /// changes. A measurement whose NIS exceeds the gate is counted, not applied.
    pub fn update(&mut self, set: &[Measurement]) -> Result<UpdateReport, FilterError> {
        let st = *self.state.as_ref().ok_or(FilterError::NotInitialised)?;
        // Validate everything before touching the state.
        for m in set {
            self.prepare(&st, m)?;
        }

        let a_hat = st.q.attitude_matrix();
        let mut p = st.p;
        let mut dx = Vec6::zeros();
        let mut health = self.health;
        let mut report = UpdateReport::default();
        for m in set {
            let (prepared, age) = self.prepare(&st, m)?;
            // Innovation y − h(x̂) and the attitude block of H (H = [h_att 0]).
            let (innov0, h_att, r_var, sh) = match prepared {
                Prepared::Star { q, extra_var } => (
                    // A residual beyond ~174° cannot be linearised: NaN fails the gate.
                    q.gibbs_error_from(&st.q).unwrap_or(Vec3::repeat(f32::NAN)),
                    Mat3::identity(),
                    self.cfg.star_sigma_rad * self.cfg.star_sigma_rad + extra_var,
                    &mut health.star,
                ),
                Prepared::Vector {
                    slot,
                    b,
                    r,
                    sigma,
                    extra_var,
                } => {
                    let m_i = self.mounts[slot];
                    let ar = a_hat * r;
                    // Second-order term of h(δα) = A(δα) ĥ, of size ½|δα|², whose
                    // variance is bounded by (½ tr P_αα)²: large while the attitude is
                    // poorly known, negligible once it is (0.1 % of a 0.24° sensor's
                    // variance at 1° 1σ).
                    let p_att = p.fixed_view::<3, 3>(layout::ATT, layout::ATT).trace();
                    let linearisation_var = 0.25 * p_att * p_att;
                    (
                        tangent_residual(&b, &(m_i * ar)),
                        m_i * cross_matrix(&ar),
                        sigma * sigma + extra_var + linearisation_var,
                        &mut health.vector[slot],
                    )
                }
            };
            // A measurement taken `age` seconds ago observes the attitude error of
            // then, δα(t) ≈ δα(now) + δβ·age (δα̇ = −δβ − [ω×]δα), so its bias block is
            // H_β = H_α·age; zero for a current measurement.
            let h_bias = h_att * age;
            let innov = innov0
                - h_att * dx.fixed_rows::<3>(layout::ATT)
                - h_bias * dx.fixed_rows::<3>(layout::BIAS);
            // P Hᵀ (6×3) and S = H P Hᵀ + R.
            let pht: Mat6x3 = p.fixed_view::<6, 3>(0, layout::ATT) * h_att.transpose()
                + p.fixed_view::<6, 3>(0, layout::BIAS) * h_bias.transpose();
            let innov_cov = h_att * pht.fixed_rows::<3>(layout::ATT)
                + h_bias * pht.fixed_rows::<3>(layout::BIAS)
                + Mat3::identity() * r_var;
            let innov_cov = (innov_cov + innov_cov.transpose()) * 0.5;
            let s_inv = spd_inverse3(&innov_cov).ok_or(FilterError::Numerical)?;
            let nis = (innov.transpose() * s_inv * innov)[(0, 0)];
            sh.last_nis = nis;
            // NaN (an unlinearisable residual) fails this test too.
            if nis.is_nan() || nis > self.cfg.gate_nis {
                sh.gated = sh.gated.wrapping_add(1);
                report.gated = report.gated.saturating_add(1);
                continue;
            }
            let k = pht * s_inv;
            dx += k * innov;
            // Joseph form (I−KH)P(I−KH)ᵀ + KRKᵀ with R = r·I. Kept unexpanded: when a
            // precise sensor meets a large prior (30° against 23″) the expanded form
            // P − KHP − … cancels below f32 resolution, while (I−KH) → 0 here still
            // leaves the correct K R Kᵀ.
            let mut ikh = Mat6::identity();
            let kh_att = k * h_att;
            let kh_bias = k * h_bias;
            for i in 0..layout::N {
                for j in 0..3 {
                    ikh[(i, layout::ATT + j)] -= kh_att[(i, j)];
                    ikh[(i, layout::BIAS + j)] -= kh_bias[(i, j)];
                }
            }
            p = ikh * p * ikh.transpose() + k * k.transpose() * r_var;
            sh.used = sh.used.wrapping_add(1);
            report.used = report.used.saturating_add(1);
        }
        if report.used == 0 {
            self.health = health;
            return Ok(report);
        }
        health.floors_applied += condition(&mut p, &self.cfg.p_floor);
        // Reset: q ← normalise(q + ½ Ξ(q) δα), β ← β + δβ.
        let da: Vec3 = dx.fixed_rows::<3>(layout::ATT).into_owned();
        let db: Vec3 = dx.fixed_rows::<3>(layout::BIAS).into_owned();
        let dq = st.q.xi_mul(&da);
        let q = Quat {
            v: st.q.v + dq.v * 0.5,
            w: st.q.w + dq.w * 0.5,
        }
        .normalized()
        .ok_or(FilterError::Numerical)?;
        let bias = st.bias + db;
        if !p.iter().all(|c| c.is_finite()) || !bias.iter().all(|c| c.is_finite()) {
            return Err(FilterError::Numerical);
        }
        health.resets = health.resets.wrapping_add(1);
        health.trace_p = p.trace();
        self.health = health;
        self.state = Some(State {
            q: q.canonical(),
            bias,
            p,
            ..st
        });
        Ok(report)
    }

    /// The current estimate, or `None` before initialisation.
    #[must_use]
    pub fn estimate(&self) -> Option<Estimate> {
        let st = self.state.as_ref()?;
        let mut sigma = [0.0; 6];
        for (i, s) in sigma.iter_mut().enumerate() {
            *s = libm::sqrtf(st.p[(i, i)]);
        }
        Some(Estimate {
            t_s: st.t,
            q_eci_to_body: st.q.to_array(),
            gyro_bias_rad_s: st.bias.into(),
            rate_rad_s: (st.last_gyro - st.bias).into(),
            sigma,
        })
    }

    /// The error-state covariance P (rows/columns as in [`layout`]), or `None` before
    /// initialisation.
    #[must_use]
    pub fn covariance(&self) -> Option<[[f32; 6]; 6]> {
        let st = self.state.as_ref()?;
        let mut out = [[0.0; 6]; 6];
        for (i, row) in out.iter_mut().enumerate() {
            for (j, c) in row.iter_mut().enumerate() {
                *c = st.p[(i, j)];
            }
        }
        Some(out)
    }

    /// Health and consistency telemetry.
    #[must_use]
    pub fn health(&self) -> &Health {
        &self.health
    }

    fn sensor(&self, slot: u8) -> Result<(usize, crate::VectorSensorConfig), FilterError> {
        let i = usize::from(slot);
        match self.cfg.vector_sensors.get(i) {
            Some(Some(c)) => Ok((i, *c)),
            _ => Err(FilterError::UnknownSensor { slot }),
        }
    }

    /// Check a measurement and carry it forward to the filter epoch; also returns its
    /// age (s, 0 when current).
    fn prepare(&self, st: &State, m: &Measurement) -> Result<(Prepared, f32), FilterError> {
        let t = m.t_s();
        if !t.is_finite() {
            return Err(FilterError::NonFinite);
        }
        let age = st.t - t;
        if age < -TIME_EPS {
            return Err(FilterError::FromTheFuture);
        }
        if age > f64::from(self.cfg.max_latency_s) + TIME_EPS {
            return Err(FilterError::TooOld);
        }
        // Gyro-integrated rotation from the measurement epoch to now, and the angle
        // random walk accumulated over it (σv² · age per axis), added to R.
        let (delta, extra_var, age_s) = if age > TIME_EPS {
            let arw = self.cfg.gyro.arw_rad_sqrt_s;
            (
                self.rotation_since(st, t)?,
                arw * arw * age as f32,
                age as f32,
            )
        } else {
            (Quat::IDENTITY, 0.0, 0.0)
        };
        match m {
            Measurement::Star(s) => {
                let q = Quat::from_array(s.q_eci_to_body);
                if !q.is_finite() {
                    return Err(FilterError::NonFinite);
                }
                let q = q.normalized().ok_or(FilterError::ZeroLength)?;
                Ok((
                    Prepared::Star {
                        q: delta.mul(&q),
                        extra_var,
                    },
                    age_s,
                ))
            }
            Measurement::Vector(v) => {
                let (slot, cfg) = self.sensor(v.slot)?;
                let sigma = match v.sigma_rad {
                    None => cfg.sigma_rad,
                    Some(s) if s.is_finite() && s > 0.0 => s,
                    Some(_) => return Err(FilterError::BadSigma),
                };
                let b = normalize3(&finite3(&v.dir_sensor)?).ok_or(FilterError::ZeroLength)?;
                let r = normalize3(&finite3(&v.ref_eci)?).ok_or(FilterError::ZeroLength)?;
                let b = if age > TIME_EPS {
                    let m_i = self.mounts[slot];
                    m_i * (delta.attitude_matrix() * (m_i.transpose() * b))
                } else {
                    b
                };
                Ok((
                    Prepared::Vector {
                        slot,
                        b,
                        r,
                        sigma,
                        extra_var,
                    },
                    age_s,
                ))
            }
        }
    }

    /// `Δ` with `q(now) = Δ ⊗ q(t)`, composed from the stored gyro steps (the step
    /// that contains `t` contributes the part after `t`).
    fn rotation_since(&self, st: &State, t: f64) -> Result<Quat, FilterError> {
        let mut delta = Quat::IDENTITY;
        for step in self.history.iter().rev() {
            let t_start = step.t_end - f64::from(step.dt);
            if step.t_end <= t + TIME_EPS {
                return Ok(delta);
            }
            let span = if t_start >= t {
                step.dt
            } else {
                (step.t_end - t) as f32
            };
            delta = delta.mul(&propagate::increment(&step.omega, span));
            if t_start <= t + TIME_EPS {
                return Ok(delta);
            }
        }
        // History exhausted: fine only if it reaches back to the measurement.
        match self.history.front() {
            Some(first) if first.t_end - f64::from(first.dt) <= t + TIME_EPS => Ok(delta),
            None if st.t - t <= TIME_EPS => Ok(delta),
            _ => Err(FilterError::TooOld),
        }
    }
}

/// The residual of a measured unit vector `b` against the predicted `h`, in the plane
/// perpendicular to `h`: `2 (b − h (h·b)) / (1 + h·b)`, the direction from `h` towards
/// `b` with length `2 tan(angle/2)`. To first order it is `b − h` less its (second-order)
/// component along `h`, which `H = [h×] M` cannot explain; at any angle it is the
/// rotation that the reset `normalise(q + ½ Ξ(q) δα)` applies to carry `h` onto `b`.
/// NaN (so the gate rejects it) when `b` is within ~6° of `−h`.
fn tangent_residual(b: &Vec3, h: &Vec3) -> Vec3 {
    let c = h.dot(b);
    if c < -0.995 {
        return Vec3::repeat(f32::NAN);
    }
    (b - h * c) * (2.0 / (1.0 + c))
}

/// A 3-vector from an array, refusing NaN and ±Inf.
fn finite3(a: &[f32; 3]) -> Result<Vec3, FilterError> {
    if a.iter().all(|c| c.is_finite()) {
        Ok(Vec3::from(*a))
    } else {
        Err(FilterError::NonFinite)
    }
}

/// Symmetrise P and raise any diagonal element below its floor; returns how many
/// were raised.
fn condition(p: &mut Mat6, floor: &[f32; 2]) -> u32 {
    *p = (*p + p.transpose()) * 0.5;
    let mut n = 0;
    for i in 0..layout::N {
        let f = if i < layout::BIAS { floor[0] } else { floor[1] };
        if p[(i, i)].is_nan() || p[(i, i)] < f {
            p[(i, i)] = f;
            n += 1;
        }
    }
    n
}

impl SensorHealth {
    /// Fraction of this sensor's measurements that were gated out (0 when none came).
    #[must_use]
    pub fn gated_fraction(&self) -> f32 {
        let total = self.used as f32 + self.gated as f32;
        if total > 0.0 {
            self.gated as f32 / total
        } else {
            0.0
        }
    }
}
