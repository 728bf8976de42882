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
}

impl Fault {
    /// Start and duration, s.
    pub fn window(&self) -> (f64, f64) {
        match *self {
            Fault::StarOutage {
                start_s,
                duration_s,
            }
            | Fault::StarInvalid {
                start_s,
                duration_s,
            }
            | Fault::StarStuck {
                start_s,
                duration_s,
            }
            | Fault::StarOutlier {
                start_s,
                duration_s,
                ..
            }
            | Fault::StarTimeOffset {
                start_s,
                duration_s,
                ..
            }
            | Fault::SunDead {
                start_s,
                duration_s,
                ..
            }
            | Fault::SunBlind {
                start_s,
                duration_s,
                ..
            }
            | Fault::MagTorquer {
                start_s,
                duration_s,
                ..
            }
            | Fault::MagSpike {
                start_s,
                duration_s,
                ..
            }
            | Fault::MagStuckAxis {
                start_s,
                duration_s,
                ..
            }
            | Fault::GyroBiasStep {
                start_s,
                duration_s,
                ..
            }
            | Fault::UartBitFlips {
                start_s,
                duration_s,
                ..
            }
            | Fault::NspDrop {
                start_s,
                duration_s,
                ..
            } => (start_s, duration_s),
        }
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
            Fault::SunDead { sensor, .. } | Fault::SunBlind { sensor, .. } if sensor > 1 => {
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
            Fault::NspDrop { probability, .. } => prob(probability, "probability"),
            _ => Ok(()),
        }
    }
}
