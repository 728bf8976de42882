//! The flight IMU port (`AdisImu`: start-up checks, configuration, the read-back of
//! PROD_ID and SENS_AVG, every sample's vetting) on an SPI bus whose every byte read
//! comes from the fuzzer, with some transactions failing. Nothing may panic, and a
//! sample the port passes on is finite, within the configured range, from words with
//! new data, no alarm and a supply inside its limits.
#![no_main]

use embedded_hal::delay::DelayNs;
use embedded_hal::spi::{ErrorKind, ErrorType, Operation, SpiDevice};
use flight::ports::{AdisImu, AdisSetup, Imu};
use libfuzzer_sys::fuzz_target;
use sensor_drivers::adis16405::{Calibration, GyroRange, Timing};

struct NoDelay;

impl DelayNs for NoDelay {
    fn delay_ns(&mut self, _ns: u32) {}
}

/// A bus error, when the script says so.
#[derive(Debug)]
struct Glitch;

impl embedded_hal::spi::Error for Glitch {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Other
    }
}

/// MISO from the script: the first byte of each transaction decides whether it fails
/// (value 0xFF), the rest fill what is read; an exhausted script reads zeros.
struct FuzzSpi<'a>(&'a [u8]);

impl FuzzSpi<'_> {
    fn next(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, rest)) => {
                self.0 = rest;
                b
            }
            None => 0,
        }
    }
}

impl ErrorType for FuzzSpi<'_> {
    type Error = Glitch;
}

impl SpiDevice for FuzzSpi<'_> {
    fn transaction(&mut self, ops: &mut [Operation<'_, u8>]) -> Result<(), Glitch> {
        if self.next() == 0xFF {
            return Err(Glitch);
        }
        for op in ops {
            match op {
                Operation::Read(r) | Operation::Transfer(r, _) | Operation::TransferInPlace(r) => {
                    for b in r.iter_mut() {
                        *b = self.next();
                    }
                }
                Operation::Write(_) | Operation::DelayNs(_) => {}
            }
        }
        Ok(())
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&sel, script)) = data.split_first() else {
        return;
    };
    let range = [GyroRange::Dps75, GyroRange::Dps150, GyroRange::Dps300][usize::from(sel % 3)];
    let setup = AdisSetup {
        filter_taps_log2: 4,
        range,
        gyro_cal: Calibration::default(),
        mag_cal: Calibration::default(),
        self_test: sel & 0x10 != 0,
        sample_period: None,
        data_ready: None,
    };
    let mut imu = AdisImu::new(FuzzSpi(script), NoDelay, Timing::default(), setup);
    let full_scale = range.rad_per_s_per_lsb() * 8192.0;
    for _ in 0..8 {
        if imu.start().is_err() {
            continue;
        }
        for _ in 0..40 {
            if let Ok(r) = imu.read() {
                if let Ok(g) = r.gyro {
                    assert!(g.iter().all(|g| g.is_finite() && g.abs() <= full_scale));
                }
                assert!(r.mag_t.iter().all(|m| m.is_finite()));
            }
        }
    }
});
