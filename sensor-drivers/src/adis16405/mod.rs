//! Analog Devices ADIS16405 iSensor IMU (tri-axis gyro, accelerometer, magnetometer)
//! over SPI. Datasheet: ADIS16400/ADIS16405 Rev. B.
//!
//! - Bus: an [`embedded_hal::spi::SpiDevice`] in mode 3, MSB first, ≤ 2 MHz (≤ 1 MHz
//!   for burst reads); the driver never touches chip select itself. Each 16-bit frame
//!   is its own transaction, with the datasheet's stall time between frames.
//! - Start-up: [`Adis16405::new`] gives an unverified device; [`Adis16405::verify`]
//!   checks the product ID (16405 = 0x4015) and reads the gyro range, handing the
//!   device back with the error if either is wrong.
//! - Measurements: [`Adis16405::read_sample`] does one burst read of all twelve output
//!   words and returns SI units ([`Sample`]); an EA flag triggers a DIAG_STAT read.
//! - Configuration: [`set_sample_period`](Adis16405::set_sample_period),
//!   [`set_filter_and_range`](Adis16405::set_filter_and_range),
//!   [`configure_data_ready`](Adis16405::configure_data_ready),
//!   [`software_reset`](Adis16405::software_reset), [`self_test`](Adis16405::self_test),
//!   and an optional host-side [`Calibration`] of gyro and magnetometer.

pub mod register;
mod types;

use core::marker::PhantomData;

use embedded_hal::delay::DelayNs;
use embedded_hal::spi::{Operation, SpiDevice};

use crate::Error;
pub use types::{
    BurstWords, Calibration, DataReadyPin, DiagStat, EA, GAUSS, GyroRange, ND, STANDARD_GRAVITY,
    Sample, TimeBase, decode_burst, sign_extend, unsigned,
};

/// Type-state: product ID not yet checked.
#[derive(Debug)]
pub struct Unverified;
/// Type-state: product ID checked, range known.
#[derive(Debug)]
pub struct Ready;

/// Timing the driver uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Timing {
    /// Stall between 16-bit frames in normal mode (SMPL_PRD[7:0] ≤ 0x08), µs. The
    /// datasheet's minimum is ~9 µs; the exact figure is *uncertain*, so the default is
    /// the Linux driver's 50 µs.
    pub stall_us: u32,
    /// Stall between frames in low-power mode (SMPL_PRD[7:0] > 0x08), µs: the
    /// datasheet's 75 µs.
    pub low_power_stall_us: u32,
    /// Wait after a software reset, ms (the Linux driver's 170 ms).
    pub reset_ms: u32,
    /// Wait for the internal self-test, ms (~12 ms; 20 ms default margin).
    pub self_test_ms: u32,
}

impl Default for Timing {
    fn default() -> Self {
        Timing {
            stall_us: 50,
            low_power_stall_us: 75,
            reset_ms: 170,
            self_test_ms: 20,
        }
    }
}

/// The ADIS16405 on an SPI device.
#[derive(Debug)]
pub struct Adis16405<SPI, D, MODE = Ready> {
    spi: SPI,
    delay: D,
    timing: Timing,
    range: GyroRange,
    gyro_cal: Calibration,
    mag_cal: Calibration,
    /// SMPL_PRD[7:0] > 0x08 was set: low-power mode (longer stall, slower SCLK).
    low_power: bool,
    _mode: PhantomData<MODE>,
}

impl<SPI: SpiDevice, D: DelayNs> Adis16405<SPI, D, Unverified> {
    /// A device on `spi`, not yet talked to.
    pub fn new(spi: SPI, delay: D, timing: Timing) -> Self {
        Adis16405 {
            spi,
            delay,
            timing,
            range: GyroRange::Dps300,
            gyro_cal: Calibration::default(),
            mag_cal: Calibration::default(),
            low_power: false,
            _mode: PhantomData,
        }
    }

    /// Find the sample mode the device is in, check PROD_ID and read the gyro range
    /// from SENS_AVG. The registers survive an MCU reset (only RST or power clears
    /// them), so a device found after a warm reset may still be in low-power mode
    /// (SMPL_PRD[7:0] > 0x08: the longer stall). SMPL_PRD is therefore read first,
    /// with the longest stall either mode needs ([`Timing::low_power_stall_us`]), and
    /// every access after it uses the stall of the mode found.
    #[allow(clippy::type_complexity, clippy::result_large_err)]
    pub fn verify(mut self) -> Result<Adis16405<SPI, D, Ready>, (Self, Error<SPI::Error>)> {
        let longest = self.timing.low_power_stall_us.max(self.timing.stall_us);
        let period = match read_reg(&mut self.spi, &mut self.delay, longest, register::SMPL_PRD) {
            Ok(v) => v,
            Err(e) => return Err((self, e)),
        };
        let low_power = (period & 0xFF) > 0x08;
        let stall = if low_power {
            self.timing.low_power_stall_us
        } else {
            self.timing.stall_us
        };
        let id = match read_reg(&mut self.spi, &mut self.delay, stall, register::PROD_ID) {
            Ok(id) => id,
            Err(e) => return Err((self, e)),
        };
        if id != register::PRODUCT_ID_16405 {
            return Err((self, Error::WrongProductId { id }));
        }
        let avg = match read_reg(&mut self.spi, &mut self.delay, stall, register::SENS_AVG) {
            Ok(v) => v,
            Err(e) => return Err((self, e)),
        };
        let Some(range) = GyroRange::from_bits(avg) else {
            return Err((self, Error::InvalidConfig));
        };
        Ok(Adis16405 {
            spi: self.spi,
            delay: self.delay,
            timing: self.timing,
            range,
            gyro_cal: self.gyro_cal,
            mag_cal: self.mag_cal,
            low_power,
            _mode: PhantomData,
        })
    }
}

impl<SPI: SpiDevice, D: DelayNs, MODE> Adis16405<SPI, D, MODE> {
    /// Give back the bus and delay.
    pub fn release(self) -> (SPI, D) {
        (self.spi, self.delay)
    }
}

impl<SPI: SpiDevice, D: DelayNs> Adis16405<SPI, D, Ready> {
    /// The gyro range in force (it sets the scale factor).
    #[must_use]
    pub fn gyro_range(&self) -> GyroRange {
        self.range
    }

    /// Read one register: frame `[addr & 0x7F, 0x00]`, stall, then the value comes back
    /// big-endian in the next frame.
    pub fn read_register(&mut self, addr: u8) -> Result<u16, Error<SPI::Error>> {
        let stall = self.stall_us();
        read_reg(&mut self.spi, &mut self.delay, stall, addr)
    }

    /// Write a 16-bit register one byte per frame: `[0x80 | addr, low]`, then
    /// `[0x80 | (addr + 1), high]`, each followed by the stall.
    pub fn write_register(&mut self, addr: u8, value: u16) -> Result<(), Error<SPI::Error>> {
        let [hi, lo] = value.to_be_bytes();
        for (a, byte) in [(addr, lo), (addr.wrapping_add(1), hi)] {
            self.spi
                .write(&[0x80 | (a & 0x7F), byte])
                .map_err(Error::Io)?;
            self.delay.delay_us(self.stall_us());
        }
        Ok(())
    }

    /// The stall between frames in the sample mode set: [`Timing::stall_us`] in normal
    /// mode, [`Timing::low_power_stall_us`] once SMPL_PRD[7:0] > 0x08 was written.
    #[must_use]
    pub fn stall_us(&self) -> u32 {
        if self.low_power {
            self.timing.low_power_stall_us
        } else {
            self.timing.stall_us
        }
    }

    /// The fastest SCLK this driver's reads allow in the sample mode set, Hz: 1 MHz
    /// (the burst-read limit, under the 2 MHz of normal mode), 300 kHz in low-power
    /// mode (ADIS16400/16405 datasheet).
    #[must_use]
    pub fn max_sclk_hz(&self) -> u32 {
        if self.low_power { 300_000 } else { 1_000_000 }
    }

    /// Burst read: command 0x3E00, then twelve words with chip select held; then the
    /// stall.
    pub fn burst(&mut self) -> Result<BurstWords, Error<SPI::Error>> {
        let mut rx = [0u8; 2 * register::BURST_WORDS];
        // Zeros on MOSI while the words come back, not whatever the bus leaves there.
        let zeros = [0u8; 2 * register::BURST_WORDS];
        self.spi
            .transaction(&mut [
                Operation::Write(&[register::BURST_CMD, 0x00]),
                Operation::Transfer(&mut rx, &zeros),
            ])
            .map_err(Error::Io)?;
        // The stall applies after a burst as after any frame (a DIAG_STAT read may
        // follow at once).
        self.delay.delay_us(self.stall_us());
        let mut words = [0u16; register::BURST_WORDS];
        for (w, b) in words.iter_mut().zip(rx.chunks_exact(2)) {
            *w = u16::from_be_bytes([b[0], b[1]]);
        }
        Ok(words)
    }

    /// One burst read in SI units, calibrated; reads DIAG_STAT if any EA bit is set.
    pub fn read_sample(&mut self) -> Result<Sample, Error<SPI::Error>> {
        let words = self.burst()?;
        let mut s = decode_burst(&words, self.range);
        s.gyro_rad_s = self.gyro_cal.apply(s.gyro_rad_s);
        s.mag_t = self.mag_cal.apply(s.mag_t);
        if words.iter().any(|w| w & EA != 0) {
            s.diag = Some(self.read_diag()?);
        }
        Ok(s)
    }

    /// DIAG_STAT.
    pub fn read_diag(&mut self) -> Result<DiagStat, Error<SPI::Error>> {
        Ok(DiagStat(self.read_register(register::DIAG_STAT)?))
    }

    /// Internal sample rate: `1 / (base · (Ns + 1))` with base 0.61035 ms or 18.921 ms.
    /// `ns` is SMPL_PRD bits 6:0 (0–127). The datasheet limits SCLK to 2 MHz only for
    /// `SMPL_PRD[7:0] ≤ 0x08`.
    pub fn set_sample_period(&mut self, base: TimeBase, ns: u8) -> Result<(), Error<SPI::Error>> {
        if ns > 0x7F {
            return Err(Error::InvalidConfig);
        }
        let b = match base {
            TimeBase::Short => 0,
            TimeBase::Long => 0x80,
        };
        // The low byte takes effect as it is written, before the high byte's frame: a
        // change of mode is written with the longer stall of the two.
        let low_power = (b | ns) > 0x08;
        self.low_power |= low_power;
        self.write_register(register::SMPL_PRD, u16::from(b | ns))?;
        self.low_power = low_power;
        Ok(())
    }

    /// Sample rate a SMPL_PRD setting gives, Hz.
    #[must_use]
    pub fn sample_rate_hz(base: TimeBase, ns: u8) -> f32 {
        let t = match base {
            TimeBase::Short => 0.610_35e-3,
            TimeBase::Long => 18.921e-3,
        };
        1.0 / (t * (f32::from(ns & 0x7F) + 1.0))
    }

    /// SENS_AVG: 2^`taps_log2` filter taps (0–7) and the gyro range. Refuses a tap
    /// count below the range's minimum ([`GyroRange::min_taps_log2`]). The scale
    /// factor used by [`Self::read_sample`] follows the new range.
    pub fn set_filter_and_range(
        &mut self,
        taps_log2: u8,
        range: GyroRange,
    ) -> Result<(), Error<SPI::Error>> {
        if taps_log2 > 7 || taps_log2 < range.min_taps_log2() {
            return Err(Error::InvalidConfig);
        }
        self.write_register(register::SENS_AVG, range.bits() | u16::from(taps_log2))?;
        self.range = range;
        Ok(())
    }

    /// MSC_CTRL data-ready bits (read-modify-write, other bits kept).
    pub fn configure_data_ready(
        &mut self,
        enable: bool,
        active_high: bool,
        pin: DataReadyPin,
    ) -> Result<(), Error<SPI::Error>> {
        use register::msc;
        let mut v = self.read_register(register::MSC_CTRL)?;
        v &= !(msc::DATA_READY_ENABLE | msc::DATA_READY_ACTIVE_HIGH | msc::DATA_READY_DIO2);
        if enable {
            v |= msc::DATA_READY_ENABLE;
        }
        if active_high {
            v |= msc::DATA_READY_ACTIVE_HIGH;
        }
        if pin == DataReadyPin::Dio2 {
            v |= msc::DATA_READY_DIO2;
        }
        self.write_register(register::MSC_CTRL, v)
    }

    /// Software reset (GLOB_CMD bit 7), wait, and read the gyro range back.
    pub fn software_reset(&mut self) -> Result<(), Error<SPI::Error>> {
        self.write_register(register::GLOB_CMD, register::glob::SOFTWARE_RESET)?;
        self.delay.delay_ms(self.timing.reset_ms);
        let avg = self.read_register(register::SENS_AVG)?;
        self.range = GyroRange::from_bits(avg).ok_or(Error::InvalidConfig)?;
        Ok(())
    }

    /// Internal self-test (MSC_CTRL bit 10), wait, then DIAG_STAT: any of bits 5 or
    /// 15:10 is [`Error::SelfTestFailed`]; otherwise the DIAG_STAT read is returned.
    pub fn self_test(&mut self) -> Result<DiagStat, Error<SPI::Error>> {
        let v = self.read_register(register::MSC_CTRL)?;
        self.write_register(register::MSC_CTRL, v | register::msc::INTERNAL_SELF_TEST)?;
        self.delay.delay_ms(self.timing.self_test_ms);
        let diag = self.read_diag()?;
        if diag.0 & DiagStat::SELF_TEST_RESULT != 0 {
            return Err(Error::SelfTestFailed { diag: diag.0 });
        }
        Ok(diag)
    }

    /// Host-side corrections applied to every sample (identity by default).
    pub fn set_calibration(&mut self, gyro: Calibration, mag: Calibration) {
        self.gyro_cal = gyro;
        self.mag_cal = mag;
    }
}

fn read_reg<SPI: SpiDevice, D: DelayNs>(
    spi: &mut SPI,
    delay: &mut D,
    stall_us: u32,
    addr: u8,
) -> Result<u16, Error<SPI::Error>> {
    spi.write(&[addr & 0x7F, 0x00]).map_err(Error::Io)?;
    delay.delay_us(stall_us);
    // The value comes back while 0x0000 goes out (a read of register 0x00, harmless),
    // never undefined bytes.
    let mut rx = [0u8; 2];
    spi.transfer(&mut rx, &[0x00, 0x00]).map_err(Error::Io)?;
    delay.delay_us(stall_us);
    Ok(u16::from_be_bytes(rx))
}
