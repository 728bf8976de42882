//! The gyro-less mode scored against the truth, for summary.json's `gyroless`: each
//! attitude packet sent in `GyroLess`, its attitude against the true one with its own
//! 1σ, split by sunlight and eclipse, its rate against the true rate (only the part
//! across the field when the packet says so), and the false-Sun refusals.

use flight::gyroless::FalseSun;
use flight::link::{AttitudeTm, Mode, attitude_flags as flag};
use serde::{Deserialize, Serialize};

use crate::truth::math::{Q, V3, att_error, dcm};
use crate::world::World;

/// Sums over the packets of one lighting.
#[derive(Debug, Clone, Copy, Default)]
struct Part {
    ticks: u64,
    known: u64,
    e2: [f64; 3],
    z2: [f64; 3],
    in3: [u64; 3],
}

/// What the run's gyro-less packets gave.
#[derive(Debug, Clone, Default)]
pub struct GyroLessTally {
    light: Part,
    shadow: Part,
    rate: (f64, u64),
    across: (f64, u64),
    bdot: u64,
}

/// Attitude packets of one lighting in `GyroLess`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GyroLessPart {
    /// Packets.
    pub ticks: u64,
    /// Packets with a gyro-less attitude (the rest: attitude unknown).
    pub attitude_known: u64,
    /// RMS error per body axis of the known attitudes, deg.
    pub rms_deg: [f64; 3],
    /// Fraction of the known attitudes whose error is within 3σ of the packet's own
    /// 1σ, per body axis (0.9973 for a Gaussian error and a right σ).
    pub in_3sigma: [f64; 3],
    /// Mean of (error/σ)² over the axes and packets: 1 for a right σ.
    pub mean_z2: f64,
}

/// summary.json's `gyroless`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GyroLessSummary {
    /// In sunlight (the truth's).
    pub sunlight: GyroLessPart,
    /// In eclipse.
    pub eclipse: GyroLessPart,
    /// RMS of the full rate's error (packets with a rate from two attitudes), deg/s,
    /// and their count.
    pub rate_rms_deg_s: f64,
    /// Packets with a rate from two attitudes.
    pub rate_ticks: u64,
    /// RMS error of the rate across the field against the true rate's part across
    /// the field (packets with only that), deg/s.
    pub across_field_rate_rms_deg_s: f64,
    /// Packets with only the rate across the field.
    pub across_field_ticks: u64,
    /// Packets with a valid B-dot.
    pub bdot_ticks: u64,
    /// Sun readings refused as false (the last status packet's counters): Sun–field
    /// angle, disagreement of the two sensors, residual.
    pub false_sun: [u32; 3],
}

impl GyroLessTally {
    /// One attitude packet `tm` of this step.
    pub fn step(&mut self, world: &World, tm: &AttitudeTm) {
        if tm.mode != Mode::GyroLess {
            return;
        }
        let part = if world.eclipse {
            &mut self.shadow
        } else {
            &mut self.light
        };
        part.ticks += 1;
        if tm.flags & flag::GYROLESS_ATTITUDE != 0 {
            part.known += 1;
            let err = att_error(&world.att.q, &Q::from(tm.q.map(f64::from)));
            for i in 0..3 {
                let z = err[i] / f64::from(tm.sigma[i]);
                part.e2[i] += err[i] * err[i];
                part.z2[i] += z * z;
                part.in3[i] += u64::from(z.abs() <= 3.0);
            }
        }
        let w = V3::from(tm.rate_rad_s.map(f64::from));
        if tm.rate_sigma_rad_s[0] > 0.0 {
            if tm.flags & flag::RATE_ACROSS_FIELD != 0 {
                let b = (dcm(&world.att.q) * world.b_eci).normalize();
                let truth = world.att.w - b * b.dot(&world.att.w);
                self.across.0 += (w - truth).norm_squared();
                self.across.1 += 1;
            } else {
                self.rate.0 += (w - world.att.w).norm_squared();
                self.rate.1 += 1;
            }
        }
        self.bdot += u64::from(tm.flags & flag::BDOT_VALID != 0);
    }

    /// The summary, `None` when the run never flew gyro-less.
    #[must_use]
    pub fn summary(&self, false_sun: Option<FalseSun>) -> Option<GyroLessSummary> {
        if self.light.ticks + self.shadow.ticks == 0 {
            return None;
        }
        let part = |p: &Part| {
            let n = p.known.max(1) as f64;
            GyroLessPart {
                ticks: p.ticks,
                attitude_known: p.known,
                rms_deg: p.e2.map(|s| (s / n).sqrt().to_degrees()),
                in_3sigma: p.in3.map(|c| c as f64 / n),
                mean_z2: p.z2.iter().sum::<f64>() / (3.0 * n),
            }
        };
        let rms = |(s, n): (f64, u64)| (s / n.max(1) as f64).sqrt().to_degrees();
        let f = false_sun.unwrap_or_default();
        Some(GyroLessSummary {
            sunlight: part(&self.light),
            eclipse: part(&self.shadow),
            rate_rms_deg_s: rms(self.rate),
            rate_ticks: self.rate.1,
            across_field_rate_rms_deg_s: rms(self.across),
            across_field_ticks: self.across.1,
            bdot_ticks: self.bdot,
            false_sun: [f.field_angle, f.pair, f.residual],
        })
    }
}
