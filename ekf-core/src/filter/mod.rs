//! The multiplicative quaternion EKF around one [`Mekf`], by phase: `propagation`
//! (the gyro step), `update` (a measurement set), `star` and `vector` (each sensor's
//! residual and kernel), `late` (measurements older than the clock), `consider`
//! (correlated sensor errors), `recovery` (keeping P sound).
//!
//! The equations, why the attitude error is taken in ECI axes, and their sources are
//! in the repository's `docs/filter.md`, included below.
#![doc = include_str!("../../../docs/filter.md")]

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

mod consider;
mod gyro_cal;
mod late;
mod propagation;
mod recovery;
mod star;
mod update;
mod vector;

use consider::decay;
pub use gyro_cal::{
    GYRO_CAL_TERMS, GYRO_CORRECTION_LIMITS, GyroCalibration, RATE_SMOOTHING_S,
    RATE_THRESHOLD_SIGMAS, gyro_correction_in_range,
};
use gyro_cal::{GyroCal, Rows};
use late::{StrongFusions, window_noise, with_window};
use recovery::{
    ceiling, condition, cov_finite, cov_positive_definite, initial_cov, recover, reset,
};
use update::{Gain, KernelOut, fuse};
use vector::mounted_to_body;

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
/// [`Mekf::with_history`] takes another length (e.g. 75 for the default 0.75 s
/// latency limit over a 100 Hz gyro). Each sample costs 16 bytes.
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
    /// Time of the last initialisation, covariance reset or ceiling: a late window
    /// counts the process noise from then at the earliest.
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
    age_us: u64,
}

/// A multiplicative quaternion extended Kalman filter (MEKF) for attitude and gyro
/// bias, f32, fixed memory (docs/filter.md).
///
/// Call order: [`Mekf::new`], one of the `init_*` functions, then per gyro sample
/// [`Mekf::propagate`] with its time stamp, and [`Mekf::update`] with whatever
/// measurements are ready. Time is absolute, in µs ([`crate::time`]).
///
/// `H` is the number of gyro samples kept for late measurements ([`HISTORY_LEN`]).
///
/// `repr(C)` keeps the declared order: the fields every step reads first, within a
/// load instruction's immediate offset of the filter's address on Cortex-M, and the
/// large gyro-calibration block, unused by the six-state filter, last.
#[derive(Clone, Debug)]
#[repr(C)]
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
    /// The tangent-basis axis each vector-sensor slot used last (`u8::MAX`: none yet).
    tangent_axis: [u8; crate::config::MAX_VECTOR_SENSORS],
    /// [`FilterConfig::max_dt_s`] and [`FilterConfig::max_latency_s`] in µs.
    max_dt_us: u64,
    max_latency_us: u64,
    corr: Correlated,
    health: Health,
    state: Option<State>,
    history: Deque<Step, H>,
    /// What the last update did.
    report: UpdateReport,
    /// The gyro-calibration states (inert when not configured); kept across
    /// re-initialisations.
    cal: GyroCal,
    /// The last strong fusions, for a late window's noise; restarted with the state.
    fusions: StrongFusions,
}

impl Mekf<HISTORY_LEN> {
    /// A filter for `cfg` keeping [`HISTORY_LEN`] gyro samples, not yet initialised.
    pub fn new(cfg: FilterConfig) -> Result<Mekf, ConfigError> {
        Mekf::with_history(cfg)
    }
}

impl<const H: usize> Mekf<H> {
    /// A filter for `cfg` keeping `H` gyro samples, not yet initialised:
    /// `Mekf::<75>::with_history(cfg)`. Refused with [`ConfigError::HistoryTooShort`]
    /// when `H` samples at [`FilterConfig::gyro_period_s`] do not reach
    /// [`FilterConfig::max_latency_s`] back.
    pub fn with_history(cfg: FilterConfig) -> Result<Mekf<H>, ConfigError> {
        cfg.validate()?;
        let needed = cfg.history_needed();
        if usize::from(needed) > H {
            return Err(ConfigError::HistoryTooShort { needed });
        }
        let (gate3, gate2) = cfg.gate_thresholds();
        let q_mount = star_mount_quat(&cfg.star.dcm_body_to_tracker)?;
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
            report: UpdateReport::default(),
            tangent_axis: [u8::MAX; crate::config::MAX_VECTOR_SENSORS],
            cal: GyroCal::new(&cfg),
            fusions: StrongFusions::new(),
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

    /// Set the gyro correction `N̂` (a ground calibration, a telecommand), terms by
    /// [`GYRO_CAL_TERMS`]: scale factors (fraction) then misalignments (rad). With
    /// the states configured this replaces their estimate and keeps their covariance;
    /// without, it is a fixed correction of every rate from now on. Refused, with
    /// nothing changed, unless [`gyro_correction_in_range`]: every term finite, each
    /// scale factor within ±5 % and each misalignment within ±0.01 rad.
    pub fn set_gyro_calibration(&mut self, terms: [f32; 9]) -> Result<(), ConfigError> {
        if !gyro_correction_in_range(&terms) {
            return Err(ConfigError::GyroCalibration);
        }
        self.cal.set(terms);
        Ok(())
    }

    /// Replace the star tracker's mounting (body → tracker, row-major) in flight (a
    /// telecommand after an alignment calibration), keeping the estimate; refused,
    /// with nothing changed, unless `dcm` is a proper rotation.
    pub fn set_star_mounting(&mut self, dcm: [[f32; 3]; 3]) -> Result<(), ConfigError> {
        let mut cfg = self.cfg;
        cfg.star.dcm_body_to_tracker = dcm;
        cfg.validate()?;
        let q_mount = star_mount_quat(&dcm)?;
        self.cfg = cfg;
        self.q_mount = q_mount;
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
        // A re-initialisation keeps what the filter learnt of the gyro's calibration,
        // with its initial uncertainty.
        self.cal.reset_cov();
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
        self.fusions = StrongFusions::new();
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
            rate_rad_s: self.cal.correct(&(st.last_gyro - st.bias)).into(),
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

    /// The gyro scale-factor and misalignment correction with its 1σ, when the
    /// configuration carries those states or one was set, and the filter is
    /// initialised.
    #[must_use]
    pub fn gyro_calibration(&self) -> Option<GyroCalibration> {
        self.state.as_ref()?;
        if !self.cal.correcting {
            return None;
        }
        Some(GyroCalibration {
            terms: self.cal.n,
            sigma: self.cal.sigma(),
        })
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
}

/// The star-tracker mounting as a quaternion, `A(q) = C`.
fn star_mount_quat(dcm: &[[f32; 3]; 3]) -> Result<Quat, ConfigError> {
    Quat::from_attitude_matrix(&mat3_from_rows(dcm)).ok_or(ConfigError::StarMounting)
}

fn trace(p: &Cov) -> f32 {
    p.a.trace() + p.c.trace()
}

/// `A(q̂) P_αα A(q̂)ᵀ`: the attitude covariance about body axes.
fn body_att_cov(st: &State) -> Mat3 {
    let ap = st.att * st.p.a;
    sym_from_fn(|i, j| ap.row(i).dot(&st.att.row(j)))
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

/// `1/√x` for `x` in [1/3, 1] (the tangent basis length²): the first-order guess
/// `(3 − x)/2` and four Newton steps (relative error at x = ⅓ after each: 7 %, 8e-3,
/// 9e-5, then at f32 resolution) — no square root or division, for the telemetry
/// scaling only.
#[inline(always)]
fn rsqrt_near_one(x: f32) -> f32 {
    let mut r = 1.5 - 0.5 * x;
    r *= 1.5 - 0.5 * x * r * r;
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
