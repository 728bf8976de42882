//! Attitude without the gyro: what the application flies on when the IMU's gyro gives
//! no samples (mode [`crate::link::Mode::GyroLess`]; flight/README.md, "Gyro-less mode").
//!
//! - **Attitude** from each set of directions measured together — the sun sensors and
//!   the magnetometer on a tick — by QUEST, with Shuster's covariance
//!   ([`ekf_core::init::quest_covariance`]), and from each star solution on its own at its
//!   image time (the tracker's three axes, weighted so that their information is its
//!   1/σ² about each axis: no rate is needed to carry it to a tick). Between solutions
//!   the last one is carried on the rate below (once there is one) for at most
//!   [`HOLD_S`], its σ growing by the rate's σ times the time; a new set whose covariance
//!   is larger than the carried one's (the sun sensors and the field between two star
//!   solutions) does not replace it. Without a solution to carry, or when the
//!   directions leave a rotation unobserved (one direction only: the magnetometer in
//!   eclipse without a star tracker), the attitude is unknown.
//! - **Rate** from two solutions at least [`RATE_BASELINE_S`] apart, its σ from
//!   theirs and from how far it moved since the last rate beyond what their noise
//!   explains (a tumble turns the rate in body axes faster than any baseline can
//!   follow), so the first rate is only compared with, not used; without them, the part
//!   across the field from the field's rate of change, `ω⊥ = b × (A ṙ − ḃ) / |b|²`
//!   (`ḃ` in body axes, `ṙ` of the reference field; the `A ṙ` term only while the
//!   attitude is known).
//! - **B-dot**: `ḃ`, dB/dt in body axes, the least-squares slope of the last
//!   [`BDOT_SAMPLES`] magnetometer readings, for a detumble controller; with its 1σ
//!   from the readings' own noise.
//! - **False Sun**: a sun sensor lit by the Earth gives a direction the gate of a
//!   converged filter would refuse; here nothing holds an estimate, so a sun reading must
//!   first pass checks that need no attitude — the angle between it and the field
//!   against the angle between the Sun and field references ([`SUN_FIELD_GATE`]), and
//!   the two sun sensors' agreement ([`SUN_PAIR_GATE`]) — and then its residual
//!   ([`RESIDUAL_GATE`]) against the attitude carried to its tick (a star solution's,
//!   typically) or, without one, against the rest of its set when that fixes the
//!   attitude alone. A reading in the predicted eclipse never gets here (the
//!   application drops it). Each refusal is counted ([`FalseSun`]).

use ekf_core::init::{WeightedPair, quest, quest_covariance};
use ekf_core::math::{Mat3, Vec3, mat3_from_rows, normalize3};
use ekf_core::quat::Quat;
use ekf_core::{FilterConfig, StarMeasurement, VectorMeasurement};

/// Magnetometer readings the B-dot slope is fitted over (2 s at 20 Hz).
pub const BDOT_SAMPLES: usize = 40;
/// A gap between magnetometer readings longer than this starts the B-dot fit again, s.
pub const BDOT_MAX_GAP_S: f32 = 0.5;
/// Readings the B-dot fit needs before it is reported.
pub const BDOT_MIN_SAMPLES: usize = 10;
/// Shortest time between the two solutions a rate is taken from, s.
pub const RATE_BASELINE_S: f32 = 2.0;
/// Longest time a solution is carried forward on the rate, s.
pub const HOLD_S: f32 = 2.0;
/// A sun reading is refused when its angle to the measured field differs from the
/// references' Sun–field angle by more than this many 1σ of the difference (`σ² = σ_sun²
/// + σ_field²`, the in-plane error of each direction): 0.27 % of good readings.
pub const SUN_FIELD_GATE: f32 = 3.0;
/// Two sun readings disagree when the angle between them exceeds this many
/// `√(σ₁² + σ₂²)`: √13.8, the χ²(2) point at 0.999 (the angle is the length of a
/// two-dimensional error).
pub const SUN_PAIR_GATE: f32 = 3.715;
/// A sun reading whose residual against the solution of the rest of its set exceeds
/// this many σ is refused (χ²(2) at 0.999, as [`SUN_PAIR_GATE`]).
pub const RESIDUAL_GATE: f32 = 3.715;

/// Sun readings the false-Sun checks refused, by check.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FalseSun {
    /// Angle to the field off the references' ([`SUN_FIELD_GATE`]).
    pub field_angle: u32,
    /// Disagreed with the other sun sensor ([`SUN_PAIR_GATE`]).
    pub pair: u32,
    /// Residual against the rest of the set's solution ([`RESIDUAL_GATE`]).
    pub residual: u32,
}

/// Bits of [`Solution::sensors`].
pub mod used {
    /// Sun sensor 1.
    pub const SUN1: u8 = 1;
    /// Sun sensor 2.
    pub const SUN2: u8 = 2;
    /// The magnetometer.
    pub const MAG: u8 = 4;
    /// The star tracker.
    pub const STAR: u8 = 8;
}

/// One gyro-less attitude.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Solution {
    /// Time of the directions, µs (board clock).
    pub t_us: u64,
    /// Attitude ECI → body.
    pub q: Quat,
    /// Covariance of the body-frame attitude error, rad².
    pub p: Mat3,
    /// The sensors used ([`used`] bits).
    pub sensors: u8,
}

/// One direction for QUEST.
#[derive(Clone, Copy, Debug)]
struct Obs {
    b: Vec3,
    r: Vec3,
    sigma: f32,
    sensor: u8,
}

/// What the gyro-less mode reports on a tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Report {
    /// Attitude ECI → body and its 1σ per body axis, rad, when known.
    pub attitude: Option<([f32; 4], [f32; 3])>,
    /// Body rate, rad/s, its 1σ per axis, and whether it is only the part across the
    /// field (from B-dot; the component along the field is unobserved and reported 0).
    pub rate: Option<([f32; 3], [f32; 3], bool)>,
    /// dB/dt in body axes, T/s.
    pub bdot_t_s: Option<[f32; 3]>,
}

/// The gyro-less mode's state.
#[derive(Debug, Default)]
pub struct GyroLess {
    field: heapless::Deque<(u64, [f32; 3]), BDOT_SAMPLES>,
    /// The field reading's 1σ per axis, T.
    field_sigma_t: f32,
    /// The reference field's last value and its rate, ECI, T and T/s.
    ref_field: Option<(u64, Vec3)>,
    ref_rate: Option<Vec3>,
    solution: Option<Solution>,
    anchor: Option<Solution>,
    /// Rate and its 1σ, body axes, rad/s, and the time of the later solution.
    rate: Option<(Vec3, Vec3, u64)>,
    /// The last rate taken from two solutions, whether or not yet trusted.
    last_rate: Option<Vec3>,
    false_sun: FalseSun,
}

fn secs(later_us: u64, earlier_us: u64) -> f32 {
    (later_us.saturating_sub(earlier_us) as f64 * 1e-6) as f32
}

fn v3(a: &[f32; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

fn angle(a: &Vec3, b: &Vec3) -> f32 {
    libm::acosf(a.dot(b).clamp(-1.0, 1.0))
}

impl GyroLess {
    /// A fresh state: no attitude, no rate, no field history.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Forget the attitude, the rate and the field history (the counters stay).
    pub fn clear(&mut self) {
        *self = GyroLess {
            false_sun: self.false_sun,
            ..GyroLess::default()
        };
    }

    /// The false-Sun refusals so far.
    #[must_use]
    pub fn false_sun(&self) -> FalseSun {
        self.false_sun
    }

    /// The last solution.
    #[must_use]
    pub fn solution(&self) -> Option<&Solution> {
        self.solution.as_ref()
    }

    /// A magnetometer reading (body axes, T, 1σ per axis `sigma_t`) at `t_us`, and the
    /// reference field (ECI, T) at that time when on-board references exist.
    pub fn push_field(&mut self, t_us: u64, b_t: [f32; 3], sigma_t: f32, ref_t: Option<[f32; 3]>) {
        if let Some(&(last, _)) = self.field.back()
            && (t_us <= last || secs(t_us, last) > BDOT_MAX_GAP_S)
        {
            self.field.clear();
        }
        if self.field.is_full() {
            self.field.pop_front();
        }
        let _ = self.field.push_back((t_us, b_t));
        self.field_sigma_t = sigma_t;
        self.ref_rate = None;
        if let Some(r) = ref_t.map(|r| v3(&r)) {
            if let Some((t0, r0)) = self.ref_field {
                let dt = secs(t_us, t0);
                if dt > 0.0 && dt <= BDOT_MAX_GAP_S {
                    self.ref_rate = Some((r - r0) / dt);
                }
            }
            self.ref_field = Some((t_us, r));
        } else {
            self.ref_field = None;
        }
    }

    /// B-dot and the field at the newest reading, body axes (T/s, T), and the slope's
    /// 1σ per axis (T/s): the least-squares line through the readings kept.
    fn bdot(&self) -> Option<(Vec3, Vec3, f32)> {
        let n = self.field.len();
        let &(t_end, _) = self.field.back()?;
        if n < BDOT_MIN_SAMPLES {
            return None;
        }
        // Times relative to the newest reading, s, so f32 keeps their resolution.
        let t = |u: u64| -(secs(t_end, u));
        let mean_t = self.field.iter().map(|(u, _)| t(*u)).sum::<f32>() / n as f32;
        let mean_b = self.field.iter().fold(Vec3::zeros(), |a, (_, b)| a + v3(b)) / n as f32;
        let (mut stt, mut stb) = (0.0f32, Vec3::zeros());
        for (u, b) in &self.field {
            let dt = t(*u) - mean_t;
            stt += dt * dt;
            stb += (v3(b) - mean_b) * dt;
        }
        if stt <= 0.0 {
            return None;
        }
        let slope = stb / stt;
        Some((
            slope,
            mean_b - slope * mean_t,
            self.field_sigma_t / libm::sqrtf(stt),
        ))
    }

    /// One tick's directions: the sun readings `suns`, the magnetometer `mag` and the
    /// star solution `star` (tagged at its image time), at board time `t_us`, with the
    /// mountings and noise figures of `cfg`. Solves when they fix the attitude.
    pub fn update(
        &mut self,
        t_us: u64,
        cfg: &FilterConfig,
        suns: &[VectorMeasurement],
        mag: Option<&VectorMeasurement>,
        star: Option<&StarMeasurement>,
    ) -> Option<Solution> {
        // The star solution on its own, at its image time: it needs no rate to be
        // carried to the tick, and fixes the attitude alone.
        let mut out = star.and_then(|s| {
            let (q, p) = solve(&star_obs(cfg, s))?;
            let sol = Solution {
                t_us: s.t_us,
                q,
                p,
                sensors: used::STAR,
            };
            self.accept(sol);
            Some(sol)
        });
        let mut sun: heapless::Vec<Obs, 2> = heapless::Vec::new();
        for m in suns.iter().take(2) {
            let bit = if m.slot == 1 { used::SUN2 } else { used::SUN1 };
            if let Some(o) = vector_obs(cfg, m, bit) {
                let _ = sun.push(o);
            }
        }
        let mag = mag.and_then(|m| vector_obs(cfg, m, used::MAG));
        self.check_suns(&mut sun, mag.as_ref());
        self.check_against_carried(&mut sun, t_us);
        let mut set: heapless::Vec<Obs, 6> = heapless::Vec::new();
        for o in sun.iter().chain(mag.iter()) {
            let _ = set.push(*o);
        }
        if let Some((q, p)) = self.solve_checked(&mut set) {
            let sol = Solution {
                t_us,
                q,
                p,
                sensors: set.iter().fold(0, |a, o| a | o.sensor),
            };
            self.accept(sol);
            out = Some(sol);
        }
        out
    }

    /// The residual check of the sun readings against the attitude carried to `t_us`
    /// (a star solution's, typically), when there is one: the sets it comes from do
    /// not include these readings.
    fn check_against_carried(&mut self, sun: &mut heapless::Vec<Obs, 2>, t_us: u64) {
        let Some((q, sigma)) = self.carried(t_us) else {
            return;
        };
        let a = q.attitude_matrix();
        let before = sun.len();
        sun.retain(|o| angle(&o.b, &(a * o.r)) <= RESIDUAL_GATE * libm::hypotf(o.sigma, sigma));
        let refused = (before - sun.len()) as u32;
        self.false_sun.residual = self.false_sun.residual.wrapping_add(refused);
    }

    /// The attitude-free checks on the sun readings against the measured field `mag`.
    fn check_suns(&mut self, sun: &mut heapless::Vec<Obs, 2>, mag: Option<&Obs>) {
        // Each reading's Sun–field angle test statistic (σ units).
        let mut ratio: heapless::Vec<f32, 2> = heapless::Vec::new();
        if let Some(m) = mag {
            let mut i = 0;
            while i < sun.len() {
                let k = sun_field_ratio(&sun[i], m);
                if k > SUN_FIELD_GATE {
                    sun.remove(i);
                    self.false_sun.field_angle = self.false_sun.field_angle.wrapping_add(1);
                } else {
                    let _ = ratio.push(k);
                    i += 1;
                }
            }
        }
        if sun.len() == 2 {
            let limit = SUN_PAIR_GATE * libm::hypotf(sun[0].sigma, sun[1].sigma);
            if angle(&sun[0].b, &sun[1].b) > limit {
                if ratio.len() == 2 {
                    // Keep the one that agrees better with the field.
                    let worse = usize::from(ratio[1] > ratio[0]);
                    sun.remove(worse);
                    self.false_sun.pair = self.false_sun.pair.wrapping_add(1);
                } else {
                    sun.clear();
                    self.false_sun.pair = self.false_sun.pair.wrapping_add(2);
                }
            }
        }
    }

    /// QUEST on `set`; then, when the rest of the set fixes the attitude without it,
    /// the sun reading with the largest residual is refused if that exceeds
    /// [`RESIDUAL_GATE`], and the set solved again.
    fn solve_checked(&mut self, set: &mut heapless::Vec<Obs, 6>) -> Option<(Quat, Mat3)> {
        let (q, p) = solve(set)?;
        let a = q.attitude_matrix();
        let mut worst: Option<(usize, f32)> = None;
        for (i, o) in set.iter().enumerate() {
            if o.sensor & (used::SUN1 | used::SUN2) == 0 {
                continue;
            }
            let k = angle(&o.b, &(a * o.r)) / o.sigma;
            if k > RESIDUAL_GATE && worst.is_none_or(|(_, w)| k > w) {
                worst = Some((i, k));
            }
        }
        let Some((i, _)) = worst else {
            return Some((q, p));
        };
        let mut rest = set.clone();
        rest.remove(i);
        match solve(&rest) {
            Some(sol) => {
                self.false_sun.residual = self.false_sun.residual.wrapping_add(1);
                *set = rest;
                Some(sol)
            }
            None => Some((q, p)),
        }
    }

    /// The last solution carried to `t_us` on the rate, and the largest 1σ of its axes;
    /// `None` past [`HOLD_S`], or past its own tick without a rate.
    fn carried(&self, t_us: u64) -> Option<(Quat, f32)> {
        let s = self.solution?;
        let dt = secs(t_us, s.t_us);
        let (w, sw) = match self.rate_at(t_us) {
            Some(r) => r,
            None if dt > 0.0 => return None,
            None => (Vec3::zeros(), 0.0),
        };
        if dt > HOLD_S {
            return None;
        }
        let q = Quat::from_rotation_vector(&(w * dt))
            .mul(&s.q)
            .normalized()?
            .canonical();
        let big = (0..3).fold(0.0f32, |m, i| m.max(s.p[(i, i)]));
        Some((q, carried_sigma(big, sw, dt)))
    }

    /// The rate and the largest of its per-axis σ, while it is no older than two
    /// baselines at `t_us`.
    fn rate_at(&self, t_us: u64) -> Option<(Vec3, f32)> {
        self.rate
            .filter(|(_, _, t)| secs(t_us, *t) <= 2.0 * RATE_BASELINE_S)
            .map(|(w, sw, _)| (w, sw.max()))
    }

    /// The last solution carried to `t_us` on the rate: its covariance's trace, rad².
    fn carried_trace(&self, t_us: u64) -> Option<f32> {
        let s = self.solution?;
        let dt = secs(t_us, s.t_us);
        if dt > HOLD_S {
            return None;
        }
        let sw = match self.rate_at(t_us) {
            Some((_, sw)) => sw,
            None if dt > 0.0 => return None,
            None => 0.0,
        };
        Some(
            (0..3)
                .map(|i| {
                    let c = carried_sigma(s.p[(i, i)], sw, dt);
                    c * c
                })
                .sum(),
        )
    }

    /// Keep a new solution, unless the last one carried forward is the more accurate
    /// (a sun-and-field set between two star solutions); a rate from it and the anchor
    /// once they are far enough apart.
    fn accept(&mut self, sol: Solution) {
        if self
            .carried_trace(sol.t_us)
            .is_some_and(|c| c < sol.p.trace())
        {
            return;
        }
        match self.anchor {
            Some(a) if sol.t_us > a.t_us => {
                let dt = secs(sol.t_us, a.t_us);
                if dt >= RATE_BASELINE_S {
                    if dt <= 2.0 * RATE_BASELINE_S {
                        let w = rotation_vector(&sol.q.mul(&a.q.inverse())) / dt;
                        // The rate is an average over the baseline: how far it moved
                        // since the last one (a tumble's nutation turns it in body
                        // axes) counts in its σ, with the solutions' own noise.
                        let noise = Vec3::from_fn(|i, _| (sol.p[(i, i)] + a.p[(i, i)]) / (dt * dt));
                        // The first rate has nothing to be compared with: it only
                        // starts the comparison, and carries nothing.
                        if let Some(w0) = self.last_rate {
                            // A change the two rates' own noise explains (χ²(3) at
                            // 0.99, 11.34, of their summed per-axis variance) is none.
                            let d2 = (w - w0).norm_squared();
                            let moved2 = if d2 > 11.34 * 2.0 * noise.sum() / 3.0 {
                                d2
                            } else {
                                0.0
                            };
                            let sw = noise.map(|n| libm::sqrtf(n + moved2));
                            self.rate = Some((w, sw, sol.t_us));
                        }
                        self.last_rate = Some(w);
                    }
                    self.anchor = Some(sol);
                }
            }
            _ => self.anchor = Some(sol),
        }
        self.solution = Some(sol);
    }

    /// What to report at board time `now_us`.
    #[must_use]
    pub fn report(&self, now_us: u64) -> Report {
        let bdot = self.bdot();
        let rate_fresh = self
            .rate
            .filter(|(_, _, t)| secs(now_us, *t) <= 2.0 * RATE_BASELINE_S);
        let attitude = self.carried(now_us).map(|(q, _)| q).and_then(|q| {
            let s = self.solution?;
            let dt = secs(now_us, s.t_us);
            let sw = self.rate_at(now_us).map_or(0.0, |(_, sw)| sw);
            let sigma = core::array::from_fn(|i| carried_sigma(s.p[(i, i)], sw, dt));
            Some((q.to_array(), sigma))
        });
        let rate = match (rate_fresh, bdot) {
            (Some((w, sw, _)), _) => Some((w.into(), sw.into(), false)),
            (None, Some((bd, b, sbd))) => self.field_rate(&bd, &b, sbd, attitude),
            _ => None,
        };
        Report {
            attitude,
            rate,
            bdot_t_s: bdot.map(|(bd, _, _)| bd.into()),
        }
    }

    /// `ω⊥ = b × (A ṙ − ḃ) / |b|²` and its 1σ, the `A ṙ` term while `attitude` is known.
    fn field_rate(
        &self,
        bdot: &Vec3,
        b: &Vec3,
        sigma_bdot: f32,
        attitude: Option<([f32; 4], [f32; 3])>,
    ) -> Option<([f32; 3], [f32; 3], bool)> {
        let b2 = b.norm_squared();
        if b2.is_nan() || b2 <= 0.0 {
            return None;
        }
        let ar = match (attitude, self.ref_rate) {
            (Some((q, _)), Some(rr)) => Quat::from_array(q).attitude_matrix() * rr,
            _ => Vec3::zeros(),
        };
        let w = b.cross(&(ar - bdot)) / b2;
        let s = sigma_bdot / libm::sqrtf(b2);
        w.iter()
            .all(|x| x.is_finite())
            .then(|| (w.into(), [s; 3], true))
    }
}

/// The Sun–field angle test statistic of a sun reading against the field reading, in
/// σ of the difference.
fn sun_field_ratio(s: &Obs, m: &Obs) -> f32 {
    let d = libm::fabsf(angle(&s.b, &m.b) - angle(&s.r, &m.r));
    d / libm::hypotf(s.sigma, m.sigma)
}

/// Whether a sun reading passes the Sun–field angle check against a magnetometer
/// reading ([`SUN_FIELD_GATE`]); `false` when either cannot be read as a direction.
/// For a start of the filter from the two, which no gate protects.
#[must_use]
pub fn sun_agrees_with_field(
    cfg: &FilterConfig,
    sun: &VectorMeasurement,
    mag: &VectorMeasurement,
) -> bool {
    match (
        vector_obs(cfg, sun, used::SUN1),
        vector_obs(cfg, mag, used::MAG),
    ) {
        (Some(s), Some(m)) => sun_field_ratio(&s, &m) <= SUN_FIELD_GATE,
        _ => false,
    }
}

/// The rotation vector of `d` (rad, the whole angle: at 30 °/s two solutions 2 s apart
/// are 60° apart, where `2·vec(d)` would be 4.5 % short).
fn rotation_vector(d: &Quat) -> Vec3 {
    let d = d.canonical();
    let s = d.v.norm();
    if s < 1e-6 {
        return d.v * 2.0;
    }
    d.v * (2.0 * libm::atan2f(s, d.w) / s)
}

/// 1σ of a solution of variance `p` carried `dt` s on a rate of 1σ `sw`: the two add,
/// not in quadrature, as the rate was taken from this solution and errs with it (the
/// carried error is `e (1 + dt/T) − e₀ dt/T` for a rate from `e₀` and `e` over `T`).
fn carried_sigma(p: f32, sw: f32, dt: f32) -> f32 {
    libm::sqrtf(p) + sw * dt
}

/// The star solution as three directions, the tracker's axes, weighted so that their
/// information is the tracker's (1/σ² about each of its axes).
fn star_obs(cfg: &FilterConfig, s: &StarMeasurement) -> heapless::Vec<Obs, 3> {
    let mut out = heapless::Vec::new();
    let Some(q_t) = Quat::from_array(s.q_eci_to_tracker).normalized() else {
        return out;
    };
    let c = mat3_from_rows(&cfg.star.dcm_body_to_tracker);
    let a_body = c.transpose() * q_t.attitude_matrix();
    let info: [f32; 3] = core::array::from_fn(|j| {
        let sj = cfg.star.sigma_rad[j];
        1.0 / (sj * sj)
    });
    let total = info[0] + info[1] + info[2];
    for j in 0..3 {
        // w_j with Σ_{k≠j} w_k = info_j: w_j = (Σ info)/2 − info_j.
        let wj = (0.5 * total - info[j]).max(1e-6 * total);
        let b = c.row(j).transpose();
        let _ = out.push(Obs {
            b,
            r: a_body.transpose() * b,
            sigma: 1.0 / libm::sqrtf(wj),
            sensor: used::STAR,
        });
    }
    out
}

/// A sun or magnetometer measurement as a body direction, with the 1σ a snapshot
/// should give it: the white and the correlated parts together (a single reading does
/// not average the correlated part away).
fn vector_obs(cfg: &FilterConfig, m: &VectorMeasurement, sensor: u8) -> Option<Obs> {
    let vc = cfg.vector_sensors.get(usize::from(m.slot))?.as_ref()?;
    let c = mat3_from_rows(&vc.dcm_body_to_sensor);
    let b = c.transpose() * normalize3(&v3(&m.dir_sensor))?;
    let r = normalize3(&v3(&m.ref_eci))?;
    let white = m.sigma_rad.unwrap_or(vc.sigma_rad);
    let corr = vc.correlated.map_or(0.0, |c| c.sigma_rad);
    let sigma = libm::hypotf(white, corr);
    (sigma.is_finite() && sigma > 0.0).then_some(Obs {
        b,
        r,
        sigma,
        sensor,
    })
}

/// QUEST and its covariance over `set`, weights `1/σ²`.
fn solve(set: &[Obs]) -> Option<(Quat, Mat3)> {
    let mut pairs: heapless::Vec<WeightedPair, 6> = heapless::Vec::new();
    for o in set {
        let _ = pairs.push(WeightedPair {
            b: o.b,
            r: o.r,
            weight: 1.0 / (o.sigma * o.sigma),
        });
    }
    let q = quest(&pairs).ok()?;
    let p = quest_covariance(&pairs, &q).ok()?;
    Some((q, p))
}
