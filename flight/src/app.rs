//! The flight application: one tick per IMU data-ready sample.
//!
//! ## The tick
//!
//! 1. Read the IMU sample that raised data-ready; propagate the filter to its time.
//! 2. Poll the sensors whose turn it is: the SS-411s every [`AppConfig::sun_every`]
//!    ticks, the star tracker once a solution period (see [`AppConfig::star_every`]).
//!    These NSP exchanges come after propagation, so a slow one delays only the
//!    fusion and telemetry of its own tick, never the attitude propagation.
//! 3. Fuse what is ready: the sun vectors (tagged with this tick's time), the star
//!    solution (tagged with the tracker's image time, so fused late and exactly — see
//!    `ekf-core`'s late fusion), and the magnetometer of this sample, against the
//!    on-board Sun and field models at the measurement's time.
//! 4. Emit telemetry: attitude every tick; sensors, health and application status
//!    every [`AppConfig::housekeeping_every`] ticks.
//!
//! ## Modes
//!
//! `Boot` → `WaitImu` (product ID and self-test, retried every tick; `GyroLess` after
//! [`AppConfig::imu_fault_limit`] failures in a row) → `Coarse` (the
//! filter starts from the first star solution, or from TRIAD on a sun vector and the
//! magnetometer once on-board references exist) → `Fine` once a star measurement is
//! fused → `Coarse` again when none has been fused for [`AppConfig::star_lost_s`].
//! Each change is counted ([`Status::mode_transitions`]). A filter re-initialisation
//! request or a reset command make the filter start again from the next fix.
//! [`AppConfig::imu_fault_limit`] IMU faults in a row (the gyro gives no samples) stop
//! the filter and go to `GyroLess` ([`crate::gyroless`]: attitude from each set of
//! directions, rate from successive attitudes or the field, B-dot), which keeps reading
//! the IMU (and starts it again once a second while it does not answer) and goes back
//! to `Coarse` after [`GYRO_RETURN_SAMPLES`] good gyro samples in a row; the filter then
//! starts from the next fix with the gyro bias it had estimated. `SetMode(Coarse)`
//! holds the star tracker out until `SetMode(Fine)`; `SetMode(Boot | WaitImu)` repeats
//! the IMU start-up.
//!
//! ## Time
//!
//! The filter runs on the board's µs clock (the time stamps given to [`FlightApp::tick`]).
//! On-board GPS time is that clock plus an offset, set by a GPS fix or by the set-time
//! command; until one of them arrives there are no reference vectors, and only a star
//! solution can start the filter.

use ekf_core::{
    FilterConfig, Health, Measurement, Mekf, Quat, SensorId, StarMeasurement, UpdateReport,
    VectorMeasurement,
};
use sensor_drivers::novatel::{self, Log};
use sensor_drivers::paced_tx::WholeWrite;

use crate::gps_setup::{GpsPort, GpsSetup};
use crate::gyroless::GyroLess;
use crate::health::{BoardInfo, Counters};
use crate::link::{
    self, APID_APP, AttitudeTm, Command, Deframer, MAX_FRAME, Mode, Received, Reject, SecurityTm,
    Status,
};
/// The hardware the application runs on (defined beside the ports it is made of).
pub use crate::ports::Hardware;
use crate::ports::{Fault, Imu, StarCamera, SunSensor};
use crate::refs::service::{ReferenceService, Refs, ServiceConfig};
use crate::sdls::Security;
use crate::sdls::store::RecordStore;

/// Vector-sensor slot of each sun sensor and of the magnetometer in the filter
/// configuration.
pub const SLOT_SUN: [u8; 2] = [0, 1];
/// Magnetometer slot.
pub const SLOT_MAG: u8 = 2;

/// The application's configuration (what is uploaded before flight).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AppConfig {
    /// The filter (mountings, noise, gates).
    pub filter: FilterConfig,
    /// The on-board reference models.
    pub refs: ServiceConfig,
    /// Tick rate (the IMU's data-ready rate), Hz.
    pub tick_hz: u16,
    /// Ticks between SS-411 polls (4 at 20 Hz: 5 Hz); 0 when none is fitted.
    pub sun_every: u16,
    /// Which sun sensors are fitted.
    pub sun_fitted: [bool; 2],
    /// Ticks between star-tracker solutions (20 at 20 Hz: 1 Hz); 0 when none is
    /// fitted. The tracker runs on its own clock: the application polls it one
    /// solution period after the poll that brought the last new solution (every eighth
    /// time a tick earlier) and then every tick until the next one arrives, so it locks
    /// onto the tracker's phase and takes each solution within a tick of its delivery,
    /// at little more than one exchange per solution.
    pub star_every: u16,
    /// Ticks between magnetometer fusions; 0 to fuse none.
    pub mag_every: u16,
    /// Magnetometer white noise per axis, 1σ, T (ADIS16405 datasheet figure).
    pub mag_noise_t: f32,
    /// `Fine` falls back to `Coarse` after this long without a fused star
    /// measurement, s.
    pub star_lost_s: f32,
    /// Ticks between the housekeeping packets (sensors, health, status).
    pub housekeeping_every: u16,
    /// IMU faults in a row (or failed start-ups in `WaitImu`) that stop the filter and
    /// send the application gyro-less (`Mode::GyroLess`).
    pub imu_fault_limit: u16,
    /// Star-tracker clock minus board clock, s: the tracker's image time tags are
    /// moved onto the board clock with it.
    pub star_clock_offset_s: f64,
}

/// A magnetometer reading is refused when its magnitude differs from the on-board
/// model's by more than this fraction of it (0.1: ten times WMM2025's stated global
/// accuracy in LEO, and a typical CubeSat's residual calibration error, both around
/// 1 %; a torquer's field at the sensor is of the order of the Earth's).
pub const MAG_MAGNITUDE_TOLERANCE: f32 = 0.1;

/// Consecutive gated star solutions, each agreeing with the one before, after which
/// the filter is taken to have diverged and is re-initialised from the tracker (one
/// per second at 1 Hz).
pub const STAR_REINIT_AFTER: u16 = 5;

/// After a re-initialisation from the star tracker ([`STAR_REINIT_AFTER`]) the sun
/// sensors and the magnetometer are held out until this many star solutions have been
/// fused (or [`AppConfig::star_lost_s`] has passed without them): with P back at P₀
/// their gate would take a faulty reading that the tracker had been out-voted by.
pub const VECTOR_HOLD_STARS: u8 = 3;

/// Two star solutions agree when the rotation between them and the rotation of the
/// estimate between the ticks that brought them differ by no more than this, rad
/// (0.5°: far above the tracker's noise and a bias error's drift over a second, far
/// below a gross outlier).
pub const STAR_CONSISTENT_RAD: f32 = 0.5 * core::f32::consts::PI / 180.0;

/// Good gyro samples in a row after which `GyroLess` hands back to the filter (1 s at
/// 20 Hz: a gyro flagging intermittently does not restart the filter on each good
/// sample).
pub const GYRO_RETURN_SAMPLES: u16 = 20;

/// Failed exchanges in a row after which a sun sensor is polled once a second only,
/// until it answers again (5 s of polls at 5 Hz: far longer than a run of bus errors
/// or late replies makes — a sensor skipped on a busy bus changes which exchange a
/// late reply lands in — and short beside a sensor that has died).
pub const SUN_BACKOFF_AFTER: u8 = 25;

/// What one tick did, for the board's timing and the simulator's metrics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TickSummary {
    /// The filter was propagated on this tick.
    pub propagated: bool,
    /// Measurements offered to the filter.
    pub offered: u8,
    /// The filter was (re-)initialised on this tick.
    pub initialised: bool,
    /// The filter ran an update ([`FlightApp::last_report`] is this tick's).
    pub updated: bool,
}

/// The telemetry packet kinds, each with its own sequence count.
#[derive(Clone, Copy)]
enum Tm {
    Attitude = 0,
    Sensors = 1,
    Health = 2,
    Status = 3,
    Verdict = 4,
}

/// The flight application with `H` gyro samples of filter history (enough to cover
/// the star tracker's latency plus a tick).
#[derive(Debug)]
pub struct FlightApp<const H: usize = 32> {
    cfg: AppConfig,
    filter: Mekf<H>,
    refs: ReferenceService,
    mode: Mode,
    hold_coarse: bool,
    transitions: u16,
    tick: u32,
    time_offset_s: Option<f64>,
    pending_sun: heapless::Vec<VectorMeasurement, 2>,
    pending_star: Option<StarMeasurement>,
    last_star_epoch_us: Option<u64>,
    /// The last new star attitude (a tracker repeating it exactly is stuck).
    last_star_q: Option<[f32; 4]>,
    /// The last gated star solution and the estimate on the tick it was offered.
    gated_star: Option<(StarMeasurement, [f32; 4])>,
    /// Gated star solutions in a row, each agreeing with the one before.
    star_consistent_gated: u16,
    /// Star fusions still to come before the vector sensors are offered again, and
    /// the time the hold ends regardless, µs.
    vector_hold: u8,
    vector_hold_until_us: u64,
    next_star_poll_us: u64,
    last_new_star_us: u64,
    star_polls_locked: u32,
    last_star_fused_us: Option<u64>,
    last_gyro: [f32; 3],
    /// The last good gyro sample, while no more than `imu_fault_limit` reads have
    /// failed since: what the estimate coasts on through refused samples.
    coast_gyro: Option<[f32; 3]>,
    imu_faults_in_row: u16,
    /// The gyro-less mode's state, good gyro samples in a row while in it, and the
    /// filter's last bias estimate, the filter's start value when it restarts.
    gyroless: GyroLess,
    gyro_good_in_row: u16,
    /// Failed exchanges in a row, per sun sensor.
    sun_faults_in_row: [u8; 2],
    bias_hint: [f32; 3],
    counters: Counters,
    gps: novatel::Decoder,
    uplink: Deframer,
    /// Packet sequence counts, one per APID (CCSDS 133.0-B): attitude, sensors,
    /// health, status, verdict.
    seq: [u16; 5],
    last_tick_cycles: u32,
    offered: heapless::Vec<Measurement, 4>,
    pending_mag_cal: Option<([[f32; 3]; 3], [f32; 3])>,
    board: BoardInfo,
    gps_setup: GpsSetup,
    security: Security,
}

impl<const H: usize> FlightApp<H> {
    /// The application in `Boot`, with no time and no orbit, taking telecommands
    /// through `security` (booted from the board's record store).
    pub fn new(cfg: AppConfig, security: Security) -> Result<Self, ekf_core::ConfigError> {
        Ok(FlightApp {
            cfg,
            filter: Mekf::with_history(cfg.filter)?,
            refs: ReferenceService::new(cfg.refs),
            mode: Mode::Boot,
            hold_coarse: false,
            transitions: 0,
            tick: 0,
            time_offset_s: None,
            pending_sun: heapless::Vec::new(),
            pending_star: None,
            last_star_epoch_us: None,
            last_star_q: None,
            gated_star: None,
            star_consistent_gated: 0,
            vector_hold: 0,
            vector_hold_until_us: 0,
            next_star_poll_us: 0,
            last_new_star_us: 0,
            star_polls_locked: 0,
            last_star_fused_us: None,
            last_gyro: [0.0; 3],
            coast_gyro: None,
            imu_faults_in_row: 0,
            gyroless: GyroLess::new(),
            gyro_good_in_row: 0,
            sun_faults_in_row: [0; 2],
            bias_hint: [0.0; 3],
            counters: Counters::default(),
            gps: novatel::Decoder::new(),
            uplink: Deframer::new(),
            seq: [0; 5],
            last_tick_cycles: 0,
            offered: heapless::Vec::new(),
            pending_mag_cal: None,
            board: BoardInfo::default(),
            gps_setup: GpsSetup::new(),
            security,
        })
    }

    /// The mode.
    #[must_use]
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The filter (read only: for the board's diagnostics and the simulator's
    /// consistency metrics, which need the whole covariance).
    #[must_use]
    pub fn filter(&self) -> &Mekf<H> {
        &self.filter
    }

    /// The last update's per-measurement report.
    #[must_use]
    pub fn last_report(&self) -> &UpdateReport {
        self.filter.last_report()
    }

    /// The measurements offered to the filter on the last tick (fused, gated or used
    /// to start it), with the reference vectors the application gave them.
    #[must_use]
    pub fn last_measurements(&self) -> &[Measurement] {
        &self.offered
    }

    /// The last gyro sample the IMU gave (body axes, rad/s, bias included): the rate
    /// the last propagation used, or holds while it coasts.
    #[must_use]
    pub fn last_gyro(&self) -> [f32; 3] {
        self.last_gyro
    }

    /// The reference service (where the spacecraft believes it is).
    #[must_use]
    pub fn refs(&self) -> &ReferenceService {
        &self.refs
    }

    /// The counters.
    #[must_use]
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// On-board GPS time at board time `t_us`, once time is known.
    #[must_use]
    pub fn gps_time(&self, t_us: u64) -> Option<f64> {
        self.time_offset_s.map(|o| t_us as f64 * 1e-6 + o)
    }

    /// Start the filter again from attitude `q_eci_to_body` (scalar last) and gyro bias
    /// `bias_rad_s` at board time `t_us`, with the configured P₀: a ground-supplied
    /// initial attitude, or a simulator's dispersion of the start. Refused, with
    /// nothing changed, for a non-finite or zero quaternion or an absurd bias.
    pub fn init_attitude(
        &mut self,
        q_eci_to_body: [f32; 4],
        bias_rad_s: [f32; 3],
        t_us: u64,
    ) -> Result<(), ekf_core::FilterError> {
        self.filter.init(q_eci_to_body, bias_rad_s, t_us)
    }

    /// What the board found at boot (reset cause, boot count, last panic).
    pub fn set_board_info(&mut self, info: BoardInfo) {
        self.board = info;
    }

    /// Cycles or instructions the board measured for the last tick (sent in the
    /// health packet).
    pub fn set_last_tick_cycles(&mut self, n: u32) {
        self.last_tick_cycles = n;
    }

    /// The status packet's content.
    #[must_use]
    pub fn status(&self) -> Status {
        let (source, epoch) = self.refs.orbit_source();
        Status {
            mode: self.mode,
            mode_transitions: self.transitions,
            time_known: self.time_offset_s.is_some(),
            orbit_source: source,
            orbit_epoch_gps_s: epoch,
            counters: self.counters,
            board: self.board,
            security: self.security_tm(),
        }
    }

    /// The command-security layer (read only).
    #[must_use]
    pub fn security(&self) -> &Security {
        &self.security
    }

    fn security_tm(&self) -> SecurityTm {
        let s = &self.security;
        SecurityTm {
            counters: *s.counters(),
            flags: s.flags().bits(),
            operational_key: s.state().operational_key,
            last_sn: s.windows().map(|w| w.last),
        }
    }

    fn set_mode(&mut self, m: Mode) {
        if m != self.mode {
            self.mode = m;
            self.transitions = self.transitions.wrapping_add(1);
        }
    }

    fn refs_at(&mut self, t_us: u64) -> Option<Refs> {
        let g = self.gps_time(t_us)?;
        self.refs.at(g).ok()
    }

    /// One tick at board time `now_us` (the IMU data-ready time); telemetry goes to
    /// `tm`, a [`WholeWrite`] (on a board, a HAL transmitter behind
    /// `sensor_drivers::paced_tx::PacedTx`, never the HAL's own). Never fails: faults
    /// are counted and reported in telemetry.
    pub fn tick<I, S1, S2, T, W>(
        &mut self,
        now_us: u64,
        hw: &mut Hardware<I, S1, S2, T>,
        tm: &mut W,
    ) -> TickSummary
    where
        I: Imu,
        S1: SunSensor,
        S2: SunSensor,
        T: StarCamera,
        W: WholeWrite,
    {
        self.tick = self.tick.wrapping_add(1);
        let mut summary = TickSummary::default();
        if let Some((m, b)) = self.pending_mag_cal.take() {
            hw.imu.set_mag_calibration(m, b);
        }
        match self.mode {
            // The first tick only reports `Boot`.
            Mode::Boot => {
                self.emit(now_us, tm);
                self.set_mode(Mode::WaitImu);
                return summary;
            }
            // Reported as `WaitImu`; the first sample is read on the next tick.
            Mode::WaitImu => {
                self.emit(now_us, tm);
                match hw.imu.start() {
                    Ok(()) => {
                        self.imu_faults_in_row = 0;
                        self.set_mode(Mode::Coarse);
                    }
                    Err(_) => {
                        // An IMU that never starts (a gyro failing its self-test at
                        // power-up) still leaves the other sensors: gyro-less.
                        self.counters.imu_faults = self.counters.imu_faults.wrapping_add(1);
                        self.imu_faults_in_row = self.imu_faults_in_row.saturating_add(1);
                        if self.imu_faults_in_row >= self.cfg.imu_fault_limit {
                            self.enter_gyroless();
                        }
                    }
                }
                return summary;
            }
            Mode::Coarse | Mode::Fine => summary = self.estimate(now_us, hw),
            Mode::GyroLess => summary = self.gyroless_tick(now_us, hw, true),
        }
        self.emit(now_us, tm);
        summary
    }

    /// A tick whose IMU sample is missing or refused (already counted by cause):
    /// `GyroLess` after [`AppConfig::imu_fault_limit`] in a row, else coast.
    fn after_imu_fault(&mut self, now_us: u64) -> TickSummary {
        let mut summary = TickSummary::default();
        self.counters.imu_faults = self.counters.imu_faults.wrapping_add(1);
        self.imu_faults_in_row = self.imu_faults_in_row.saturating_add(1);
        if self.imu_faults_in_row >= self.cfg.imu_fault_limit {
            self.enter_gyroless();
        } else if let Some(g) = self.coast_gyro
            && self.filter.is_initialised()
        {
            // Coast on the last good rate, so the estimate sent down stays current (a
            // tumbling spacecraft turns degrees a tick); the next good sample covers
            // only its own interval.
            summary.propagated = self.filter.propagate(g, now_us).is_ok();
        }
        summary
    }

    /// Steps 1 to 3 of the tick.
    fn estimate<I: Imu, S1: SunSensor, S2: SunSensor, T: StarCamera>(
        &mut self,
        now_us: u64,
        hw: &mut Hardware<I, S1, S2, T>,
    ) -> TickSummary {
        let mut summary = TickSummary::default();
        // Cleared first, so a tick without an IMU sample reports nothing offered.
        self.offered.clear();
        let reading = match hw.imu.read() {
            Ok(r) => r,
            Err(f) => {
                self.count_imu_fault(f);
                return self.after_imu_fault(now_us);
            }
        };
        let gyro = match reading.gyro {
            Ok(g) => g,
            Err(f) => {
                self.count_imu_fault(f);
                return self.after_imu_fault(now_us);
            }
        };
        self.imu_faults_in_row = 0;
        self.last_gyro = gyro;
        self.coast_gyro = Some(gyro);
        let running = self.filter.is_initialised() && !self.filter.reinit_requested();
        if running {
            // Refused gyro samples are counted in the filter's health.
            summary.propagated = self.filter.propagate(gyro, now_us).is_ok();
        }
        let tick = self.tick;
        let due = |n: u16| n > 0 && tick.is_multiple_of(u32::from(n));
        let sun_due = due(self.cfg.sun_every) && self.cfg.sun_fitted.iter().any(|f| *f);
        let mag_due = due(self.cfg.mag_every);
        // The references at this tick's time, evaluated once for every sensor that needs
        // them; a tick that needed them and had none is counted once.
        let refs = if sun_due || mag_due {
            let r = self.refs_at(now_us);
            if r.is_none() {
                self.counters.ref_unavailable = self.counters.ref_unavailable.wrapping_add(1);
            }
            r
        } else {
            None
        };
        self.poll(now_us, hw, sun_due, refs);
        let mag = refs
            .filter(|_| mag_due)
            .and_then(|r| self.checked_mag(now_us, reading.mag_t, &r));
        // A solution taken while the star tracker is held out is dropped.
        let star = self.pending_star.take().filter(|_| !self.hold_coarse);
        if running {
            // At most two sun readings, the magnetometer and the star tracker: the
            // set's capacity.
            if now_us >= self.vector_hold_until_us {
                self.vector_hold = 0;
            }
            if self.vector_hold == 0 {
                for v in self.pending_sun.iter().chain(mag.iter()) {
                    let _ = self.offered.push(Measurement::Vector(*v));
                }
            }
            if let Some(s) = star {
                let _ = self.offered.push(Measurement::Star(s));
            }
            summary.offered = self.offered.len() as u8;
            summary.updated = !self.offered.is_empty() && self.filter.update(&self.offered).is_ok();
            if summary.updated {
                let star_fused = self
                    .filter
                    .last_report()
                    .statuses()
                    .iter()
                    .any(|s| s.sensor == SensorId::Star && s.is_fused());
                if star_fused {
                    self.last_star_fused_us = Some(now_us);
                    self.vector_hold = self.vector_hold.saturating_sub(1);
                    if self.mode == Mode::Coarse {
                        self.set_mode(Mode::Fine);
                    }
                }
            }
            if let Some(s) = star {
                let gated = summary.updated
                    && self.filter.last_report().statuses().iter().any(|x| {
                        x.sensor == SensorId::Star
                            && matches!(x.outcome, ekf_core::Outcome::Gated { .. })
                    });
                if gated {
                    summary.initialised |= self.star_gated(now_us, s);
                } else {
                    self.gated_star = None;
                    self.star_consistent_gated = 0;
                }
            }
        } else {
            let started = match (star, self.pending_sun.first().copied(), mag) {
                (Some(s), _, _) => {
                    let _ = self.offered.push(Measurement::Star(s));
                    self.filter.init_from_star(&s, self.bias_hint).is_ok()
                }
                // A false Sun (the lit Earth) would start the filter far off, with
                // nothing to gate it: the pair must agree on the Sun–field angle.
                (None, Some(sun), Some(m))
                    if crate::gyroless::sun_agrees_with_field(self.filter.config(), &sun, &m) =>
                {
                    let _ = self.offered.push(Measurement::Vector(sun));
                    let _ = self.offered.push(Measurement::Vector(m));
                    self.filter
                        .init_from_vectors(&[sun, m], self.bias_hint)
                        .is_ok()
                }
                _ => false,
            };
            if started {
                self.vector_hold = 0;
                summary.initialised = true;
                self.counters.inits = self.counters.inits.wrapping_add(1);
                self.last_star_fused_us = None;
                self.set_mode(Mode::Coarse);
            }
        }
        self.pending_sun.clear();
        if self.mode == Mode::Fine {
            let lost_us = (f64::from(self.cfg.star_lost_s) * 1e6) as u64;
            let lost = self.hold_coarse
                || self
                    .last_star_fused_us
                    .is_none_or(|t| now_us.saturating_sub(t) > lost_us);
            if lost {
                self.set_mode(Mode::Coarse);
            }
        }
        summary
    }

    /// An IMU sample refused, counted by cause.
    fn count_imu_fault(&mut self, f: Fault) {
        let c = &mut self.counters;
        match f {
            Fault::Stale => c.imu_stale = c.imu_stale.wrapping_add(1),
            Fault::Alarm(_) | Fault::Implausible | Fault::ConfigLost => {
                c.imu_refused = c.imu_refused.wrapping_add(1);
            }
            _ => {}
        }
    }

    /// The magnetometer reading `mag_t` as a measurement against the field of `r`; the
    /// field's strength does not depend on the attitude, so a reading whose magnitude
    /// is off the model's by more than [`MAG_MAGNITUDE_TOLERANCE`] (a torquer firing,
    /// a spike, a stuck axis) is refused and counted.
    fn checked_mag(&mut self, now_us: u64, mag_t: [f32; 3], r: &Refs) -> Option<VectorMeasurement> {
        let b = [
            r.mag_eci_t[0] as f32,
            r.mag_eci_t[1] as f32,
            r.mag_eci_t[2] as f32,
        ];
        let norm = |v: &[f32; 3]| libm::sqrtf(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        let bn = norm(&b);
        let mn = norm(&mag_t);
        if !(bn > 0.0 && libm::fabsf(mn - bn) <= MAG_MAGNITUDE_TOLERANCE * bn) {
            self.counters.mag_invalid = self.counters.mag_invalid.wrapping_add(1);
            return None;
        }
        Some(VectorMeasurement {
            slot: SLOT_MAG,
            dir_sensor: mag_t,
            ref_eci: b,
            t_us: now_us,
            sigma_rad: Some(self.cfg.mag_noise_t / bn),
        })
    }

    /// The gyro gives no samples: stop the filter (keeping its bias estimate for its
    /// restart) and fly on the gyro-less solutions.
    fn enter_gyroless(&mut self) {
        if let Some(e) = self.filter.estimate() {
            self.bias_hint = e.gyro_bias_rad_s;
        }
        self.coast_gyro = None;
        self.filter.forget();
        self.gyroless.clear();
        self.gyro_good_in_row = 0;
        self.last_star_fused_us = None;
        self.set_mode(Mode::GyroLess);
    }

    /// `GyroLess`'s IMU read: the magnetometer of the sample when it has one, the
    /// gyro's good samples in a row counted; the start-up run again while the IMU does
    /// not answer (at once when it was never started, else once a second).
    fn gyroless_imu<I: Imu, S1, S2, T>(
        &mut self,
        hw: &mut Hardware<I, S1, S2, T>,
        sample: bool,
    ) -> Option<[f32; 3]> {
        let mut mag_t = None;
        let second = self.tick.is_multiple_of(u32::from(self.cfg.tick_hz.max(1)));
        if !sample && second {
            // No data-ready: the start-up is what sets that output up.
            let _ = hw.imu.start();
        }
        if sample {
            match hw.imu.read() {
                Ok(r) => {
                    mag_t = Some(r.mag_t);
                    if let Ok(g) = r.gyro {
                        self.last_gyro = g;
                        self.gyro_good_in_row = self.gyro_good_in_row.saturating_add(1);
                    } else {
                        self.gyro_good_in_row = 0;
                        self.counters.imu_faults = self.counters.imu_faults.wrapping_add(1);
                        self.counters.imu_refused = self.counters.imu_refused.wrapping_add(1);
                    }
                }
                Err(f) => {
                    self.gyro_good_in_row = 0;
                    self.counters.imu_faults = self.counters.imu_faults.wrapping_add(1);
                    self.count_imu_fault(f);
                    if f == Fault::NotStarted || second {
                        let _ = hw.imu.start();
                    }
                }
            }
        }
        mag_t
    }

    /// A `GyroLess` tick; `sample`: an IMU data-ready came (false on a tick the
    /// board's timer ran). The IMU is read for its magnetometer and to see the gyro
    /// come back, and started again once a second while it does not answer; the sensors
    /// are polled as in the filter's modes, and each set of directions solved.
    fn gyroless_tick<I: Imu, S1: SunSensor, S2: SunSensor, T: StarCamera>(
        &mut self,
        now_us: u64,
        hw: &mut Hardware<I, S1, S2, T>,
        sample: bool,
    ) -> TickSummary {
        let summary = TickSummary::default();
        self.offered.clear();
        let mag_t = self.gyroless_imu(hw, sample);
        let tick = self.tick;
        let due = |n: u16| n > 0 && tick.is_multiple_of(u32::from(n));
        let sun_due = due(self.cfg.sun_every) && self.cfg.sun_fitted.iter().any(|f| *f);
        let mag_due = due(self.cfg.mag_every) && mag_t.is_some();
        let refs = if sun_due || mag_due {
            self.refs_at(now_us)
        } else {
            None
        };
        self.poll(now_us, hw, sun_due, refs);
        // B-dot takes any reading a magnetometer could give (the ADIS16405's range is
        // ±0.35 mT), not a corrupted one.
        let plausible = |m: &[f32; 3]| m.iter().all(|x| x.is_finite() && x.abs() <= 1e-3);
        if let Some(m) = mag_t.filter(plausible) {
            let r = refs.map(|r| r.mag_eci_t.map(|x| x as f32));
            self.gyroless.push_field(now_us, m, self.cfg.mag_noise_t, r);
        }
        let mag = match (mag_t, refs) {
            (Some(m), Some(r)) if mag_due => self.checked_mag(now_us, m, &r),
            _ => None,
        };
        let star = self.pending_star.take().filter(|_| !self.hold_coarse);
        for v in self.pending_sun.iter().chain(mag.iter()) {
            let _ = self.offered.push(Measurement::Vector(*v));
        }
        if let Some(s) = star {
            let _ = self.offered.push(Measurement::Star(s));
        }
        if !self.offered.is_empty() {
            let cfg = self.filter.config();
            let _ =
                self.gyroless
                    .update(now_us, cfg, &self.pending_sun, mag.as_ref(), star.as_ref());
            self.counters.false_sun = self.gyroless.false_sun();
        }
        self.pending_sun.clear();
        if self.gyro_good_in_row >= GYRO_RETURN_SAMPLES {
            // The filter starts from the gyro-less attitude (checked against false
            // Suns, and the tracker's when it flies) when P₀ covers its σ; else from
            // the next fix.
            let p0 = self.filter.config().initial_sigma.attitude_rad;
            if let Some((q, sigma)) = self.gyroless.report(now_us).attitude
                && sigma.iter().all(|s| *s <= p0)
                && self.filter.init(q, self.bias_hint, now_us).is_ok()
            {
                self.counters.inits = self.counters.inits.wrapping_add(1);
            }
            self.gyroless.clear();
            self.imu_faults_in_row = 0;
            self.coast_gyro = None;
            self.set_mode(Mode::Coarse);
        }
        summary
    }

    /// A star solution was gated: count it when it agrees with the last gated one
    /// (the rotation between the two solutions matches the estimate's rotation between
    /// the ticks that brought them), and after [`STAR_REINIT_AFTER`] such in a row take
    /// the estimate as diverged and start the filter again from the tracker, keeping
    /// the bias estimate. Whether it re-initialised.
    fn star_gated(&mut self, now_us: u64, s: StarMeasurement) -> bool {
        let q_now = self.filter.estimate().map(|e| e.q_eci_to_body);
        let agrees = match (self.gated_star, q_now) {
            (Some((prev, q_prev)), Some(q)) if s.t_us > prev.t_us => {
                let d_star = Quat::from_array(s.q_eci_to_tracker)
                    .error_from(&Quat::from_array(prev.q_eci_to_tracker))
                    .norm();
                let d_est = Quat::from_array(q)
                    .error_from(&Quat::from_array(q_prev))
                    .norm();
                (d_star - d_est).abs() <= STAR_CONSISTENT_RAD
            }
            _ => false,
        };
        self.star_consistent_gated = if agrees {
            self.star_consistent_gated.saturating_add(1)
        } else {
            0
        };
        self.gated_star = q_now.map(|q| (s, q));
        if self.star_consistent_gated < STAR_REINIT_AFTER {
            return false;
        }
        self.star_consistent_gated = 0;
        self.gated_star = None;
        let bias = self
            .filter
            .estimate()
            .map_or([0.0; 3], |e| e.gyro_bias_rad_s);
        if self.filter.init_from_star(&s, bias).is_err() {
            return false;
        }
        self.counters.inits = self.counters.inits.wrapping_add(1);
        self.counters.star_reinits = self.counters.star_reinits.wrapping_add(1);
        self.last_star_fused_us = None;
        self.vector_hold = VECTOR_HOLD_STARS;
        self.vector_hold_until_us =
            now_us.saturating_add((f64::from(self.cfg.star_lost_s) * 1e6) as u64);
        self.set_mode(Mode::Coarse);
        true
    }

    /// Step 2: the scheduled sensor exchanges; the sun sensors when `sun_due`, their
    /// readings paired with `refs`, this tick's references.
    fn poll<I, S1: SunSensor, S2: SunSensor, T: StarCamera>(
        &mut self,
        now_us: u64,
        hw: &mut Hardware<I, S1, S2, T>,
        sun_due: bool,
        refs: Option<Refs>,
    ) {
        if sun_due {
            // Both sensors measure at once: the tick waits for one measurement time,
            // not two (a bound on the longest tick, see firmware-stm32/README.md, "Timing budget").
            // A sensor that failed SUN_BACKOFF_AFTER exchanges in a row is tried once
            // a second only: each failed exchange costs its time-outs (20 ms or more),
            // and a dead sensor must not stretch every fourth tick.
            let second = self.tick.is_multiple_of(u32::from(self.cfg.tick_hz.max(1)));
            let fitted: [bool; 2] = core::array::from_fn(|i| {
                self.cfg.sun_fitted[i] && (self.sun_faults_in_row[i] < SUN_BACKOFF_AFTER || second)
            });
            let started = [
                if fitted[0] { hw.sun1.start() } else { Ok(()) },
                if fitted[1] { hw.sun2.start() } else { Ok(()) },
            ];
            for i in 0..2 {
                if !fitted[i] {
                    continue;
                }
                let reading = match started[i] {
                    Err(e) => Err(e),
                    Ok(()) if i == 0 => hw.sun1.finish(),
                    Ok(()) => hw.sun2.finish(),
                };
                self.sun_faults_in_row[i] = match reading {
                    Err(_) => self.sun_faults_in_row[i].saturating_add(1),
                    Ok(_) => 0,
                };
                match (reading, refs) {
                    (Err(_), _) => {
                        self.counters.sun_faults = self.counters.sun_faults.wrapping_add(1)
                    }
                    (Ok(r), Some(refs)) if r.is_valid() && !refs.eclipse => {
                        let s = refs.sun_eci;
                        let _ = self.pending_sun.push(VectorMeasurement {
                            slot: SLOT_SUN[i],
                            dir_sensor: r.sun_s,
                            ref_eci: [s[0] as f32, s[1] as f32, s[2] as f32],
                            t_us: now_us,
                            sigma_rad: None,
                        });
                    }
                    (Ok(_), Some(_)) => {
                        self.counters.sun_invalid = self.counters.sun_invalid.wrapping_add(1);
                    }
                    (Ok(_), None) => {}
                }
            }
        }
        if self.cfg.star_every > 0 && now_us >= self.next_star_poll_us {
            let tick_us = 1_000_000 / u64::from(self.cfg.tick_hz.max(1));
            let period_us = tick_us * u64::from(self.cfg.star_every);
            let mut new = false;
            match hw.star.read() {
                // No new image since the last read: not a fault.
                Err(Fault::Stale) => {}
                Err(_) => self.counters.star_faults = self.counters.star_faults.wrapping_add(1),
                Ok(res) => match res.attitude {
                    None => self.counters.star_invalid = self.counters.star_invalid.wrapping_add(1),
                    Some(a) => {
                        let t_s = res.epoch_s - self.cfg.star_clock_offset_s;
                        // A solution already taken (no new image yet) is not fused twice.
                        if let Some(t_us) = ekf_core::time::us_from_secs(t_s)
                            && self.last_star_epoch_us != Some(t_us)
                        {
                            new = true;
                            self.last_star_epoch_us = Some(t_us);
                            let q = a.q_eci_to_tracker;
                            // A new image cannot give exactly the last attitude (the
                            // tracker's noise alone moves it): a tracker that repeats
                            // itself is stuck, and the solution is refused.
                            if self.last_star_q == Some(q) {
                                self.counters.star_invalid =
                                    self.counters.star_invalid.wrapping_add(1);
                            } else {
                                self.pending_star = Some(StarMeasurement {
                                    q_eci_to_tracker: q,
                                    t_us,
                                });
                            }
                            self.last_star_q = Some(q);
                        }
                    }
                },
            }
            self.next_star_poll_us = if new {
                self.last_new_star_us = now_us;
                self.star_polls_locked = self.star_polls_locked.wrapping_add(1);
                // One period on, where the next solution should be ready; every eighth
                // time a tick earlier, to follow a tracker whose phase moves earlier.
                let early = if self.star_polls_locked.is_multiple_of(8) {
                    tick_us
                } else {
                    0
                };
                now_us.saturating_add(period_us.saturating_sub(early))
            } else if now_us.saturating_sub(self.last_new_star_us) <= 2 * period_us {
                now_us.saturating_add(tick_us)
            } else {
                // No solution for two periods (tracker lost or off): poll four times a
                // period until it comes back.
                now_us.saturating_add(period_us / 4)
            };
        }
    }

    /// Write one framed packet, or count it dropped; step its APID's sequence count.
    fn write_frame<W: WholeWrite>(
        &mut self,
        tm: &mut W,
        kind: Tm,
        frame: Option<usize>,
        buf: &[u8],
    ) {
        let s = &mut self.seq[kind as usize];
        *s = s.wrapping_add(1) & 0x3FFF;
        let ok = frame.is_some_and(|n| tm.write_all(&buf[..n]).is_ok());
        if !ok {
            self.counters.tm_dropped = self.counters.tm_dropped.wrapping_add(1);
        }
    }

    /// Frame and write a telemetry payload of packet kind `kind`.
    fn send<W: WholeWrite>(&mut self, tm: &mut W, kind: Tm, payload: &[u8]) {
        let mut buf = [0u8; MAX_FRAME];
        let apid = match kind {
            Tm::Attitude => link::APID_ATTITUDE,
            Tm::Sensors => link::APID_SENSORS,
            Tm::Health => link::APID_HEALTH,
            Tm::Status => APID_APP,
            Tm::Verdict => link::APID_VERDICT,
        };
        let n = link::frame_packet(
            spacepackets::PacketType::Tm,
            apid,
            self.seq[kind as usize],
            payload,
            &mut buf,
        );
        self.write_frame(tm, kind, n, &buf);
    }

    /// Step 4: telemetry.
    fn emit<W: WholeWrite>(&mut self, now_us: u64, tm: &mut W) {
        let mut buf = [0u8; MAX_FRAME];
        let at = self.attitude_tm(now_us);
        let n = link::frame_attitude(&at, self.seq[Tm::Attitude as usize], &mut buf);
        self.write_frame(tm, Tm::Attitude, n, &buf);
        let hk = self.cfg.housekeeping_every;
        if hk > 0 && self.tick.is_multiple_of(u32::from(hk)) {
            let h: Health = *self.filter.health();
            self.send(tm, Tm::Sensors, &link::sensors_payload(&h));
            let p = link::health_payload(&h, self.transitions, self.last_tick_cycles);
            self.send(tm, Tm::Health, &p);
            let p = self.status().payload();
            self.send(tm, Tm::Status, &p);
        }
    }

    /// The attitude packet's content at board time `now_us`.
    #[must_use]
    pub fn attitude_tm(&self, now_us: u64) -> AttitudeTm {
        use link::attitude_flags as f;
        let init = self.filter.is_initialised();
        let mut flags = u8::from(init) | (u8::from(self.filter.reinit_requested()) << 1);
        let mut tm = AttitudeTm {
            t_us: now_us,
            q: [0.0, 0.0, 0.0, 1.0],
            rate_rad_s: self.last_gyro,
            bias_rad_s: [0.0; 3],
            sigma: [0.0; 6],
            rate_sigma_rad_s: [0.0; 3],
            bdot_t_s: [0.0; 3],
            mode: self.mode,
            flags,
        };
        if self.mode == Mode::GyroLess {
            let r = self.gyroless.report(now_us);
            tm.bias_rad_s = self.bias_hint;
            tm.rate_rad_s = [0.0; 3];
            if let Some((q, sigma)) = r.attitude {
                tm.q = q;
                tm.sigma[..3].copy_from_slice(&sigma);
                flags |= f::GYROLESS_ATTITUDE;
            }
            if let Some((w, sw, across)) = r.rate {
                tm.rate_rad_s = w;
                tm.rate_sigma_rad_s = sw;
                if across {
                    flags |= f::RATE_ACROSS_FIELD;
                }
            }
            if let Some(b) = r.bdot_t_s {
                tm.bdot_t_s = b;
                flags |= f::BDOT_VALID;
            }
        } else if let Some(e) = self.filter.estimate() {
            tm.q = e.q_eci_to_body;
            tm.rate_rad_s = core::array::from_fn(|i| self.last_gyro[i] - e.gyro_bias_rad_s[i]);
            tm.bias_rad_s = e.gyro_bias_rad_s;
            tm.sigma = e.sigma;
            tm.rate_sigma_rad_s = [e.sigma[3], e.sigma[4], e.sigma[5]];
        }
        tm.flags = flags;
        tm
    }

    /// Once a tick, before [`Self::gps_rx`]: configure the GPS receiver on `port`
    /// until its logs arrive, and again whenever they stop ([`crate::gps_setup`]).
    pub fn gps_link<P: GpsPort>(&mut self, now_us: u64, port: &mut P) {
        self.gps_setup
            .service(now_us, self.counters.gps_fixes, port);
        self.counters.gps_config_attempts = self.gps_setup.attempts();
    }

    /// The GPS bring-up's state.
    #[must_use]
    pub fn gps_setup(&self) -> &GpsSetup {
        &self.gps_setup
    }

    /// A tick with no IMU sample to read (no data-ready edge came: the board's timer
    /// ran it): counted in [`Counters::imu_missing`]; telemetry as usual. `Boot` and
    /// `WaitImu` go on as in [`Self::tick`] (the IMU's start-up, which sets up its
    /// data-ready output, needs no edge); in `Coarse` and `Fine` there is no gyro
    /// sample to propagate on, so the tick counts as an IMU fault and the estimate
    /// coasts on the last good rate until [`AppConfig::imu_fault_limit`] of them.
    pub fn tick_without_imu<I, S1, S2, T, W>(
        &mut self,
        now_us: u64,
        hw: &mut Hardware<I, S1, S2, T>,
        tm: &mut W,
    ) -> TickSummary
    where
        I: Imu,
        S1: SunSensor,
        S2: SunSensor,
        T: StarCamera,
        W: WholeWrite,
    {
        self.counters.imu_missing = self.counters.imu_missing.wrapping_add(1);
        if matches!(self.mode, Mode::Boot | Mode::WaitImu) {
            return self.tick(now_us, hw, tm);
        }
        self.tick = self.tick.wrapping_add(1);
        self.offered.clear();
        let summary = if self.mode == Mode::GyroLess {
            self.gyroless_tick(now_us, hw, false)
        } else {
            self.after_imu_fault(now_us)
        };
        self.emit(now_us, tm);
        summary
    }

    /// Bytes from the GPS receiver's UART (received at board time `now_us`): each
    /// valid BESTXYZ log sets on-board time and the orbit state.
    pub fn gps_rx(&mut self, now_us: u64, bytes: &[u8]) {
        let n = u32::try_from(bytes.len()).unwrap_or(u32::MAX);
        self.counters.gps_bytes = self.counters.gps_bytes.wrapping_add(n);
        for &b in bytes {
            match self.gps.push(b) {
                None | Some(Ok(Log::Other(_))) => {}
                Some(Err(_)) => self.counters.gps_errors = self.counters.gps_errors.wrapping_add(1),
                Some(Ok(Log::BestXyz(log))) => {
                    if self.refs.bestxyz(&log).is_ok() {
                        self.time_offset_s = Some(log.header.gps_time_s() - now_us as f64 * 1e-6);
                        self.counters.gps_fixes = self.counters.gps_fixes.wrapping_add(1);
                    } else {
                        self.counters.gps_errors = self.counters.gps_errors.wrapping_add(1);
                    }
                }
            }
        }
    }

    /// Bytes from the command link (received at board time `now_us`): each complete
    /// frame is authenticated ([`Security::receive`], which saves its new sequence
    /// window to `store` first), applied if valid, and answered with a verdict packet
    /// on `tm`.
    pub fn uplink_rx<W: WholeWrite, S: RecordStore>(
        &mut self,
        now_us: u64,
        bytes: &[u8],
        tm: &mut W,
        store: &mut S,
    ) {
        for &b in bytes {
            let mut r = match self.uplink.push(b) {
                None => continue,
                Some(Ok(packet)) => self.security.receive(packet, store),
                Some(Err(e)) => Received {
                    apid: 0,
                    seq: 0,
                    command: Err(e),
                },
            };
            if let Ok(cmd) = r.command {
                r.command = self.apply(now_us, cmd).map(|()| cmd);
            }
            if r.command.is_ok() {
                self.counters.commands_accepted = self.counters.commands_accepted.wrapping_add(1);
            } else {
                self.counters.commands_rejected = self.counters.commands_rejected.wrapping_add(1);
            }
            let mut buf = [0u8; MAX_FRAME];
            let n = link::frame_verdict(&r, self.seq[Tm::Verdict as usize], &mut buf);
            self.write_frame(tm, Tm::Verdict, n, &buf);
        }
    }

    /// Carry out a validated command; `Err` (and nothing changed) when the state it
    /// names cannot be taken.
    fn apply(&mut self, now_us: u64, cmd: Command) -> Result<(), Reject> {
        match cmd {
            Command::SetTime { gps_s, leap_s } => {
                self.time_offset_s = Some(gps_s - now_us as f64 * 1e-6);
                self.refs.set_leap_s(f64::from(leap_s));
            }
            Command::StateVector {
                epoch_gps_s,
                r_m,
                v_m_s,
            } => self
                .refs
                .uplink(&r_m, &v_m_s, epoch_gps_s)
                .map_err(|_| Reject::OutOfRange)?,
            Command::ResetFilter => {
                self.coast_gyro = None;
                self.filter.forget();
                self.gyroless.clear();
                self.pending_star = None;
                self.pending_sun.clear();
                if self.mode == Mode::Fine {
                    self.set_mode(Mode::Coarse);
                }
            }
            Command::SetMode(m) => match m {
                Mode::Boot | Mode::WaitImu => {
                    self.coast_gyro = None;
                    self.filter.forget();
                    self.gyroless.clear();
                    self.hold_coarse = false;
                    self.set_mode(Mode::WaitImu);
                }
                Mode::Coarse => {
                    self.hold_coarse = true;
                    if self.mode == Mode::Fine {
                        self.set_mode(Mode::Coarse);
                    }
                }
                Mode::Fine => self.hold_coarse = false,
                // Refused by the parser; entered by the application alone.
                Mode::GyroLess => return Err(Reject::OutOfRange),
            },
            Command::GateProbability(p) => self
                .filter
                .set_gate_probability(p)
                .map_err(|_| Reject::OutOfRange)?,
            // Applied to the IMU at the start of the next tick.
            Command::MagCalibration { matrix, bias_t } => {
                self.pending_mag_cal = Some((matrix, bias_t));
            }
            Command::VectorMounting { slot, dcm } => self
                .filter
                .set_vector_mounting(slot, dcm)
                .map_err(|_| Reject::OutOfRange)?,
            Command::GyroCalibration { terms } => self
                .filter
                .set_gyro_calibration(terms)
                .map_err(|_| Reject::OutOfRange)?,
            Command::TrackerMounting { dcm } => self
                .filter
                .set_star_mounting(dcm)
                .map_err(|_| Reject::OutOfRange)?,
            // Carried out (and saved) by the security layer.
            Command::Key(_) => {}
            Command::Tle { lines } => self
                .refs
                .uplink_tle(&lines[0], &lines[1])
                .map_err(|_| Reject::OutOfRange)?,
        }
        Ok(())
    }
}
