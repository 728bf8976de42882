//! Faults a scenario can inject, each with a start time and a duration, any number at
//! once (`[[faults]]` tables in the scenario TOML, `kind` naming the fault):
//!
//! | kind | does, while active |
//! |---|---|
//! | `star_outage` | the tracker takes no new image (its last solution stays, same sequence number) |
//! | `star_invalid` | solutions come flagged invalid (return code without the "consistent solution" bit) |
//! | `star_stuck` | the tracker repeats its last attitude under new sequence numbers and time tags |
//! | `star_outlier` | each solution is rotated `angle_deg` about a random axis |
//! | `star_time_offset` | each solution's time tag is `offset_s` off |
//! | `sun_dead` | SS-411 `sensor` (0 or 1) does not answer |
//! | `sun_blind` | SS-411 `sensor` reports its boresight with full quality (a saturated detector) |
//! | `mag_torquer` | the magnetometer reads `offset_t` (T, body) more during the first `on_s` of every `period_s` |
//! | `mag_spike` | the magnetometer reads `magnitude_t` more on one random axis every `every_s` |
//! | `mag_stuck_axis` | magnetometer axis `axis` holds the value it had when the fault began |
//! | `gyro_bias_step` | the gyro bias steps by `step_deg_s` (°/s) at the start and stays |
//! | `uart_bit_flips` | every byte on the NSP bus, both ways, has each bit flipped with probability `ber` |
//! | `nsp_drop` | each NSP reply is lost with probability `probability` |
//! | `nsp_duplicate` | each NSP reply is sent twice with probability `probability` |
//! | `nsp_split` | NSP replies reach the receiver in pieces (every read returns part of what has arrived) |
//! | `nsp_late` | each NSP reply comes with probability `probability` after the driver's deadline (during its next exchange) |
//! | `nsp_wrong_address` | each NSP reply carries another device's source address with probability `probability` |
//! | `imu_reset` | the ADIS16405 resets at the start (registers to power-on values, DIAG_STAT supply-low) and does not drive MISO for `duration_s` (PROD_ID and every output read 0) |
//! | `mcu_reset` | the flight computer (the MCU alone) resets at the start and is held in reset for `duration_s`: no ticks and no telemetry, the bytes sent to it lost; then the application, its drivers and the board's UARTs start again from their power-on state, while the sensors keep theirs (the ADIS16405 its registers and sample mode, the GPS receiver its configuration) |
//! | `imu_missed_ready` | each ADIS16405 sample is missed with probability `probability` (the burst has no new-data bit) |
//! | `imu_jitter` | each sample's interval ends `sigma_s` (1σ, Gaussian, clipped at 3σ) off the tick |
//! | `gyro_failed` | the ADIS16405's three gyros fail and the device reports it: every output word carries EA and DIAG_STAT reads the gyro self-test failures (bits 12:10) and the self-test error (bit 5), as its self-test would find them; the gyro words read 0, the rest of the sample stays good (a simplification: the part only sets those bits after a self-test, so a flight computer would run one on the first sample it doubts) |
//! | `gyro_saturation` | the gyro's sensing element clips at `limit_deg_s` and flags over-range (DIAG_STAT bit 4) |
//! | `spi_bit_flips` | every byte the ADIS16405 sends has each bit flipped with probability `ber` |
//! | `sun_albedo` | SS-411 `sensor` sees the sunlit Earth as a second source: its reading is the centroid of the Sun and the nadir direction, the Earth weighted `ratio` (when the nadir is inside the field of view; alone in eclipse) |
//! | `star_exclusion` | the tracker has no solution while its boresight is within `sun_deg` of the Sun or `earth_limb_deg` of the Earth's limb (its solutions come flagged invalid) |
//! | `uplink_attack` | a second sender on the uplink sends one frame every `every_s`, of the kind `attack` names ([`Attack`]), built from the ground's frames it has overheard (`crate::attacker`) |

use serde::{Deserialize, Serialize};

/// One fault (the table in the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Fault {
    /// No new star-tracker image.
    StarOutage {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
    },
    /// Star-tracker solutions flagged invalid.
    StarInvalid {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
    },
    /// The tracker repeats its last attitude under new sequence numbers.
    StarStuck {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
    },
    /// Solutions rotated by a fixed angle about a random axis.
    StarOutlier {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// The rotation, deg.
        angle_deg: f64,
    },
    /// Solutions' time tags offset.
    StarTimeOffset {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Offset, s (positive: tagged later than taken).
        offset_s: f64,
    },
    /// An SS-411 that does not answer.
    SunDead {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Which sensor, 0 or 1.
        sensor: u8,
    },
    /// An SS-411 reporting its boresight with full quality.
    SunBlind {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Which sensor, 0 or 1.
        sensor: u8,
    },
    /// A magnetorquer's field at the magnetometer while it fires.
    MagTorquer {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Field offset while on, T (body axes).
        offset_t: [f64; 3],
        /// On time in each period, s.
        on_s: f64,
        /// Period, s.
        period_s: f64,
    },
    /// Single-sample spikes.
    MagSpike {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Spike size, T.
        magnitude_t: f64,
        /// Time between spikes, s.
        every_s: f64,
    },
    /// One magnetometer axis frozen.
    MagStuckAxis {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Axis 0, 1 or 2.
        axis: u8,
    },
    /// A step in the gyro bias.
    GyroBiasStep {
        /// When, s.
        start_s: f64,
        /// Unused (the step stays); kept so every fault has one.
        duration_s: f64,
        /// The step, °/s per body axis.
        step_deg_s: [f64; 3],
    },
    /// Bit errors on the NSP bus.
    UartBitFlips {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Probability of each bit being flipped.
        ber: f64,
    },
    /// Lost NSP replies.
    NspDrop {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Probability of each reply being lost.
        probability: f64,
    },
    /// Duplicated NSP replies.
    NspDuplicate {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Probability of each reply being sent twice.
        probability: f64,
    },
    /// NSP replies arriving in pieces.
    NspSplit {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
    },
    /// NSP replies after the deadline.
    NspLate {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Probability of each reply being late.
        probability: f64,
    },
    /// NSP replies from the wrong address.
    NspWrongAddress {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Probability of each reply carrying another device's address.
        probability: f64,
    },
    /// An ADIS16405 reset (a power glitch).
    ImuReset {
        /// When, s.
        start_s: f64,
        /// Time the device does not answer, s.
        duration_s: f64,
    },
    /// A reset of the flight computer alone (a watchdog or a debugger).
    McuReset {
        /// When, s.
        start_s: f64,
        /// Time held in reset, s.
        duration_s: f64,
    },
    /// Missed ADIS16405 samples.
    ImuMissedReady {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Probability of each sample being missed.
        probability: f64,
    },
    /// Sample-period jitter.
    ImuJitter {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// 1σ offset of each sample interval's end, s.
        sigma_s: f64,
    },
    /// The gyros failed, flagged by the device.
    GyroFailed {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
    },
    /// A gyro clipping below the rates flown.
    GyroSaturation {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Clip level, °/s.
        limit_deg_s: f64,
    },
    /// Bit errors on the ADIS16405's MISO line.
    SpiBitFlips {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Probability of each bit being flipped.
        ber: f64,
    },
    /// The sunlit Earth seen by a sun sensor.
    SunAlbedo {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Which sensor, 0 or 1.
        sensor: u8,
        /// The Earth's weight against the Sun's (Sun = 1).
        ratio: f64,
    },
    /// Someone else on the uplink.
    UplinkAttack {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// What it sends.
        attack: Attack,
        /// One frame every this many seconds.
        every_s: f64,
    },
    /// Star-tracker Sun and Earth-limb exclusion.
    StarExclusion {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Sun exclusion half-angle, deg.
        sun_deg: f64,
        /// Earth-limb exclusion angle above the limb, deg.
        earth_limb_deg: f64,
    },
}

impl Fault {
    /// Start and duration, s.
    pub fn window(&self) -> (f64, f64) {
        // Every fault has a start and a duration; the macro spells the one pattern
        // for each variant.
        macro_rules! start_and_duration {
            ($($v:ident),+ $(,)?) => {
                match *self {
                    $(Fault::$v { start_s, duration_s, .. })|+ => (start_s, duration_s),
                }
            };
        }
        start_and_duration!(
            StarOutage,
            StarInvalid,
            StarStuck,
            StarOutlier,
            StarTimeOffset,
            SunDead,
            SunBlind,
            MagTorquer,
            MagSpike,
            MagStuckAxis,
            GyroBiasStep,
            UartBitFlips,
            NspDrop,
            NspDuplicate,
            NspSplit,
            NspLate,
            NspWrongAddress,
            ImuReset,
            McuReset,
            ImuMissedReady,
            ImuJitter,
            GyroFailed,
            GyroSaturation,
            SpiBitFlips,
            SunAlbedo,
            StarExclusion,
            UplinkAttack,
        )
    }

    /// A fault of the NSP bus (applied by [`crate::wire::nsp::BusNoise`]).
    pub fn on_nsp_bus(&self) -> bool {
        matches!(
            self,
            Fault::UartBitFlips { .. }
                | Fault::NspDrop { .. }
                | Fault::NspDuplicate { .. }
                | Fault::NspSplit { .. }
                | Fault::NspLate { .. }
                | Fault::NspWrongAddress { .. }
        )
    }

    /// Active at `t`.
    pub fn active(&self, t: f64) -> bool {
        let (a, d) = self.window();
        t >= a && t < a + d
    }

    /// The `kind` name.
    pub fn kind(&self) -> &'static str {
        match self {
            Fault::StarOutage { .. } => "star_outage",
            Fault::StarInvalid { .. } => "star_invalid",
            Fault::StarStuck { .. } => "star_stuck",
            Fault::StarOutlier { .. } => "star_outlier",
            Fault::StarTimeOffset { .. } => "star_time_offset",
            Fault::SunDead { .. } => "sun_dead",
            Fault::SunBlind { .. } => "sun_blind",
            Fault::MagTorquer { .. } => "mag_torquer",
            Fault::MagSpike { .. } => "mag_spike",
            Fault::MagStuckAxis { .. } => "mag_stuck_axis",
            Fault::GyroBiasStep { .. } => "gyro_bias_step",
            Fault::UartBitFlips { .. } => "uart_bit_flips",
            Fault::NspDrop { .. } => "nsp_drop",
            Fault::NspDuplicate { .. } => "nsp_duplicate",
            Fault::NspSplit { .. } => "nsp_split",
            Fault::NspLate { .. } => "nsp_late",
            Fault::NspWrongAddress { .. } => "nsp_wrong_address",
            Fault::ImuReset { .. } => "imu_reset",
            Fault::McuReset { .. } => "mcu_reset",
            Fault::ImuMissedReady { .. } => "imu_missed_ready",
            Fault::ImuJitter { .. } => "imu_jitter",
            Fault::GyroFailed { .. } => "gyro_failed",
            Fault::GyroSaturation { .. } => "gyro_saturation",
            Fault::SpiBitFlips { .. } => "spi_bit_flips",
            Fault::SunAlbedo { .. } => "sun_albedo",
            Fault::StarExclusion { .. } => "star_exclusion",
            Fault::UplinkAttack { .. } => "uplink_attack",
        }
    }

    /// Check the parameters.
    pub fn validate(&self) -> Result<(), String> {
        let (a, d) = self.window();
        if !(a.is_finite() && a >= 0.0 && d.is_finite() && d >= 0.0) {
            return Err(format!(
                "{}: start_s and duration_s must be ≥ 0",
                self.kind()
            ));
        }
        let prob = |p: f64, k: &str| {
            if (0.0..=1.0).contains(&p) {
                Ok(())
            } else {
                Err(format!("{}: {k} must be in [0, 1], got {p}", self.kind()))
            }
        };
        match *self {
            Fault::SunDead { sensor, .. }
            | Fault::SunBlind { sensor, .. }
            | Fault::SunAlbedo { sensor, .. }
                if sensor > 1 =>
            {
                Err(format!("{}: sensor must be 0 or 1", self.kind()))
            }
            Fault::MagStuckAxis { axis, .. } if axis > 2 => {
                Err("mag_stuck_axis: axis must be 0, 1 or 2".into())
            }
            Fault::MagTorquer { on_s, period_s, .. } if !(period_s > 0.0 && on_s >= 0.0) => {
                Err("mag_torquer: period_s must be > 0 and on_s ≥ 0".into())
            }
            Fault::MagSpike { every_s, .. } if every_s <= 0.0 || every_s.is_nan() => {
                Err("mag_spike: every_s must be > 0".into())
            }
            Fault::UartBitFlips { ber, .. } => prob(ber, "ber"),
            Fault::NspDrop { probability, .. }
            | Fault::NspDuplicate { probability, .. }
            | Fault::NspLate { probability, .. }
            | Fault::NspWrongAddress { probability, .. }
            | Fault::ImuMissedReady { probability, .. } => prob(probability, "probability"),
            Fault::SpiBitFlips { ber, .. } => prob(ber, "ber"),
            Fault::ImuJitter { sigma_s, .. } if !(0.0..0.01).contains(&sigma_s) => {
                Err("imu_jitter: sigma_s must be in [0, 0.01) s".into())
            }
            Fault::GyroSaturation { limit_deg_s, .. }
                if limit_deg_s.is_nan() || limit_deg_s <= 0.0 =>
            {
                Err("gyro_saturation: limit_deg_s must be > 0".into())
            }
            Fault::SunAlbedo { ratio, .. } if !(ratio >= 0.0 && ratio.is_finite()) => {
                Err("sun_albedo: ratio must be ≥ 0".into())
            }
            Fault::StarExclusion {
                sun_deg,
                earth_limb_deg,
                ..
            } if !((0.0..=180.0).contains(&sun_deg) && (0.0..=90.0).contains(&earth_limb_deg)) => {
                Err(
                    "star_exclusion: sun_deg must be in [0, 180] and earth_limb_deg in [0, 90]"
                        .into(),
                )
            }
            Fault::UplinkAttack { every_s, .. } if !(every_s >= 0.05 && every_s.is_finite()) => {
                Err("uplink_attack: every_s must be ≥ 0.05 s (one tick)".into())
            }
            _ => Ok(()),
        }
    }
}

/// What an attacker on the uplink sends (the frames it overheard are the ground's).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Attack {
    /// Commands sealed under a key of its own, with sequence numbers above the
    /// ground's.
    Forged,
    /// The overheard frames again, in the order they were sent.
    Replay,
    /// The last frames overheard (at most the spacecraft's replay window of them),
    /// newest first.
    ReorderedInWindow,
    /// The frames overheard before the last window's worth, newest first.
    ReorderedOutsideWindow,
    /// Overheard frames with their MAC cut to 8 bytes (length and CRC made good).
    TruncatedMac,
    /// Commands sealed under the operational key the ground has since retired, with
    /// sequence numbers above the ground's.
    RetiredKey,
    /// Overheard frames with one bit of the security header flipped (CRC made good).
    HeaderBitFlip,
}

impl Attack {
    /// Every kind.
    pub const ALL: [Attack; 7] = [
        Attack::Forged,
        Attack::Replay,
        Attack::ReorderedInWindow,
        Attack::ReorderedOutsideWindow,
        Attack::TruncatedMac,
        Attack::RetiredKey,
        Attack::HeaderBitFlip,
    ];

    /// The name a scenario uses.
    pub fn name(&self) -> &'static str {
        match self {
            Attack::Forged => "forged",
            Attack::Replay => "replay",
            Attack::ReorderedInWindow => "reordered_in_window",
            Attack::ReorderedOutsideWindow => "reordered_outside_window",
            Attack::TruncatedMac => "truncated_mac",
            Attack::RetiredKey => "retired_key",
            Attack::HeaderBitFlip => "header_bit_flip",
        }
    }
}
