//! What a run produces: its error type, the rows of its run files, its summary.

use serde::{Deserialize, Serialize};

use crate::truth::math::{Q, V3};

/// Per-sensor counts.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq)]
pub struct PerSensor<T> {
    /// Star tracker.
    pub star: T,
    /// Sun sensor 1.
    pub sun1: T,
    /// Sun sensor 2.
    pub sun2: T,
    /// Magnetometer.
    pub mag: T,
}

/// One sensor's mounting, as written to `summary.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Mounting {
    /// Body → sensor as flown (the true mounting), row-major.
    pub dcm_body_to_sensor: [[f64; 3]; 3],
    /// The true mounting's rotation from the configured one (sensor frame), deg.
    pub knowledge_error_deg: [f64; 3],
}

/// The results of one run (`summary.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Master seed.
    pub seed: u64,
    /// RAAN flown, deg (drawn per run under `[dispersion]`).
    pub raan_deg: f64,
    /// Initial attitude flown, 3-2-1 Euler angles ECI → body, deg.
    pub initial_euler_321_deg: [f64; 3],
    /// Initial body rate flown, rad/s.
    pub initial_rate_rad_s: [f64; 3],
    /// Start, UTC.
    pub epoch_utc: String,
    /// Truth field model.
    pub field_model: String,
    /// On-board field model for the filter's references.
    pub flight_field_model: String,
    /// The on-board field model's error against the field flown, along the run (at
    /// the true position, external perturbation included): RMS and largest, nT.
    pub onboard_field_error_nt: [f64; 2],
    /// With Earth albedo on: the angle between what the sun sensors see (Sun and Earth
    /// light together) and the Sun, over their samples with the Sun in view: RMS and
    /// largest, degrees (0 without albedo).
    #[serde(default)]
    pub sun_albedo_error_deg: [f64; 2],
    /// Sun-sensor mountings.
    pub mounting: std::collections::BTreeMap<String, Mounting>,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Metrics are over t ≥ this, s.
    pub metrics_from_s: f64,
    /// Steps scored (those at t ≥ `metrics_from_s` with the filter running); 0 means
    /// the metrics below are empty (null in JSON) and [`Summary::unscored_reason`]
    /// says why.
    #[serde(default)]
    pub scored_steps: usize,
    /// Per-axis RMS attitude error, deg.
    pub rms_deg: [f64; 3],
    /// The thesis's Table 15 figure for this scenario, deg.
    pub thesis_rms_deg: Option<[f64; 3]>,
    /// Largest attitude error (norm), deg.
    pub max_error_deg: f64,
    /// Per-axis RMS bias error, °/s.
    pub bias_rms_deg_s: [f64; 3],
    /// The filter's own RMS 1σ per axis, deg.
    pub sigma_rms_deg: [f64; 3],
    /// Fraction of steps with the error inside ±3σ, per axis.
    pub in_3sigma: [f64; 3],
    /// Mean NEES of the 6-state error (6 for a consistent filter).
    pub nees_mean: f64,
    /// Mean of `(δθᵢ/σᵢ)²` per attitude axis (1 for a consistent filter).
    pub nees_axis_mean: [f64; 3],
    /// Mean NIS per sensor over its used measurements.
    pub nis_mean: PerSensor<f64>,
    /// Measurements used per sensor.
    pub used: PerSensor<u32>,
    /// Measurements gated per sensor.
    pub gated: PerSensor<u32>,
    /// Time the filter initialised, s.
    pub initialised_at_s: f64,
    /// Mode changes the spacecraft reported.
    pub mode_transitions: u16,
    /// Of those, the ones from the scoring start on (`metrics_from_s`).
    #[serde(default)]
    pub mode_transitions_scored: u16,
    /// Telemetry frames decoded on the ground.
    pub telemetry_frames: u64,
    /// Telemetry frames the ground could not decode.
    pub telemetry_errors: u64,
    /// Telemetry packets missing from the per-APID sequence counts.
    pub telemetry_lost: u64,
    /// Frames and readings the application refused, from its last status packet:
    /// IMU, sun-sensor and star-tracker faults (a bus error, a time-out, a bad or
    /// foreign frame), star solutions refused (flagged invalid, repeated), magnetometer readings
    /// refused (magnitude), GPS logs refused. (Sun readings without the Sun in view are not counted here.)
    pub rejected: u64,
    /// Filter (re-)initialisations, from the last status packet.
    pub filter_inits: u32,
    /// The flight software's verdict on each telecommand, in the order they came down.
    #[serde(default)]
    pub telecommand_verdicts: Vec<TelecommandVerdict>,
    /// What the attacker of an `uplink_attack` fault sent and got accepted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uplink_attack: Option<AttackTally>,
    /// The command-security refusal counters of the last status packet.
    #[serde(default)]
    pub command_security: Option<SecurityCounts>,
    /// Error of the position the flight application believed (its reference service:
    /// GPS, state vector or TLE) against the truth, per day of the run.
    #[serde(default)]
    pub believed_position_error: Vec<PositionError>,
    /// The gyro-less mode's attitude, rate and false-Sun figures, when it flew.
    #[serde(default)]
    pub gyroless: Option<crate::run::gyroless::GyroLessSummary>,
    /// Each mode the attitude telemetry reported, from the step it was first seen.
    #[serde(default)]
    pub modes: Vec<ModeChange>,
    /// Wall time of the closed loop, s.
    pub wall_s: f64,
    /// Simulated seconds per wall second.
    pub speed_factor: f64,
}

/// One day's error of the believed position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PositionError {
    /// Day of the run, from 0.
    pub day: u32,
    /// RMS over the day's ticks, m.
    pub rms_m: f64,
    /// Largest, m.
    pub max_m: f64,
}

/// The attacker's frames and the ones the spacecraft accepted.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct AttackTally {
    /// Frames sent, by attack.
    pub frames: Vec<(String, u64)>,
    /// Accepted verdicts not for a command the ground sent, or for one of the
    /// ground's a second time: attack frames the spacecraft took.
    pub accepted: u64,
    /// The ground's own commands accepted (each once).
    pub genuine_accepted: u64,
    /// Commands the ground sent.
    pub genuine_sent: u64,
}

impl AttackTally {
    /// The tally of a run's attacker against the ground's verdicts.
    pub fn of(a: &crate::attacker::Attacker, g: &crate::ground::Ground) -> AttackTally {
        let mut seen = std::collections::HashSet::new();
        let sent: std::collections::HashSet<(u16, u16)> = g.sent.iter().copied().collect();
        let (mut accepted, mut genuine) = (0, 0);
        for &(apid, seq, code) in &g.verdicts {
            if code != 0 {
                continue;
            }
            if sent.contains(&(apid, seq)) && seen.insert((apid, seq)) {
                genuine += 1;
            } else {
                accepted += 1;
            }
        }
        AttackTally {
            frames: a
                .sent
                .iter()
                .map(|(k, n)| (k.name().to_string(), *n))
                .collect(),
            accepted,
            genuine_accepted: genuine,
            genuine_sent: g.sent.len() as u64,
        }
    }
}

/// The command-security layer's refusals (flight/README.md, "Telecommand security").
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SecurityCounts {
    /// MAC mismatches.
    pub bad_mac: u32,
    /// Replays (number seen, or older than the window).
    pub replay: u32,
    /// Unknown security parameter index.
    pub unknown_association: u32,
    /// Association without an active key.
    pub key_not_active: u32,
    /// Malformed security header.
    pub bad_header: u32,
    /// Key loads that failed their unwrapping.
    pub key_unwrap: u32,
    /// Records the store would not save.
    pub store_faults: u32,
}

impl From<flight::sdls::SecurityCounters> for SecurityCounts {
    fn from(c: flight::sdls::SecurityCounters) -> Self {
        SecurityCounts {
            bad_mac: c.bad_mac,
            replay: c.replay,
            unknown_association: c.unknown_sa,
            key_not_active: c.key_inactive,
            bad_header: c.bad_header,
            key_unwrap: c.key_unwrap,
            store_faults: c.store_faults,
        }
    }
}

/// The flight software's verdict on one telecommand, as its telemetry reported it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct TelecommandVerdict {
    /// The command's APID.
    pub apid: u16,
    /// The command's sequence count.
    pub seq: u16,
    /// 0 accepted; else why it was refused: 1 truncated, 2 CRC, 3 not a telecommand,
    /// 4 unknown APID, 5 wrong length, 6 not finite, 7 out of range, 8 framing, 9 bad
    /// MAC, 10 replay, 11 unknown association, 12 key not active, 13 security header,
    /// 14 key unwrap, 15 key state, 16 store (flight/README.md).
    pub code: u8,
}

impl Summary {
    /// Why a run scored nothing, or `None` if it scored at least one step.
    pub fn unscored_reason(&self) -> Option<String> {
        if self.scored_steps > 0 {
            None
        } else if self.duration_s < self.metrics_from_s {
            Some(format!(
                "the run ends at {:.0} s, before scoring starts at {:.0} s \
                 (score earlier with --metrics-from, or fly longer with --duration)",
                self.duration_s, self.metrics_from_s
            ))
        } else {
            Some(format!(
                "the filter never ran at or after {:.0} s (it started at {:.2} s)",
                self.metrics_from_s, self.initialised_at_s
            ))
        }
    }
}

/// One row of `truth.csv`.
#[derive(Debug, Clone, Copy)]
pub struct TruthRow {
    /// Time, s.
    pub t: f64,
    /// ECI → body.
    pub q: Q,
    /// Body rate, rad/s.
    pub w: V3,
    /// Effective gyro bias (bias plus scale/misalignment error × rate), rad/s.
    pub bias: V3,
    /// ECI position, m.
    pub r: V3,
    /// In the Earth's shadow.
    pub eclipse: bool,
    /// The Sun inside each sun sensor's field of view and not eclipsed.
    pub sun_visible: [bool; 2],
    /// The star tracker's latest image gave a valid solution.
    pub star_valid: bool,
}

/// One row of `measurements.csv`.
#[derive(Debug, Clone, Copy)]
pub struct MeasRow {
    /// Time tag, s.
    pub t: f64,
    /// `gyro`, `star`, `sun1`, `sun2`, `mag`.
    pub sensor: &'static str,
    /// Value (3 or 4 used).
    pub m: [f64; 4],
    /// Components of `m` used.
    pub n: usize,
    /// Reference vector, if any.
    pub r: Option<[f64; 3]>,
}

/// A mode the attitude telemetry reported, from run time `t_s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeChange {
    /// Run time, s.
    pub t_s: f64,
    /// The mode (`Boot`, `WaitImu`, `Coarse`, `Fine`, `GyroLess`).
    pub mode: String,
}

/// One row of `estimate.csv`.
#[derive(Debug, Clone, Copy)]
pub struct EstRow {
    /// Time, s.
    pub t: f64,
    /// ECI → body.
    pub q: [f32; 4],
    /// Gyro bias, rad/s.
    pub bias: [f32; 3],
    /// 1σ of the error state.
    pub sigma: [f32; 6],
}

/// Everything a run logged.
#[derive(Debug, Default, Clone)]
pub struct Logs {
    /// Truth.
    pub truth: Vec<TruthRow>,
    /// Measurements.
    pub meas: Vec<MeasRow>,
    /// Estimates.
    pub est: Vec<EstRow>,
    /// Every step after initialisation, for plots.
    pub samples: Vec<Sample>,
    /// Residual angle of each measurement against the estimate before its update:
    /// (t, sensor, deg).
    pub residuals: Vec<(f64, &'static str, f64)>,
    /// Each mode the spacecraft reported, from the time it was first seen in the
    /// attitude telemetry: (t, mode).
    pub modes: Vec<(f64, flight::link::Mode)>,
    /// Each status packet received: (t, status).
    pub status: Vec<(f64, flight::link::Status)>,
}

/// Options of one run beyond the scenario.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions {
    /// Master seed of every random source.
    pub seed: u64,
    /// Keep per-step logs.
    pub log: bool,
    /// Sample a [`Series`] every this many steps (0: none).
    pub series_every: usize,
}

/// One sample of a run's error history (for Monte Carlo statistics and plots).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(into = "[f64; 15]", from = "[f64; 15]")]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// Attitude error per body axis, rad.
    pub err: [f64; 3],
    /// Filter 1σ per attitude axis, rad.
    pub sigma: [f64; 3],
    /// Attitude NEES `δθᵀ P_αα⁻¹ δθ` (3 dof).
    pub nees_att: f64,
    /// Bias error, rad/s.
    pub bias_err: [f64; 3],
    /// Filter 1σ per bias axis, rad/s.
    pub bias_sigma: [f64; 3],
    /// Trace of P.
    pub trace_p: f64,
}

/// A run's samples every `series_every` steps after initialisation.
pub type Series = Vec<Sample>;

/// A sample as 15 numbers, for compact partial results: t, err, sigma, NEES, bias
/// error, bias σ, trace P.
impl From<Sample> for [f64; 15] {
    fn from(s: Sample) -> [f64; 15] {
        let ([e0, e1, e2], [s0, s1, s2]) = (s.err, s.sigma);
        let ([b0, b1, b2], [c0, c1, c2]) = (s.bias_err, s.bias_sigma);
        [
            s.t, e0, e1, e2, s0, s1, s2, s.nees_att, b0, b1, b2, c0, c1, c2, s.trace_p,
        ]
    }
}

impl From<[f64; 15]> for Sample {
    fn from(v: [f64; 15]) -> Sample {
        Sample {
            t: v[0],
            err: [v[1], v[2], v[3]],
            sigma: [v[4], v[5], v[6]],
            nees_att: v[7],
            bias_err: [v[8], v[9], v[10]],
            bias_sigma: [v[11], v[12], v[13]],
            trace_p: v[14],
        }
    }
}

/// A run's result.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The summary.
    pub summary: Summary,
    /// The logs, if asked for.
    pub logs: Option<Logs>,
    /// The sampled series, if asked for.
    pub series: Series,
    /// Instructions of each tick, where the spacecraft counts them (under QEMU; empty
    /// on the host).
    pub instructions: Vec<u32>,
}
