//! The multiplicative quaternion EKF: propagation, sequential updates, late
//! measurements, consider states and recovery around one [`Mekf`].
//!
//! The equations, why the attitude error is taken in ECI axes, and their sources are
//! in the repository's `docs/filter.md`, included below.
#![doc = include_str!("../../docs/filter.md")]

use heapless::Deque;

use crate::config::{FilterConfig, MAX_CORRELATED};
use crate::error::{ConfigError, FilterError};
use crate::init::{WeightedPair, quest, triad};
use crate::math::{Mat3, Vec3, mat3_from_rows, normalize3, spd_inverse3, sqrt};
use crate::propagate;
use crate::quat::Quat;
use crate::types::{
    Estimate, FusionStatus, Health, MAX_SET, Measurement, Outcome, RecoveryCause, SensorId,
    StarMeasurement, UpdateReport, VectorMeasurement,
};

/// Error-state layout, the one table every accessor uses.
///
/// | index | size | quantity | units |
/// |---|---|---|---|
/// | [`ATT`](layout::ATT) | 3 | attitude error δα (ECI axes inside; body axes in every output) | rad |
/// | [`BIAS`](layout::BIAS) | 3 | gyro-bias error δβ (body axes) | rad/s |
pub mod layout {
    /// First index of the attitude error δα.
    pub const ATT: usize = 0;
    /// First index of the gyro-bias error δβ.
    pub const BIAS: usize = 3;
    /// Error-state dimension.
    pub const N: usize = 6;
}

/// Gyro samples [`Mekf`] keeps for late measurements by default (0.8 s at 20 Hz);
/// [`Mekf::with_history`] takes another length (e.g. 64 for a 0.3 s-late star tracker
/// over a 100 Hz gyro). Each sample costs 16 bytes.
pub const HISTORY_LEN: usize = 16;

/// One stored gyro sample: the raw rate (bias included, so the window is integrated
/// with the bias estimate of the moment of fusion) and the step it covered.
#[derive(Clone, Copy, Debug)]
struct Step {
    gyro: [f32; 3],
    dt_us: u32,
}

/// The covariance in blocks: `a = P_αα` (ECI axes), `b = P_αβ`, `c = P_ββ`. `a` and `c`
/// are kept exactly symmetric.
#[derive(Clone, Copy, Debug)]
struct Cov {
    a: Mat3,
    b: Mat3,
    c: Mat3,
}

/// The covariance of the error state with the consider states (module docs): column
/// `(i, k)` is `Cov(δx, c_ik)`, `c_ik` the correlated error of correlated sensor `i`
/// about its axis `k` (x, y); `a` the attitude rows (ECI axes), `b` the bias rows.
/// The consider states' own covariance is their stationary `σ² I`, uncorrelated between
/// sensors, and is not stored.
#[derive(Clone, Copy, Debug)]
struct Consider {
    a: [[Vec3; 2]; MAX_CORRELATED],
    b: [[Vec3; 2]; MAX_CORRELATED],
}

impl Consider {
    fn zero() -> Consider {
        Consider {
            a: [[Vec3::zeros(); 2]; MAX_CORRELATED],
            b: [[Vec3::zeros(); 2]; MAX_CORRELATED],
        }
    }
}

/// The consider states the configuration asks for, fixed at construction.
#[derive(Clone, Copy, Debug)]
struct Correlated {
    /// How many sensors have one (the first `n` entries below).
    n: usize,
    /// Index into the entries below by vector-sensor slot, or `u8::MAX`.
    index: [u8; crate::config::MAX_VECTOR_SENSORS],
    /// σ² per axis, rad².
    var: [f32; MAX_CORRELATED],
    /// 1/τ, 1/s.
    inv_tau: [f32; MAX_CORRELATED],
}

impl Correlated {
    fn from_config(cfg: &FilterConfig) -> Correlated {
        let mut c = Correlated {
            n: 0,
            index: [u8::MAX; crate::config::MAX_VECTOR_SENSORS],
            var: [0.0; MAX_CORRELATED],
            inv_tau: [0.0; MAX_CORRELATED],
        };
        for (slot, s) in cfg.vector_sensors.iter().enumerate() {
            if let Some(e) = s.and_then(|s| s.correlated)
                && c.n < MAX_CORRELATED
            {
                c.index[slot] = c.n as u8;
                c.var[c.n] = e.sigma_rad * e.sigma_rad;
                c.inv_tau[c.n] = 1.0 / e.tau_s;
                c.n += 1;
            }
        }
        c
    }

    /// The entry of vector-sensor slot `slot`, if it has one.
    fn of(&self, slot: u8) -> Option<usize> {
        self.index
            .get(usize::from(slot))
            .map(|&i| usize::from(i))
            .filter(|&i| i < self.n)
    }
}

/// `e^{−x}` for `x ≥ 0` by its [2/2] Padé approximant, positive for every `x`, relative
/// error below 2e-5 up to `x = 0.5` and 1e-13 at a 20 Hz step with τ ≥ 10 s: the
/// consider states' decay over one step, without a call to `expf` in the loop.
fn decay(x: f32) -> f32 {
    let x2 = x * x * (1.0 / 12.0);
    (1.0 - 0.5 * x + x2) / (1.0 + 0.5 * x + x2)
}

/// A vector measurement's own consider columns: the sensor's entry, the ECI
/// directions `d_k = A_mᵀ Mᵀ e_k` its error turns the reading about, and σ².
struct OwnError {
    index: usize,
    d: [Vec3; 2],
    var: f32,
}

/// The filter state after initialisation.
#[derive(Clone, Copy, Debug)]
struct State {
    q: Quat,
    /// `A(q)`, kept with `q`.
    att: Mat3,
    bias: Vec3,
    p: Cov,
    /// Cross-covariance with the consider states (unused without any).
    x: Consider,
    t_us: u64,
    last_gyro: Vec3,
    /// Tags within this many µs of the clock count as on time (a quarter step).
    tol_us: u64,
    /// Time of the last fusion, initialisation, covariance reset or ceiling: the
    /// process noise since then is certainly contained in P.
    t_settled_us: u64,
}

/// The window between a late measurement's epoch and now.
struct Window {
    /// Body rotation `Δ` with `q̂(now) = Δ ⊗ q̂(t_m)`.
    a_delta: Mat3,
    delta: Quat,
    /// `W = ∫ A(q̂(τ))ᵀ dτ` over the window, s.
    w: Mat3,
    age_s: f32,
}

/// A multiplicative quaternion extended Kalman filter (MEKF) for attitude and gyro
/// bias, f32, fixed memory (docs/filter.md).
///
/// Call order: [`Mekf::new`], one of the `init_*` functions, then per gyro sample
/// [`Mekf::propagate`] with its time stamp, and [`Mekf::update`] with whatever
/// measurements are ready. Time is absolute, in µs ([`crate::time`]).
///
/// `H` is the number of gyro samples kept for late measurements ([`HISTORY_LEN`]).
#[derive(Clone, Debug)]
pub struct Mekf<const H: usize = HISTORY_LEN> {
    cfg: FilterConfig,
    gate3: f32,
    gate2: f32,
    /// Star-tracker mounting as a quaternion: `A(q_mount) = C`.
    q_mount: Quat,
    /// Star-tracker noise in ECI axes is `σ² I` (isotropic tracker).
    star_isotropic: bool,
    /// Bit `i` set: vector sensor `i` is mounted body-aligned (its rotation is skipped).
    aligned: u8,
    /// [`FilterConfig::max_dt_s`] and [`FilterConfig::max_latency_s`] in µs.
    max_dt_us: u64,
    max_latency_us: u64,
    state: Option<State>,
    history: Deque<Step, H>,
    health: Health,
    corr: Correlated,
}

impl Mekf<HISTORY_LEN> {
    /// A filter for `cfg` keeping [`HISTORY_LEN`] gyro samples, not yet initialised.
    pub fn new(cfg: FilterConfig) -> Result<Mekf, ConfigError> {
        Mekf::with_history(cfg)
    }
}

impl<const H: usize> Mekf<H> {
    /// A filter for `cfg` keeping `H` gyro samples, not yet initialised:
    /// `Mekf::<64>::with_history(cfg)`.
    pub fn with_history(cfg: FilterConfig) -> Result<Mekf<H>, ConfigError> {
        cfg.validate()?;
        let (gate3, gate2) = cfg.gate_thresholds();
        let q_mount = Quat::from_attitude_matrix(&mat3_from_rows(&cfg.star.dcm_body_to_tracker))
            .ok_or(ConfigError::StarMounting)?;
        let s = cfg.star.sigma_rad;
        Ok(Mekf::<H> {
            cfg,
            gate3,
            gate2,
            q_mount,
            star_isotropic: s[0] == s[1] && s[1] == s[2],
            aligned: cfg
                .vector_sensors
                .iter()
                .enumerate()
                .filter(|(_, s)| {
                    s.is_some_and(|s| s.dcm_body_to_sensor == crate::config::IDENTITY3)
                })
                .fold(0u8, |m, (i, _)| m | (1 << i)),
            max_dt_us: (f64::from(cfg.max_dt_s) * 1e6) as u64,
            max_latency_us: (f64::from(cfg.max_latency_s) * 1e6) as u64,
            state: None,
            history: Deque::new(),
            health: Health::default(),
            corr: Correlated::from_config(&cfg),
        })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &FilterConfig {
        &self.cfg
    }

    /// The χ² gate thresholds in use: `(star tracker, 3 dof; vector sensors, 2 dof)`.
    #[must_use]
    pub fn gates(&self) -> (f32, f32) {
        (self.gate3, self.gate2)
    }

    /// Change the χ² gate probability in flight (a telecommand): both thresholds are
    /// recomputed; refused, with nothing changed, unless `p` is in (0, 1].
    pub fn set_gate_probability(&mut self, p: f32) -> Result<(), ConfigError> {
        let mut cfg = self.cfg;
        cfg.gate_probability = p;
        cfg.validate()?;
        let (g3, g2) = cfg.gate_thresholds();
        self.cfg = cfg;
        self.gate3 = g3;
        self.gate2 = g2;
        Ok(())
    }

    /// Replace vector-sensor slot `slot`'s mounting (body → sensor, row-major) in flight
    /// (a telecommand), keeping the estimate; refused, with nothing changed, unless
    /// the slot is configured and `dcm` is a proper rotation.
    pub fn set_vector_mounting(&mut self, slot: u8, dcm: [[f32; 3]; 3]) -> Result<(), ConfigError> {
        let mut cfg = self.cfg;
        let s = cfg
            .vector_sensors
            .get_mut(usize::from(slot))
            .and_then(Option::as_mut)
            .ok_or(ConfigError::UnconfiguredSlot { slot })?;
        s.dcm_body_to_sensor = dcm;
        cfg.validate()?;
        self.cfg = cfg;
        let bit = 1u8 << slot;
        if dcm == crate::config::IDENTITY3 {
            self.aligned |= bit;
        } else {
            self.aligned &= !bit;
        }
        Ok(())
    }

    /// Forget the estimate: the filter is uninitialised until the next `init_*` (a
    /// reset command). The counters are kept.
    pub fn forget(&mut self) {
        self.state = None;
        self.history.clear();
        self.health.reinit_requested = false;
    }

    /// True once an `init_*` call has succeeded.
    #[must_use]
    pub fn is_initialised(&self) -> bool {
        self.state.is_some()
    }

    /// Start from a given attitude and bias at time `t_us`, with P₀ from
    /// [`FilterConfig::initial_sigma`]. Clears the gyro history and any
    /// re-initialisation request; keeps the counters.
    pub fn init(
        &mut self,
        q_eci_to_body: [f32; 4],
        gyro_bias_rad_s: [f32; 3],
        t_us: u64,
    ) -> Result<(), FilterError> {
        let q = Quat::from_array(q_eci_to_body);
        let bias = Vec3::from(gyro_bias_rad_s);
        if !q.is_finite() || !bias.iter().all(|c| c.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        let q = q.normalized().ok_or(FilterError::ZeroLength)?.canonical();
        if bias.norm() > self.cfg.max_rate_rad_s {
            return Err(FilterError::RateOutOfRange);
        }
        let p = initial_cov(&self.cfg);
        self.state = Some(State {
            q,
            att: q.attitude_matrix(),
            bias,
            p,
            x: Consider::zero(),
            t_us,
            last_gyro: bias,
            tol_us: 0,
            t_settled_us: t_us,
        });
        self.history.clear();
        self.health.trace_p = trace(&p);
        self.health.reinit_requested = false;
        Ok(())
    }

    /// Start from a star-tracker solution (docs/filter.md: never from an assumed identity).
    pub fn init_from_star(
        &mut self,
        m: &StarMeasurement,
        gyro_bias_rad_s: [f32; 3],
    ) -> Result<(), FilterError> {
        let q = self.star_body(m)?;
        self.init(q.to_array(), gyro_bias_rad_s, m.t_us)
    }

    /// Start from two or more simultaneous vector measurements: TRIAD for two (the
    /// first given is matched exactly, so give the more accurate first), QUEST
    /// weighted by `1/σ²` for more. The filter time becomes the first one's time tag.
    pub fn init_from_vectors(
        &mut self,
        ms: &[VectorMeasurement],
        gyro_bias_rad_s: [f32; 3],
    ) -> Result<(), FilterError> {
        if ms.len() < 2 {
            return Err(FilterError::TooFewMeasurements);
        }
        let mut pairs: heapless::Vec<WeightedPair, MAX_SET> = heapless::Vec::new();
        for m in ms.iter().take(MAX_SET) {
            let (mount, sigma) = self.sensor(m.slot)?;
            let b_s = normalize3(&finite3(&m.dir_sensor)?).ok_or(FilterError::ZeroLength)?;
            let r = normalize3(&finite3(&m.ref_eci)?).ok_or(FilterError::ZeroLength)?;
            // Capacity is MAX_SET and at most MAX_SET are taken.
            let _ = pairs.push(WeightedPair {
                b: mounted_to_body(mount, &b_s),
                r,
                weight: 1.0 / (sigma * sigma),
            });
        }
        let q = if pairs.len() == 2 {
            triad(&pairs[0].b, &pairs[0].r, &pairs[1].b, &pairs[1].r)?
        } else {
            quest(&pairs)?
        };
        self.init(q.to_array(), gyro_bias_rad_s, ms[0].t_us)
    }

    /// Clear [`Health::reinit_requested`] without re-initialising (the application
    /// judged the estimate good enough to keep).
    pub fn clear_reinit_request(&mut self) {
        self.health.reinit_requested = false;
    }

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
            recover(st, &self.cfg, &mut self.health, RecoveryCause::TimeGap);
            return Ok(());
        }
        // dt_us ≤ max_dt_us, far below 2³²: a single-precision conversion.
        let dt = dt_us as u32 as f32 * 1e-6;
        let omega = gyro - st.bias;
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
        let held = ceiling(&mut st.p, &mut st.x, self.corr.n, &self.cfg.p_ceiling);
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
            recover(st, &self.cfg, &mut self.health, RecoveryCause::NonFinite);
        }
        Ok(())
    }

    /// Fuse a set of measurements (Murrell's sequential method, thesis §V.C): each
    /// measurement on its own — validated, gated and fused or refused independently of
    /// the others — with the error-state correction `δx` accumulated over the set and
    /// one reset at its end (`q ← q ⊗ δq(δα)`, `β ← β + δβ`).
    ///
    /// Per measurement, as PX4's EKF2 lays a fusion out: innovation
    /// `innov = ν₀ − H δx`, innovation covariance `S = H P Hᵀ + R`, NIS `innovᵀ S⁻¹ innov`
    /// and test ratio `NIS / gate` (χ²(3) for the star tracker, χ²(2) for a vector
    /// sensor, at [`FilterConfig::gate_probability`]), gain `K = P Hᵀ S⁻¹`,
    /// covariance update (module docs), status record. The residuals `ν₀`:
    ///
    /// - star tracker: `2·vec(δq)/δq4`, `δq = q̂⁻¹ ⊗ q_C⁻¹ ⊗ q_meas` (the Gibbs form, which
    ///   the reset undoes exactly at any angle, so a 30° error goes in one update),
    ///   `H = [I 0]`, `R = (C A(q̂))ᵀ diag(σ²) (C A(q̂))` — the tracker's per-axis noise
    ///   in ECI axes;
    /// - vector sensor `i`: `b_I = A(q̂)ᵀ Mᵢᵀ b` and `ν = 2 (b_I − r c)/(1 + c)`,
    ///   `c = r·b_I` (the tangent-plane residual of length `2 tan(angle/2)`), projected
    ///   on `t₁ = r × e_k` and `t₂ = r × t₁` (`e_k` the axis least aligned with `r`; both
    ///   of length `L = √(1 − r_k²)`), `H_α` rows `tⱼ × r`,
    ///   `R = (σ² + ¼ tr P_αα (tr P_αα − rᵀ P_αα r)) L² I`: the second term is the
    ///   variance scale of the second-order error `½ δα × (δα × r)`, whose tangent
    ///   part has length `½ |δα| |δα × r|`, so a poorly known attitude does not
    ///   collapse P around a wrong answer. Uncertainty about `r` itself moves no
    ///   reading and adds nothing (docs/filter.md, "The vector sensors' second-order
    ///   term", has the measurement that chose this form).
    ///
    /// Late measurements (older than a quarter step, up to
    /// [`FilterConfig::max_latency_s`]) are fused at their epoch with their exact
    /// correlation to the current state (module docs).
    ///
    /// `Err` only for an uninitialised filter or a set of more than [`MAX_SET`]; every
    /// other problem is a per-measurement [`Outcome`]. A numerical failure takes the
    /// recovery path (covariance reset, [`Health::reinit_requested`]); so do
    /// [`FilterConfig::divergence_gated_in_row`] sets in a row in which every
    /// measurement was gated.
    pub fn update(&mut self, set: &[Measurement]) -> Result<UpdateReport, FilterError> {
        let mut report = UpdateReport::default();
        self.update_into(set, &mut report)?;
        Ok(report)
    }

    /// [`Mekf::update`] writing its report into `report` (cleared first), so a flight
    /// loop reuses one report and nothing is copied or zeroed per step.
    pub fn update_into(
        &mut self,
        set: &[Measurement],
        report: &mut UpdateReport,
    ) -> Result<(), FilterError> {
        report.clear();
        if self.state.is_none() {
            return Err(FilterError::NotInitialised);
        }
        if set.len() > MAX_SET {
            return Err(FilterError::SetTooLarge);
        }
        let mut dx = [0.0f32; 6];
        let mut any = false;
        let mut last_gated = None;
        for m in set {
            let sensor = m.sensor();
            let fused = match m {
                Measurement::Star(s) => self.fuse_star(s, &mut dx, any),
                Measurement::Vector(v) => self.fuse_vector(v, &mut dx, any),
            };
            let status = match fused {
                Ok(s) => s,
                Err(e) => FusionStatus::invalid(sensor, e),
            };
            let mut recovery = None;
            match status.outcome {
                Outcome::Fused { .. } => {
                    any = true;
                    if let Some(st) = self.state.as_mut()
                        && let Err(cause) =
                            condition(&mut st.p, &self.cfg.p_floor, &mut self.health)
                    {
                        recovery = Some(cause);
                    }
                }
                Outcome::Invalid(FilterError::Numerical) => {
                    recovery = Some(RecoveryCause::NotPositiveDefinite);
                }
                _ => {}
            }
            if let Some(h) = self.health.sensor_mut(sensor) {
                match status.outcome {
                    Outcome::Fused { test_ratio } => {
                        h.fused = h.fused.wrapping_add(1);
                        h.gated_in_row = 0;
                        h.last_test_ratio = test_ratio;
                        h.last_nis = status.nis;
                    }
                    Outcome::Gated { test_ratio } => {
                        h.gated = h.gated.wrapping_add(1);
                        h.gated_in_row = h.gated_in_row.saturating_add(1);
                        h.last_test_ratio = test_ratio;
                        h.last_nis = status.nis;
                        last_gated = Some(sensor);
                    }
                    Outcome::Invalid(_) => h.invalid = h.invalid.wrapping_add(1),
                }
            }
            if let (Some(cause), Some(st)) = (recovery, self.state.as_mut()) {
                // Corrections computed with the failed covariance are dropped.
                dx = [0.0; 6];
                any = false;
                recover(st, &self.cfg, &mut self.health, cause);
            }
            report.push(status);
        }
        if let Some(st) = self.state.as_mut() {
            if any {
                reset(st, &dx);
                if st.q.is_finite() && st.bias.iter().all(|c| c.is_finite()) && cov_finite(&st.p) {
                    self.health.resets = self.health.resets.wrapping_add(1);
                } else {
                    // Unreachable with finite P and innovations; kept so no input can
                    // leave a NaN state.
                    recover(st, &self.cfg, &mut self.health, RecoveryCause::NonFinite);
                }
            }
            // Divergence: sets in a row in which measurements came and every one was
            // gated — the estimate has left all of its sensors.
            if report.fused > 0 {
                self.health.gated_sets_in_row = 0;
            } else if let Some(sensor) = last_gated {
                self.health.gated_sets_in_row = self.health.gated_sets_in_row.saturating_add(1);
                if self.health.gated_sets_in_row >= self.cfg.divergence_gated_in_row {
                    self.health.gated_sets_in_row = 0;
                    recover(
                        st,
                        &self.cfg,
                        &mut self.health,
                        RecoveryCause::Divergence(sensor),
                    );
                }
            }
            self.health.trace_p = trace(&st.p);
        }
        Ok(())
    }

    /// The current estimate, or `None` before initialisation.
    #[must_use]
    pub fn estimate(&self) -> Option<Estimate> {
        let st = self.state.as_ref()?;
        let pb = body_att_cov(st);
        let mut sigma = [0.0; 6];
        for i in 0..3 {
            sigma[i] = sqrt(pb[(i, i)]);
            sigma[3 + i] = sqrt(st.p.c[(i, i)]);
        }
        Some(Estimate {
            t_us: st.t_us,
            q_eci_to_body: st.q.to_array(),
            gyro_bias_rad_s: st.bias.into(),
            rate_rad_s: (st.last_gyro - st.bias).into(),
            sigma,
        })
    }

    /// The error-state covariance P with the attitude error in body axes (rows and
    /// columns as in [`layout`]), or `None` before initialisation.
    #[must_use]
    pub fn covariance(&self) -> Option<[[f32; 6]; 6]> {
        let st = self.state.as_ref()?;
        let a = body_att_cov(st);
        let b = st.att * st.p.b;
        let mut out = [[0.0; 6]; 6];
        for i in 0..3 {
            for j in 0..3 {
                out[i][j] = a[(i, j)];
                out[i][3 + j] = b[(i, j)];
                out[3 + j][i] = b[(i, j)];
                out[3 + i][3 + j] = st.p.c[(i, j)];
            }
        }
        Some(out)
    }

    /// Health and consistency telemetry.
    #[must_use]
    pub fn health(&self) -> &Health {
        &self.health
    }

    /// True when a recovery asked for re-initialisation ([`Health::reinit_requested`]).
    #[must_use]
    pub fn reinit_requested(&self) -> bool {
        self.health.reinit_requested
    }

    fn sensor(&self, slot: u8) -> Result<(&[[f32; 3]; 3], f32), FilterError> {
        match self.cfg.vector_sensors.get(usize::from(slot)) {
            Some(Some(c)) => Ok((&c.dcm_body_to_sensor, c.sigma_rad)),
            _ => Err(FilterError::UnknownSensor { slot }),
        }
    }

    /// The star solution as ECI → body.
    fn star_body(&self, m: &StarMeasurement) -> Result<Quat, FilterError> {
        let q = Quat::from_array(m.q_eci_to_tracker);
        if !q.is_finite() {
            return Err(FilterError::NonFinite);
        }
        let q = q.normalized().ok_or(FilterError::ZeroLength)?;
        Ok(self.q_mount.inverse().mul(&q))
    }

    /// The age of a tag, µs: 0 when on time (within a quarter step of the clock).
    fn age_us(&self, st: &State, t_us: u64) -> Result<u64, FilterError> {
        if t_us > st.t_us.saturating_add(st.tol_us) {
            return Err(FilterError::FromTheFuture);
        }
        let age_us = st.t_us.saturating_sub(t_us);
        if age_us <= st.tol_us {
            return Ok(0);
        }
        if age_us > self.max_latency_us {
            return Err(FilterError::TooOld);
        }
        Ok(age_us)
    }

    /// The window back to a late measurement `age_us` old.
    fn window(&self, st: &State, age_us: u64) -> Result<Window, FilterError> {
        let mut remaining = age_us;
        let mut delta = Quat::IDENTITY;
        let mut a_end = Mat3::identity();
        let mut v = Mat3::zeros();
        for step in self.history.iter().rev() {
            if remaining == 0 {
                break;
            }
            let span_us = u64::from(step.dt_us).min(remaining);
            let span = span_us as u32 as f32 * 1e-6;
            let omega = Vec3::from(step.gyro) - st.bias;
            delta = delta.mul(&propagate::increment(&omega, span));
            let a_start = delta.attitude_matrix();
            v += (a_end + a_start) * (0.5 * span);
            a_end = a_start;
            remaining -= span_us;
        }
        if remaining > 0 {
            return Err(FilterError::TooOld);
        }
        Ok(Window {
            a_delta: a_end,
            delta,
            w: st.att.transpose() * v,
            age_s: age_us as u32 as f32 * 1e-6,
        })
    }

    fn fuse_star(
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
        let out = fuse(st, &self.cfg, win.as_ref(), dx, |p, x| {
            star_kernel(p, (x, n), hb.as_ref(), &r, &innov, gate)
        })?;
        Ok(FusionStatus {
            sensor: SensorId::Star,
            outcome: out.outcome(gate),
            dof: 3,
            innov: innov.into(),
            innov_var: out.s_diag,
            nis: out.nis,
            age_s: win.as_ref().map_or(0.0, |w| w.age_s),
        })
    }

    fn fuse_vector(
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
        let k = if libm::fabsf(r.x) <= libm::fabsf(r.y) && libm::fabsf(r.x) <= libm::fabsf(r.z) {
            0
        } else if libm::fabsf(r.y) <= libm::fabsf(r.z) {
            1
        } else {
            2
        };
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
        let out = fuse(st, &self.cfg, win.as_ref(), dx, |p, x| {
            vector_kernel(
                p,
                (x, n, own.as_ref()),
                &h,
                hb.as_ref(),
                r_var,
                &innov,
                gate,
            )
        })?;
        let inv_l = rsqrt_near_one(l2);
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
        })
    }
}

/// What a fusion kernel found: NIS, diag S, and — when the gate passed, and the
/// covariance was updated in place — the state correction.
struct KernelOut {
    nis: f32,
    s_diag: [f32; 3],
    correction: Option<[f32; 6]>,
}

impl KernelOut {
    /// Fused or gated, with the test ratio against `gate`.
    fn outcome(&self, gate: f32) -> Outcome {
        let test_ratio = self.nis / gate;
        if self.correction.is_some() {
            Outcome::Fused { test_ratio }
        } else {
            Outcome::Gated { test_ratio }
        }
    }
}

/// One fusion on the state: the kernel on P (or, for a late measurement, on `P − Q_w`,
/// [`with_window`]); when it fused, the correction is added to the set's `dx`, the
/// settle time moves to now, and a late fusion — whose change of coordinates can lose
/// definiteness in f32 when many late solutions meet a bias still degrees per second
/// uncertain — is checked positive definite (`Err(Numerical)` sends the caller down
/// the recovery path). Inlined into both callers, as the code it replaced was.
#[inline(always)]
fn fuse(
    st: &mut State,
    cfg: &FilterConfig,
    win: Option<&Window>,
    dx: &mut [f32; 6],
    kernel: impl FnOnce(&mut Cov, &mut Consider) -> Result<KernelOut, FilterError>,
) -> Result<KernelOut, FilterError> {
    let q_w = win.map(|w| window_noise(w, cfg, st));
    let out = with_window(&mut st.p, &mut st.x, q_w.as_ref(), kernel)?;
    if let Some(corr) = out.correction {
        st.t_settled_us = st.t_us;
        if win.is_some() && !cov_positive_definite(&st.p) {
            return Err(FilterError::Numerical);
        }
        for (x, c) in dx.iter_mut().zip(corr.iter()) {
            *x += c;
        }
    }
    Ok(out)
}

/// The star-tracker update, `H = [I, H_β]`, on the (windowed) covariance `p`.
///
/// In the coordinates `z = [δα + H_β δβ, δβ]` the tracker sees `H = [I 0]`; there
/// `P_zz⁺ = M P_zz`, `P_zβ⁺ = M P_zβ` with `M = R S⁻¹`, `P_ββ⁺ = P_ββ − P_zβᵀ S⁻¹ P_zβ`,
/// and the correction is `[innov − R S⁻¹ innov, P_zβᵀ S⁻¹ innov]`; then back to δx.
fn star_kernel(
    p: &mut Cov,
    (x, n): (&mut Consider, usize),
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

/// The vector-sensor update: two rows `H_j = [h_j, hb_j]`, `R = r_var I₂`; a rank-2
/// symmetric downdate `P ← P − K S Kᵀ = P − K Uᵀ`.
/// A vector sensor's measurement variance per tangent axis: `white + lin (h₁ᵀ P_αα h₁ +
/// h₂ᵀ P_αα h₂)`.
#[derive(Clone, Copy)]
struct TangentNoise {
    white: f32,
    lin: f32,
}

fn vector_kernel(
    p: &mut Cov,
    (x, n, own): (&mut Consider, usize, Option<&OwnError>),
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

/// `Q_w`, the process noise of a late measurement's window that P certainly still
/// holds: over the whole window when nothing was fused (or reset) inside it, otherwise
/// only since the last fusion (module docs). Then `P − Q_w` is the propagated covariance
/// of that instant, positive semi-definite by construction.
fn window_noise(w: &Window, cfg: &FilterConfig, st: &State) -> Cov {
    let g = cfg.gyro;
    let (sv2, su2) = (
        g.arw_rad_sqrt_s * g.arw_rad_sqrt_s,
        g.rrw_rad_s_sqrt_s * g.rrw_rad_s_sqrt_s,
    );
    let since = st.t_us.saturating_sub(st.t_settled_us) as u32 as f32 * 1e-6;
    let t = if since < w.age_s { since } else { w.age_s };
    let share = if w.age_s > 0.0 { t / w.age_s } else { 0.0 };
    Cov {
        a: Mat3::identity() * (sv2 * t + su2 * t * t * t / 3.0),
        b: w.w * (-0.5 * su2 * t * share),
        c: Mat3::identity() * (su2 * t),
    }
}

/// Run `kernel` on P itself (on-time measurement), or on `P̃ = P − Q_w` and set
/// `P = P̃⁺ + Q_w` if it fused (late measurement). A gated or refused measurement
/// leaves P exactly as it was.
fn with_window(
    p: &mut Cov,
    x: &mut Consider,
    q_w: Option<&Cov>,
    kernel: impl FnOnce(&mut Cov, &mut Consider) -> Result<KernelOut, FilterError>,
) -> Result<KernelOut, FilterError> {
    match q_w {
        None => kernel(p, x),
        Some(q) => {
            let mut pt = Cov {
                a: p.a - q.a,
                b: p.b - q.b,
                c: p.c - q.c,
            };
            let out = kernel(&mut pt, x)?;
            if out.correction.is_some() {
                *p = Cov {
                    a: pt.a + q.a,
                    b: pt.b + q.b,
                    c: pt.c + q.c,
                };
            }
            Ok(out)
        }
    }
}

/// `P ← Φ P Φᵀ + Q` with `Φ = [[I, −F], [0, I]]`, `Q₁₂ = −k₁₂ F`, upper triangles only.
///
/// With `T = F P_ββ` and `M = F (P_αβ − ½T)ᵀ`:
/// `P_αα ← P_αα − M − Mᵀ + q₁₁ I` (`= P_αα − F P_αβᵀ − P_αβ Fᵀ + F P_ββ Fᵀ + q₁₁ I`),
/// `P_αβ ← P_αβ − T − k₁₂ F`, `P_ββ ← P_ββ + q₂₂ I`.
fn propagate_cov(p: &mut Cov, f: &Mat3, q11: f32, k12: f32, q22: f32) {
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

/// Hold each diagonal element of P at its ceiling by scaling its row and column
/// (`D P D` with `D` diagonal keeps P positive definite); returns how many were held.
fn ceiling(p: &mut Cov, x: &mut Consider, n_corr: usize, ceil: &[f32; 2]) -> u32 {
    let mut n = 0;
    for i in 0..3 {
        if p.a[(i, i)] > ceil[0] {
            let s = sqrt(ceil[0] / p.a[(i, i)]);
            for j in 0..3 {
                p.a[(i, j)] *= s;
                p.a[(j, i)] *= s;
                p.b[(i, j)] *= s;
            }
            for col in x.a.iter_mut().take(n_corr).flatten() {
                col[i] *= s;
            }
            n += 1;
        }
        if p.c[(i, i)] > ceil[1] {
            let s = sqrt(ceil[1] / p.c[(i, i)]);
            for j in 0..3 {
                p.c[(i, j)] *= s;
                p.c[(j, i)] *= s;
                p.b[(j, i)] *= s;
            }
            for col in x.b.iter_mut().take(n_corr).flatten() {
                col[i] *= s;
            }
            n += 1;
        }
    }
    n
}

/// After an update: every diagonal element finite and positive, raised to its floor.
fn condition(p: &mut Cov, floor: &[f32; 2], health: &mut Health) -> Result<(), RecoveryCause> {
    // The diagonal here (NaN fails `> 0` too); every entry once per set, in `update_into`.
    for i in 0..3 {
        let (a, c) = (p.a[(i, i)], p.c[(i, i)]);
        if a.is_nan() || c.is_nan() {
            return Err(RecoveryCause::NonFinite);
        }
        if !(a > 0.0 && c > 0.0) {
            return Err(RecoveryCause::NotPositiveDefinite);
        }
        if a < floor[0] {
            p.a[(i, i)] = floor[0];
            health.floors_applied = health.floors_applied.wrapping_add(1);
        }
        if c < floor[1] {
            p.c[(i, i)] = floor[1];
            health.floors_applied = health.floors_applied.wrapping_add(1);
        }
    }
    Ok(())
}

/// True when P is positive definite: an LDLᵀ factorisation of the 6×6 matrix with every
/// pivot positive (36 multiply-adds and 6 divisions, no square root).
fn cov_positive_definite(p: &Cov) -> bool {
    let mut a = [[0.0f32; 6]; 6];
    for i in 0..3 {
        for j in 0..3 {
            a[i][j] = p.a[(i, j)];
            a[i][3 + j] = p.b[(i, j)];
            a[3 + j][i] = p.b[(i, j)];
            a[3 + i][3 + j] = p.c[(i, j)];
        }
    }
    let mut l = [[0.0f32; 6]; 6];
    let mut d = [0.0f32; 6];
    for j in 0..6 {
        let mut dj = a[j][j];
        for k in 0..j {
            dj -= l[j][k] * l[j][k] * d[k];
        }
        if !(dj > 0.0 && dj.is_finite()) {
            return false;
        }
        d[j] = dj;
        let inv = 1.0 / dj;
        for i in j + 1..6 {
            let mut v = a[i][j];
            for k in 0..j {
                v -= l[i][k] * l[j][k] * d[k];
            }
            l[i][j] = v * inv;
        }
    }
    true
}

/// True when no element of P is NaN or ±Inf. With an FPU: the sum of the entries
/// (each far below 1e38) is finite exactly when every entry is — 20 additions and one
/// test. In soft float an addition costs ~100 instructions, so the exponent fields are
/// tested as integers instead.
fn cov_finite(p: &Cov) -> bool {
    #[cfg(any(target_abi = "eabihf", not(target_arch = "arm")))]
    {
        (p.a.sum() + p.b.sum() + p.c.sum()).is_finite()
    }
    #[cfg(not(any(target_abi = "eabihf", not(target_arch = "arm"))))]
    {
        let ok = |m: &Mat3| m.iter().all(|c| c.to_bits() & 0x7f80_0000 != 0x7f80_0000);
        ok(&p.a) && ok(&p.b) && ok(&p.c)
    }
}

/// The recovery path: P back to P₀ (the attitude and bias estimates are kept),
/// re-initialisation requested, the cause recorded.
fn recover(st: &mut State, cfg: &FilterConfig, health: &mut Health, cause: RecoveryCause) {
    st.p = initial_cov(cfg);
    st.x = Consider::zero();
    st.t_settled_us = st.t_us;
    if !(st.q.is_finite() && st.q.normalized().is_some()) {
        st.q = Quat::IDENTITY;
    }
    st.att = st.q.attitude_matrix();
    if !st.bias.iter().all(|c| c.is_finite()) {
        st.bias = Vec3::zeros();
    }
    health.recoveries = health.recoveries.wrapping_add(1);
    health.last_recovery = Some(cause);
    health.reinit_requested = true;
    health.trace_p = trace(&st.p);
}

/// The reset at the end of a set: `q ← q ⊗ [δα/2, 1] / √(1 + |δα|²/4)` (unit, since
/// `q` is), `β ← β + δβ`.
fn reset(st: &mut State, dx: &[f32; 6]) {
    let (da, db) = split(dx);
    let half = da * 0.5;
    // q ⊗ [h, 1] = [q4 h + q₁:₃ − q₁:₃ × h, q4 − q₁:₃·h] (Quat::mul with p = q).
    let q = Quat {
        v: st.q.v + half * st.q.w - st.q.v.cross(&half),
        w: st.q.w - st.q.v.dot(&half),
    };
    let k = 1.0 / sqrt(1.0 + half.norm_squared());
    st.q = Quat {
        v: q.v * k,
        w: q.w * k,
    }
    .canonical();
    st.att = st.q.attitude_matrix();
    st.bias += db;
}

fn initial_cov(cfg: &FilterConfig) -> Cov {
    let s = cfg.initial_sigma;
    Cov {
        a: Mat3::identity() * (s.attitude_rad * s.attitude_rad),
        b: Mat3::zeros(),
        c: Mat3::identity() * (s.bias_rad_s * s.bias_rad_s),
    }
}

fn trace(p: &Cov) -> f32 {
    p.a.trace() + p.c.trace()
}

/// `A(q̂) P_αα A(q̂)ᵀ`: the attitude covariance about body axes.
fn body_att_cov(st: &State) -> Mat3 {
    let ap = st.att * st.p.a;
    sym_from_fn(|i, j| ap.row(i).dot(&st.att.row(j)))
}

/// `Mᵀ b`: a sensor-frame direction in the body frame.
fn mounted_to_body(m: &[[f32; 3]; 3], b: &Vec3) -> Vec3 {
    Vec3::new(
        m[0][0] * b.x + m[1][0] * b.y + m[2][0] * b.z,
        m[0][1] * b.x + m[1][1] * b.y + m[2][1] * b.z,
        m[0][2] * b.x + m[1][2] * b.y + m[2][2] * b.z,
    )
}

/// A symmetric matrix from its upper triangle.
fn sym_from_fn(f: impl Fn(usize, usize) -> f32) -> Mat3 {
    let mut m = Mat3::zeros();
    for i in 0..3 {
        for j in i..3 {
            let v = f(i, j);
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
    }
    m
}

fn split(dx: &[f32; 6]) -> (Vec3, Vec3) {
    (
        Vec3::new(dx[0], dx[1], dx[2]),
        Vec3::new(dx[3], dx[4], dx[5]),
    )
}

/// `1/√x` for `x` in [2/3, 1] (the tangent basis length²): the first-order guess
/// `(3 − x)/2` and three Newton steps (relative error 5 %, 2e-5, then below f32
/// resolution) — no square root or division, for the telemetry scaling only.
fn rsqrt_near_one(x: f32) -> f32 {
    let mut r = 1.5 - 0.5 * x;
    r *= 1.5 - 0.5 * x * r * r;
    r *= 1.5 - 0.5 * x * r * r;
    r *= 1.5 - 0.5 * x * r * r;
    r
}

/// One Newton step towards unit norm, `q (3 − |q|²)/2`: exact to O((|q|² − 1)²), and a
/// product of two unit quaternions is unit to a few ulp.
fn renormalise(q: &Quat) -> Quat {
    let n2 = q.v.norm_squared() + q.w * q.w;
    let k = 1.5 - 0.5 * n2;
    Quat {
        v: q.v * k,
        w: q.w * k,
    }
}

/// A 3-vector from an array, refusing NaN and ±Inf.
fn finite3(a: &[f32; 3]) -> Result<Vec3, FilterError> {
    if a.iter().all(|c| c.is_finite()) {
        Ok(Vec3::from(*a))
    } else {
        Err(FilterError::NonFinite)
    }
}
