//! ST-16-class star tracker over NSP (RS-485 UART): READ_RESULT.
//!
//! The READ_RESULT reply layout, little-endian (*uncertain* beyond what open-source
//! drivers agree on):
//!
//! | offset | type | field |
//! |---|---|---|
//! | 0x00 | u32 | sequence number |
//! | 0x04 | u32 | return code: 0x01/0x02 image quality, 0x04/0x08 image success, 0x10 full processing, 0x40 consistent solution |
//! | 0x08 | 4 × f64 | attitude quaternion, component order [`QuaternionOrder`] |
//! | 0x28 | 3 × f64 | angular rate, tracker axes, rad/s (*uncertain* unit) |
//! | 0x40 | f64 | epoch of the image, s (*uncertain* type) |
//!
//! The output is this project's convention (scalar last, ECI → body, `q4 ≥ 0`).

use embedded_hal::delay::DelayNs;
use embedded_io::{Read, ReadReady, Write};

use crate::Error;
use crate::clock::{Clock, PauseClock};
use crate::nsp::{Command, Link, LinkConfig};

/// Bytes of the READ_RESULT data this driver reads.
pub const RESULT_LEN: usize = 0x48;

/// Return-code bits.
pub mod code {
    /// Image quality bits.
    pub const IMAGE_QUALITY: u32 = 0x03;
    /// Image success bits.
    pub const IMAGE_SUCCESS: u32 = 0x0C;
    /// Full processing done.
    pub const FULL_PROCESSING: u32 = 0x10;
    /// Consistent solution.
    pub const CONSISTENT_SOLUTION: u32 = 0x40;
}

/// How the four quaternion doubles are ordered on the wire (*uncertain*).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum QuaternionOrder {
    /// `[q0 (scalar), q1, q2, q3]`.
    ScalarFirst,
    /// `[q1, q2, q3, q4 (scalar)]`.
    ScalarLast,
}

/// Star-tracker settings.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct StarTrackerConfig {
    /// NSP address (0x0E on the unit documented).
    pub address: u8,
    /// Bus settings.
    pub link: LinkConfig,
    /// Wire order of the quaternion.
    pub order: QuaternionOrder,
    /// The tracker reports tracker → ECI rather than ECI → tracker (*uncertain*);
    /// `true` takes the conjugate.
    pub reports_inverse: bool,
    /// Mounting: quaternion of the body → tracker rotation, scalar last.
    pub body_to_tracker: [f64; 4],
    /// Return-code bits that must all be set for a valid solution.
    pub required_code: u32,
    /// Largest accepted `| |q| − 1 |` of the reported quaternion.
    pub norm_tolerance: f64,
}

impl Default for StarTrackerConfig {
    fn default() -> Self {
        StarTrackerConfig {
            address: 0x0E,
            link: LinkConfig::default(),
            order: QuaternionOrder::ScalarFirst,
            reports_inverse: false,
            body_to_tracker: [0.0, 0.0, 0.0, 1.0],
            required_code: code::FULL_PROCESSING | code::CONSISTENT_SOLUTION,
            norm_tolerance: 1e-3,
        }
    }
}

/// A valid attitude solution.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Attitude {
    /// ECI → body (the mounting applied), unit, scalar last, `q4 ≥ 0`.
    pub q_eci_to_body: [f32; 4],
    /// ECI → tracker as reported (order and inverse fixed, normalised), scalar last,
    /// `q4 ≥ 0`: what a filter that models the tracker's mounting and per-axis noise
    /// takes.
    pub q_eci_to_tracker: [f32; 4],
    /// Angular rate in body axes, rad/s.
    pub rate_rad_s: [f32; 3],
}

/// One READ_RESULT.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct StarResult {
    /// Sequence number.
    pub sequence: u32,
    /// Return code as received.
    pub return_code: u32,
    /// Time the image was taken, s on the tracker's clock.
    pub epoch_s: f64,
    /// The solution, if the return code has [`StarTrackerConfig::required_code`], the
    /// quaternion is finite and unit to tolerance, and the rate is finite in f32.
    pub attitude: Option<Attitude>,
}

/// `p ⊗ q` with `A(p ⊗ q) = A(p) A(q)`, scalar last (docs/conventions.md).
fn qmul(p: [f64; 4], q: [f64; 4]) -> [f64; 4] {
    let [p1, p2, p3, p4] = p;
    let [q1, q2, q3, q4] = q;
    [
        p4 * q1 + q4 * p1 - (p2 * q3 - p3 * q2),
        p4 * q2 + q4 * p2 - (p3 * q1 - p1 * q3),
        p4 * q3 + q4 * p3 - (p1 * q2 - p2 * q1),
        p4 * q4 - (p1 * q1 + p2 * q2 + p3 * q3),
    ]
}

/// Rotate `v` by `A(q)` (scalar last).
fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    // A(q) v = v (q4² − e·e) + 2 e (e·v) − 2 q4 (e × v)
    let [e1, e2, e3, w] = q;
    let ev = e1 * v[0] + e2 * v[1] + e3 * v[2];
    let k = w * w - (e1 * e1 + e2 * e2 + e3 * e3);
    let c = [
        e2 * v[2] - e3 * v[1],
        e3 * v[0] - e1 * v[2],
        e1 * v[1] - e2 * v[0],
    ];
    [
        v[0] * k + 2.0 * e1 * ev - 2.0 * w * c[0],
        v[1] * k + 2.0 * e2 * ev - 2.0 * w * c[1],
        v[2] * k + 2.0 * e3 * ev - 2.0 * w * c[2],
    ]
}

/// Decode READ_RESULT data (at least [`RESULT_LEN`] bytes).
pub fn decode_result<E>(data: &[u8], cfg: &StarTrackerConfig) -> Result<StarResult, Error<E>> {
    if data.len() < RESULT_LEN {
        return Err(Error::WrongLength {
            expected: RESULT_LEN,
            got: data.len(),
        });
    }
    let u32_at = |o: usize| u32::from_le_bytes([data[o], data[o + 1], data[o + 2], data[o + 3]]);
    let f64_at = |o: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&data[o..o + 8]);
        f64::from_le_bytes(b)
    };
    let sequence = u32_at(0);
    let return_code = u32_at(4);
    let w = [f64_at(0x08), f64_at(0x10), f64_at(0x18), f64_at(0x20)];
    let rate = [f64_at(0x28), f64_at(0x30), f64_at(0x38)];
    let epoch_s = f64_at(0x40);
    let mut q = match cfg.order {
        QuaternionOrder::ScalarFirst => [w[1], w[2], w[3], w[0]],
        QuaternionOrder::ScalarLast => w,
    };
    if cfg.reports_inverse {
        q = [-q[0], -q[1], -q[2], q[3]];
    }
    let finite = q.iter().chain(rate.iter()).all(|c| c.is_finite());
    let norm = if finite {
        libm::sqrt(q.iter().map(|c| c * c).sum())
    } else {
        f64::NAN
    };
    let code_ok = return_code & cfg.required_code == cfg.required_code;
    let attitude = if code_ok && (norm - 1.0).abs() <= cfg.norm_tolerance {
        let q_et = q.map(|c| c / norm);
        let m = cfg.body_to_tracker;
        // A(q_et) = A(m) A(q_eb)  ⇒  q_eb = m⁻¹ ⊗ q_et; rate_b = A(m)ᵀ rate_t.
        let m_inv = [-m[0], -m[1], -m[2], m[3]];
        let mut q_eb = qmul(m_inv, q_et);
        if q_eb[3] < 0.0 {
            q_eb = q_eb.map(|c| -c);
        }
        let rate_b = rotate(m_inv, rate).map(|c| c as f32);
        // A rate beyond f32's range is no solution either.
        let q_et = if q_et[3] < 0.0 {
            q_et.map(|c| -c)
        } else {
            q_et
        };
        rate_b.iter().all(|c| c.is_finite()).then_some(Attitude {
            q_eci_to_body: q_eb.map(|c| c as f32),
            q_eci_to_tracker: q_et.map(|c| c as f32),
            rate_rad_s: rate_b,
        })
    } else {
        None
    };
    Ok(StarResult {
        sequence,
        return_code,
        epoch_s,
        attitude,
    })
}

/// The star tracker on an NSP link.
#[derive(Debug)]
pub struct StarTracker<U, D, C = PauseClock> {
    link: Link<U, D, C>,
    cfg: StarTrackerConfig,
    last_sequence: Option<u32>,
}

impl<U, D> StarTracker<U, D>
where
    U: Read + ReadReady + Write,
    D: DelayNs,
{
    /// A tracker on `uart`, its reply deadlines counting only the driver's pauses
    /// ([`PauseClock`]).
    pub fn new(uart: U, delay: D, cfg: StarTrackerConfig) -> Self {
        StarTracker::with_clock(uart, delay, PauseClock::default(), cfg)
    }
}

impl<U, D, C> StarTracker<U, D, C>
where
    U: Read + ReadReady + Write,
    D: DelayNs,
    C: Clock,
{
    /// A tracker on `uart` with reply deadlines on `clock` (a board's monotonic timer).
    pub fn with_clock(uart: U, delay: D, clock: C, cfg: StarTrackerConfig) -> Self {
        StarTracker {
            link: Link::with_clock(uart, delay, clock, cfg.link),
            cfg,
            last_sequence: None,
        }
    }

    /// Give back the UART and delay.
    pub fn release(self) -> (U, D) {
        self.link.release()
    }

    /// Read the latest result (READ_RESULT, no request data). A result whose sequence
    /// number is the last one returned is [`Error::StaleResult`]: the tracker has no
    /// new image yet, and its solution must not be used twice.
    pub fn read_result(&mut self) -> Result<StarResult, Error<U::Error>> {
        let r = self
            .link
            .transact(self.cfg.address, Command::ReadResult, &[])?;
        let res = decode_result(&r, &self.cfg)?;
        if self.last_sequence == Some(res.sequence) {
            return Err(Error::StaleResult {
                sequence: res.sequence,
            });
        }
        self.last_sequence = Some(res.sequence);
        Ok(res)
    }
}
