//! The recorded `thesis-4` inputs (`data/thesis4-60s.bin`, written by
//! `cargo xtask record-inputs` from a `host-sim` run): one record per 20 Hz step of
//! what the production drivers decoded, read straight from flash.
//!
//! Layout, little-endian: `b"EKFB"`, `u32` step count, then per step `u32` flags
//! (bit 0 gyro, 1 magnetometer, 2 sun sensor 1, 3 sun sensor 2, 4 star tracker) and 26
//! `f32`: gyro rad/s ×3; magnetometer T ×3 and its ECI model field T ×3; sun sensor 1
//! unit vector ×3 and ECI Sun ×3; sun sensor 2 the same; star quaternion ECI→tracker
//! ×4 (scalar last).

use ekf_core::{Measurement, StarMeasurement, VectorMeasurement};

static DATA: &[u8] = include_bytes!("../data/thesis4-60s.bin");

/// Bytes per step record.
const RECORD: usize = 4 + 26 * 4;
/// Step of the recording, µs.
pub const STEP_US: u64 = 50_000;
/// Magnetometer noise of the recording's scenario, T (ADIS16405, docs/simulator-defaults.md).
const MAG_NOISE_T: f32 = 1.25e-7;

/// One recorded step.
#[derive(Clone, Copy, Debug)]
pub struct Step {
    /// Time of the step, µs.
    pub t_us: u64,
    /// Gyro sample, rad/s (absent at step 0).
    pub gyro: Option<[f32; 3]>,
    /// The step's measurements, in the order the simulator fuses them.
    pub set: [Option<Measurement>; 4],
}

impl Step {
    /// The measurements present.
    pub fn measurements(&self, out: &mut [Measurement; 4]) -> usize {
        let mut n = 0;
        for m in self.set.iter().flatten() {
            out[n] = *m;
            n += 1;
        }
        n
    }
}

/// Number of recorded steps (0 when the file is malformed).
pub fn len() -> usize {
    if DATA.len() < 8 || &DATA[..4] != b"EKFB" {
        return 0;
    }
    let n = u32::from_le_bytes([DATA[4], DATA[5], DATA[6], DATA[7]]) as usize;
    n.min((DATA.len() - 8) / RECORD)
}

/// Step `k`, or `None` past the end.
pub fn step(k: usize) -> Option<Step> {
    if k >= len() {
        return None;
    }
    let rec = DATA.get(8 + k * RECORD..8 + (k + 1) * RECORD)?;
    let word = |i: usize| [rec[4 * i], rec[4 * i + 1], rec[4 * i + 2], rec[4 * i + 3]];
    let flags = u32::from_le_bytes(word(0));
    let f = |i: usize| f32::from_le_bytes(word(1 + i));
    let v3 = |i: usize| [f(i), f(i + 1), f(i + 2)];
    let t_us = k as u64 * STEP_US;
    let vector = |slot: u8, dir: [f32; 3], r: [f32; 3], sigma_rad: Option<f32>| {
        Measurement::Vector(VectorMeasurement {
            slot,
            dir_sensor: dir,
            ref_eci: r,
            t_us,
            sigma_rad,
        })
    };
    let mut set = [None; 4];
    if flags & 2 != 0 {
        let r = v3(6);
        let bn = libm::sqrtf(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
        set[0] = Some(vector(2, v3(3), r, Some(MAG_NOISE_T / bn)));
    }
    if flags & 4 != 0 {
        set[1] = Some(vector(0, v3(9), v3(12), None));
    }
    if flags & 8 != 0 {
        set[2] = Some(vector(1, v3(15), v3(18), None));
    }
    if flags & 16 != 0 {
        set[3] = Some(Measurement::Star(StarMeasurement {
            q_eci_to_tracker: [f(21), f(22), f(23), f(24)],
            t_us,
        }));
    }
    Some(Step {
        t_us,
        gyro: (flags & 1 != 0).then(|| v3(0)),
        set,
    })
}
