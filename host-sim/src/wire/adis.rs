//! A simulated ADIS16405 on SPI: a register file, the two-frame read protocol, byte
//! writes, and burst reads of twelve output words (datasheet Rev. B facts).

use std::cell::RefCell;
use std::convert::Infallible;
use std::rc::Rc;

use embedded_hal::spi::{ErrorType, Operation, SpiDevice};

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

/// The simulator's side of the device: a new sample, and whether it has been read.
#[derive(Debug, Clone, Copy, Default)]
pub struct AdisFeed {
    /// The sample the next burst returns.
    pub inputs: AdisInputs,
    /// Not yet read (sets ND).
    pub fresh: bool,
}

/// The device.
#[derive(Debug)]
pub struct AdisDevice {
    regs: [u16; 64],
    latched: usize,
    feed: Rc<RefCell<AdisFeed>>,
    /// Register writes received, for tests.
    pub writes: u32,
}

fn code(value: f64, lsb: f64, bits: u32) -> u16 {
    let max = f64::from((1u32 << (bits - 1)) - 1);
    let c = (value / lsb).round().clamp(-max - 1.0, max) as i32;
    (c as u16) & ((1u16 << bits) - 1)
}

impl AdisDevice {
    /// Power-on register values: PROD_ID 16405, SENS_AVG 0x0402 (±300 °/s, 4 taps),
    /// SMPL_PRD 0x0001, MSC_CTRL 0x0006.
    pub fn new(feed: Rc<RefCell<AdisFeed>>) -> Self {
        let mut d = AdisDevice {
            regs: [0; 64],
            latched: 0,
            feed,
            writes: 0,
        };
        d.reset();
        d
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
        let range = self.gyro_range_deg_s();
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
        if reg >= self.regs.len() {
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
    type Error = Infallible;
}

impl AdisDevice {
    /// Fill `r` with the burst words from byte `pos` on, or with the latched register.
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
    }
}

impl SpiDevice for AdisDevice {
    fn transaction(&mut self, ops: &mut [Operation<'_, u8>]) -> Result<(), Infallible> {
        let mut burst: Option<[u16; 12]> = None;
        let mut pos = 0usize;
        for op in ops.iter_mut() {
            match op {
                Operation::Write(w) if w.len() >= 2 && w[0] == 0x3E && w[1] == 0x00 => {
                    burst = Some(self.burst_words());
                }
                Operation::Write(w) if w.len() >= 2 => {
                    if w[0] & 0x80 != 0 {
                        self.write_byte(usize::from(w[0] & 0x7F), w[1]);
                    } else {
                        self.latched = usize::from(w[0] & 0x7F);
                    }
                }
                // Full duplex: what goes out while the answer comes back is the next
                // command (a driver sends 0x0000, a read of register 0, while it reads).
                Operation::Transfer(r, w) => {
                    self.answer(r, burst, &mut pos);
                    if burst.is_none() && w.len() >= 2 {
                        if w[0] & 0x80 != 0 {
                            self.write_byte(usize::from(w[0] & 0x7F), w[1]);
                        } else {
                            self.latched = usize::from(w[0] & 0x7F);
                        }
                    }
                }
                Operation::Read(r) => {
                    self.answer(r, burst, &mut pos);
                    // The read frame itself clocks in zeros: FLASH_CNT is latched next.
                    if burst.is_none() {
                        self.latched = 0;
                    }
                }
                _ => {}
            }
        }
        Ok(())
    }
}
