//! A simulated ADIS16405 on SPI: a register file, the two-frame read protocol, byte
//! writes, and burst reads of twelve output words (datasheet Rev. B facts).
//!
//! The registers are the device's own: an MCU reset does not touch them (only a
//! software reset, a power glitch — the `imu_reset` fault — or a new device does), so
//! a flight computer that restarts finds the device in the mode it left it in. Given
//! the board's clock ([`AdisDevice::set_clock`]), the device refuses a frame that
//! comes sooner after the last than its mode's stall allows: 75 µs in low-power mode
//! (SMPL_PRD[7:0] > 0x08), 9 µs otherwise (the datasheet's minimum; *uncertain*) —
//! recorded as a protocol violation, which fails the run.

use std::cell::RefCell;
use std::rc::Rc;

use embedded_hal::spi::{ErrorKind, ErrorType, Operation, SpiDevice};
use rand::rngs::StdRng;

use super::ProtocolLog;
use super::uart::SimTime;

const PROD_ID: usize = 0x56;
const SENS_AVG: usize = 0x38;
const SMPL_PRD: usize = 0x36;
const MSC_CTRL: usize = 0x34;
const GLOB_CMD: usize = 0x3E;
const DIAG_STAT: usize = 0x3C;

/// Physical inputs of one sample.
#[derive(Debug, Clone, Copy, Default)]
pub struct AdisInputs {
    /// Angular rate as the sensing element outputs it (errors included), rad/s.
    pub gyro_rad_s: [f64; 3],
    /// Magnetic field with sensor errors, T.
    pub mag_t: [f64; 3],
    /// Specific force, m/s².
    pub accel_m_s2: [f64; 3],
    /// Temperature, °C.
    pub temperature_c: f64,
}

/// The simulator's side of the device: a new sample, and whether it has been read;
/// the device faults active now.
#[derive(Debug, Clone, Copy, Default)]
pub struct AdisFeed {
    /// The sample the next burst returns.
    pub inputs: AdisInputs,
    /// Not yet read (sets ND).
    pub fresh: bool,
    /// Reset the device (a power glitch): the registers go back to their power-on
    /// values and DIAG_STAT reports the supply low. Cleared by the device.
    pub reset: bool,
    /// The device does not drive MISO (booting after a reset): every byte reads 0 and
    /// writes are lost.
    pub silent: bool,
    /// Probability of each MISO bit being flipped.
    pub spi_ber: f64,
    /// The sensing element's range, °/s, when below the configured one: rates beyond
    /// it are clipped and flagged over-range.
    pub saturate_deg_s: Option<f64>,
    /// The gyros have failed: their words read 0 and DIAG_STAT flags their self-test
    /// failures (bits 12:10) and the self-test error (bit 5) on every sample.
    pub gyro_failed: bool,
    /// The Bartlett filter's size B as configured now (SENS_AVG bits 2:0, 2^B taps per
    /// stage), kept up to date by the device for the simulator's internal-sampling
    /// gyro model.
    pub taps_log2: u8,
    /// The internal sample rate SMPL_PRD sets now, SPS: 1/(base·(Ns + 1)), base
    /// 0.61035 ms or 18.921 ms (bit 7).
    pub internal_sps: f64,
}

/// What the device model answers an operation it has no use for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Unexpected;

impl embedded_hal::spi::Error for Unexpected {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Other
    }
}

/// The device.
#[derive(Debug)]
pub struct AdisDevice {
    regs: [u16; 64],
    latched: usize,
    feed: Rc<RefCell<AdisFeed>>,
    /// Register writes received, for tests.
    pub writes: u32,
    /// Bits flipped on MISO so far.
    pub flipped: u64,
    protocol: ProtocolLog,
    rng: StdRng,
    /// The board's clock and the end of the last transaction, ns.
    clock: Option<(SimTime, Option<u64>)>,
}

/// Shortest gap between frames in normal mode, ns.
const STALL_NORMAL_NS: u64 = 9_000;
/// Shortest gap between frames in low-power mode, ns.
const STALL_LOW_POWER_NS: u64 = 75_000;

fn code(value: f64, lsb: f64, bits: u32) -> u16 {
    let max = f64::from((1u32 << (bits - 1)) - 1);
    let c = (value / lsb).round().clamp(-max - 1.0, max) as i32;
    (c as u16) & ((1u16 << bits) - 1)
}

impl AdisDevice {
    /// Power-on register values: PROD_ID 16405, SENS_AVG 0x0402 (±300 °/s, 4 taps),
    /// SMPL_PRD 0x0001, MSC_CTRL 0x0006.
    /// `protocol` records operations a correct driver never sends; `rng` draws the
    /// MISO bit errors.
    pub fn new(feed: Rc<RefCell<AdisFeed>>, protocol: ProtocolLog, rng: StdRng) -> Self {
        let mut d = AdisDevice {
            regs: [0; 64],
            latched: 0,
            feed,
            writes: 0,
            flipped: 0,
            protocol,
            rng,
            clock: None,
        };
        d.reset();
        d
    }

    /// Check the stall between frames against the board's clock `time`.
    pub fn set_clock(&mut self, time: SimTime) {
        self.clock = Some((time, None));
    }

    /// SMPL_PRD[7:0] > 0x08: low-power mode.
    #[must_use]
    pub fn low_power(&self) -> bool {
        (self.regs[SMPL_PRD / 2] & 0xFF) > 0x08
    }

    /// A frame now: refused when it comes too soon after the last one.
    fn stall_ok(&mut self) -> bool {
        let need = if self.low_power() {
            STALL_LOW_POWER_NS
        } else {
            STALL_NORMAL_NS
        };
        let Some((time, last)) = &mut self.clock else {
            return true;
        };
        let now = time.now_ns();
        let gap = last.map(|end| now.saturating_sub(end));
        *last = Some(now);
        match gap {
            Some(g) if g < need => {
                self.protocol.violation(
                    "ADIS16405",
                    format!("a frame {g} ns after the last; the mode's stall is {need} ns"),
                );
                false
            }
            _ => true,
        }
    }

    fn reset(&mut self) {
        self.regs = [0; 64];
        self.regs[PROD_ID / 2] = 16405;
        self.regs[SENS_AVG / 2] = 0x0402;
        self.regs[SMPL_PRD / 2] = 0x0001;
        self.regs[MSC_CTRL / 2] = 0x0006;
        for a in [0x2C, 0x2E, 0x30] {
            self.regs[a / 2] = 0x0800;
        }
        self.publish_filter();
    }

    /// Tell the simulator the filter size and sample rate now configured.
    fn publish_filter(&mut self) {
        let p = self.regs[SMPL_PRD / 2];
        let base = if p & 0x80 != 0 { 18.921e-3 } else { 0.61035e-3 };
        let mut f = self.feed.borrow_mut();
        f.taps_log2 = (self.regs[SENS_AVG / 2] & 7) as u8;
        f.internal_sps = 1.0 / (base * f64::from((p & 0x7F) + 1));
    }

    /// Gyro LSB in °/s from SENS_AVG bits 10:8.
    pub fn gyro_lsb_deg_s(&self) -> f64 {
        match (self.regs[SENS_AVG / 2] >> 8) & 7 {
            0b001 => 0.0125,
            0b010 => 0.025,
            _ => 0.05,
        }
    }

    /// Full-scale of the configured range, °/s.
    pub fn gyro_range_deg_s(&self) -> f64 {
        match (self.regs[SENS_AVG / 2] >> 8) & 7 {
            0b001 => 75.0,
            0b010 => 150.0,
            _ => 300.0,
        }
    }

    fn burst_words(&mut self) -> [u16; 12] {
        let (nd, i) = {
            let mut f = self.feed.borrow_mut();
            let nd = if f.fresh { 0x8000 } else { 0 };
            f.fresh = false;
            (nd, f.inputs)
        };
        let lsb = self.gyro_lsb_deg_s();
        let (sat, failed) = {
            let f = self.feed.borrow();
            (f.saturate_deg_s, f.gyro_failed)
        };
        let i = if failed {
            self.regs[DIAG_STAT / 2] |= (0b111 << 10) | (1 << 5);
            AdisInputs {
                gyro_rad_s: [0.0; 3],
                ..i
            }
        } else {
            i
        };
        let range = self.gyro_range_deg_s().min(sat.unwrap_or(f64::INFINITY));
        if i.gyro_rad_s.iter().any(|g| g.to_degrees().abs() > range) {
            self.regs[DIAG_STAT / 2] |= 1 << 4;
        }
        let mut w = [0u16; 12];
        w[0] = code(5.0, 2.418e-3, 15) & 0x3FFF; // 5.0 V supply, 14-bit unsigned
        for k in 0..3 {
            let dps = i.gyro_rad_s[k].to_degrees().clamp(-range, range);
            w[1 + k] = code(dps, lsb, 14);
            w[4 + k] = code(i.accel_m_s2[k] / 9.806_65, 3.333e-3, 14);
            // 0.5 mgauss = 5e-8 T per LSB; ±3.5 gauss range.
            w[7 + k] = code(i.mag_t[k].clamp(-3.5e-4, 3.5e-4), 5e-8, 14);
        }
        w[10] = code(i.temperature_c - 25.0, 0.14, 12);
        w[11] = 0;
        let ea = if self.regs[DIAG_STAT / 2] != 0 {
            0x4000
        } else {
            0
        };
        w.map(|x| x | nd | ea)
    }

    fn write_byte(&mut self, addr: usize, byte: u8) {
        self.writes += 1;
        let reg = addr / 2;
        // Writable: offsets, calibration and control 0x1A–0x3B, GLOB_CMD, the alarm
        // registers and AUX_DAC 0x40–0x4B; the outputs, DIAG_STAT and PROD_ID are not.
        if !((0x1A..0x3C).contains(&addr) || (0x3E..0x4C).contains(&addr)) {
            self.protocol.violation(
                "ADIS16405",
                format!("write to read-only register 0x{addr:02X}"),
            );
            return;
        }
        let v = &mut self.regs[reg];
        *v = if addr.is_multiple_of(2) {
            (*v & 0xFF00) | u16::from(byte)
        } else {
            (*v & 0x00FF) | (u16::from(byte) << 8)
        };
        if addr == GLOB_CMD && byte & 0x80 != 0 {
            self.reset();
        }
        if reg == SENS_AVG / 2 || reg == SMPL_PRD / 2 {
            self.publish_filter();
        }
        // The internal self-test finishes at once and passes.
        if reg == MSC_CTRL / 2 {
            self.regs[reg] &= !(1 << 10);
        }
    }

    fn read_latched(&mut self) -> u16 {
        if self.latched == DIAG_STAT {
            let v = self.regs[DIAG_STAT / 2];
            self.regs[DIAG_STAT / 2] = 0;
            return v;
        }
        self.regs.get(self.latched / 2).copied().unwrap_or(0)
    }
}

impl ErrorType for AdisDevice {
    type Error = Unexpected;
}

impl AdisDevice {
    /// Fill `r` with the burst words from byte `pos` on, or with the latched register;
    /// MISO bit errors on top.
    fn answer(&mut self, r: &mut [u8], burst: Option<[u16; 12]>, pos: &mut usize) {
        if let Some(words) = burst {
            for b in r.iter_mut() {
                let wd = words.get(*pos / 2).copied().unwrap_or(0);
                *b = if pos.is_multiple_of(2) {
                    (wd >> 8) as u8
                } else {
                    wd as u8
                };
                *pos += 1;
            }
        } else {
            let v = self.read_latched().to_be_bytes();
            for (b, x) in r.iter_mut().zip(v) {
                *b = x;
            }
        }
        let ber = self.feed.borrow().spi_ber;
        if ber > 0.0 {
            for b in r.iter_mut() {
                for bit in 0..8 {
                    if rand::Rng::gen_bool(&mut self.rng, ber) {
                        *b ^= 1 << bit;
                        self.flipped += 1;
                    }
                }
            }
        }
    }

    /// A two-byte command frame: a register write or the address of the next read.
    fn command(&mut self, w: &[u8]) {
        if w[0] & 0x80 != 0 {
            self.write_byte(usize::from(w[0] & 0x7F), w[1]);
        } else {
            self.latched = usize::from(w[0] & 0x7F);
        }
    }

    fn unexpected(&self, what: String) -> Unexpected {
        self.protocol.violation("ADIS16405", what);
        Unexpected
    }
}

impl SpiDevice for AdisDevice {
    /// The frames the datasheet defines, 16 bits each: a register read (address with
    /// bit 7 clear) or write (bit 7 set, one byte), the burst command 0x3E00 followed
    /// by the twelve words with zeros going out; delays between frames. Anything else
    /// — a frame of another length, a burst read past its words or with data going
    /// out, an in-place transfer — is recorded as a violation and refused.
    fn transaction(&mut self, ops: &mut [Operation<'_, u8>]) -> Result<(), Unexpected> {
        if !self.stall_ok() {
            return Err(Unexpected);
        }
        {
            let mut f = self.feed.borrow_mut();
            if std::mem::take(&mut f.reset) {
                drop(f);
                self.reset();
                // A brown-out: the supply-low flag is what DIAG_STAT shows after it.
                self.regs[DIAG_STAT / 2] = 1;
                self.latched = 0;
            }
        }
        let silent = self.feed.borrow().silent;
        let mut burst: Option<[u16; 12]> = None;
        let mut pos = 0usize;
        for op in ops.iter_mut() {
            match op {
                Operation::Write(w) if w.len() != 2 => {
                    return Err(self.unexpected(format!("{}-byte write frame", w.len())));
                }
                Operation::Write(_) if burst.is_some() => {
                    return Err(self.unexpected("a write inside a burst read".into()));
                }
                Operation::Write(w) if w[0] == 0x3E && w[1] == 0x00 => {
                    burst = Some(if silent { [0; 12] } else { self.burst_words() });
                }
                Operation::Write(_) if silent => {}
                Operation::Write(w) => self.command(w),
                // Full duplex: what goes out while the answer comes back is the next
                // command (a driver sends 0x0000, a read of register 0, while it reads).
                Operation::Transfer(r, w) => {
                    if r.len() != w.len() {
                        return Err(self.unexpected(format!(
                            "transfer of {} bytes in, {} out",
                            r.len(),
                            w.len()
                        )));
                    }
                    if burst.is_some() {
                        if pos + r.len() > 24 || w.iter().any(|&b| b != 0) {
                            return Err(self.unexpected(format!(
                                "burst read of bytes {pos}..{} (24 exist) or with data out",
                                pos + r.len()
                            )));
                        }
                    } else if r.len() != 2 {
                        return Err(self.unexpected(format!("{}-byte read frame", r.len())));
                    }
                    if silent {
                        r.fill(0);
                        continue;
                    }
                    self.answer(r, burst, &mut pos);
                    if burst.is_none() {
                        self.command(w);
                    }
                }
                Operation::Read(r) => {
                    if (burst.is_some() && pos + r.len() > 24) || (burst.is_none() && r.len() != 2)
                    {
                        return Err(self.unexpected(format!("{}-byte read", r.len())));
                    }
                    if silent {
                        r.fill(0);
                        continue;
                    }
                    self.answer(r, burst, &mut pos);
                    // The read frame itself clocks in zeros: FLASH_CNT is latched next.
                    if burst.is_none() {
                        self.latched = 0;
                    }
                }
                Operation::TransferInPlace(_) => {
                    return Err(self.unexpected("in-place transfer".into()));
                }
                Operation::DelayNs(_) => {}
            }
        }
        Ok(())
    }
}
