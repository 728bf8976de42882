//! What the application needs of the hardware: one trait per sensor, implemented here
//! for the `sensor-drivers` drivers over any embedded-hal 1.0 SPI device or
//! embedded-io UART, and by test doubles.
//!
//! The application never sees a bus error type: every driver error is mapped once,
//! here, to a [`Fault`] that telemetry can count.

use embedded_hal::delay::DelayNs;
use embedded_hal::spi::SpiDevice;
use embedded_io::{Read, ReadReady, Write};
use sensor_drivers::Error;
use sensor_drivers::adis16405::{
    Adis16405, Calibration, DataReadyPin, GyroRange, Ready, TimeBase, Timing, Unverified,
};
use sensor_drivers::clock::Clock;
use sensor_drivers::ss411::{Ss411, SunReading};
use sensor_drivers::star_tracker::{StarResult, StarTracker};

/// Why a sensor could not be read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Fault {
    /// The bus reported an error.
    Bus,
    /// No complete reply within the budget.
    Timeout,
    /// A reply was malformed (CRC, framing, length) or from another device.
    Frame,
    /// The device refused the request (NACK).
    Refused,
    /// The IMU's product ID is wrong (the value read).
    WrongProductId(u16),
    /// The IMU's self-test failed (DIAG_STAT).
    SelfTest(u16),
    /// A configuration value was refused.
    Config,
    /// The IMU has not passed its start-up checks.
    NotStarted,
    /// The star tracker has no new result since the last read.
    Stale,
}

impl Fault {
    /// A driver error as a fault.
    #[must_use]
    pub fn from_driver<E>(e: &Error<E>) -> Fault {
        match e {
            Error::Io(_) => Fault::Bus,
            Error::Timeout | Error::MeasurementTimeout => Fault::Timeout,
            Error::Nack { .. } => Fault::Refused,
            Error::WrongProductId { id } => Fault::WrongProductId(*id),
            Error::SelfTestFailed { diag } => Fault::SelfTest(*diag),
            Error::InvalidConfig | Error::RequestTooLong => Fault::Config,
            Error::StaleResult { .. } => Fault::Stale,
            _ => Fault::Frame,
        }
    }
}

/// One IMU sample: the gyro and the magnetometer of the burst read.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ImuReading {
    /// Angular rate, body axes, rad/s (bias included).
    pub gyro_rad_s: [f32; 3],
    /// Magnetic field, body axes, T (after the on-board calibration).
    pub mag_t: [f32; 3],
}

/// The IMU (gyro and magnetometer).
pub trait Imu {
    /// Start-up checks (product ID, self-test) and configuration; `Ok` once the IMU
    /// can be read. Called again until it succeeds.
    fn start(&mut self) -> Result<(), Fault>;
    /// Read the sample that raised data-ready.
    fn read(&mut self) -> Result<ImuReading, Fault>;
    /// Use this magnetometer calibration from the next sample on:
    /// `corrected = matrix · (raw − bias_t)`.
    fn set_mag_calibration(&mut self, matrix: [[f32; 3]; 3], bias_t: [f32; 3]);
}

/// A sun sensor.
pub trait SunSensor {
    /// One measurement (a whole exchange).
    fn measure(&mut self) -> Result<SunReading, Fault>;
}

/// A star tracker.
pub trait StarCamera {
    /// The latest solution (its own time tag, tracker clock).
    fn read(&mut self) -> Result<StarResult, Fault>;
}

/// A sensor slot with nothing fitted: every call is a [`Fault::NotStarted`]. For
/// builds without one of the sensors.
#[derive(Clone, Copy, Debug, Default)]
pub struct Absent;

impl SunSensor for Absent {
    fn measure(&mut self) -> Result<SunReading, Fault> {
        Err(Fault::NotStarted)
    }
}

impl StarCamera for Absent {
    fn read(&mut self) -> Result<StarResult, Fault> {
        Err(Fault::NotStarted)
    }
}

impl<U, D, C> SunSensor for Ss411<U, D, C>
where
    U: Read + Write + ReadReady,
    D: DelayNs,
    C: Clock,
{
    fn measure(&mut self) -> Result<SunReading, Fault> {
        Ss411::measure(self).map_err(|e| Fault::from_driver(&e))
    }
}

impl<U, D, C> StarCamera for StarTracker<U, D, C>
where
    U: Read + Write + ReadReady,
    D: DelayNs,
    C: Clock,
{
    fn read(&mut self) -> Result<StarResult, Fault> {
        self.read_result().map_err(|e| Fault::from_driver(&e))
    }
}

/// How the ADIS16405 is set up once its checks pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdisSetup {
    /// Bartlett-window taps exponent (SENS_AVG bits 10:8, 2ᴺ taps).
    pub filter_taps_log2: u8,
    /// Gyro range.
    pub range: GyroRange,
    /// Gyro correction applied by the host.
    pub gyro_cal: Calibration,
    /// Magnetometer correction applied by the host (hard and soft iron).
    pub mag_cal: Calibration,
    /// Run the internal self-test at start-up.
    pub self_test: bool,
    /// Internal sample period (SMPL_PRD: time base and Ns), if not the power-on one.
    pub sample_period: Option<(TimeBase, u8)>,
    /// Data-ready output: pin and polarity (`true` active high), if used.
    pub data_ready: Option<(DataReadyPin, bool)>,
}

enum AdisState<SPI, D> {
    Unverified(Adis16405<SPI, D, Unverified>),
    Ready(Adis16405<SPI, D, Ready>),
    /// Only between the two states of a start-up attempt.
    Moving,
}

/// The ADIS16405 as the application's [`Imu`]: checks the product ID, runs the
/// self-test and configures it on [`Imu::start`].
pub struct AdisImu<SPI, D> {
    state: AdisState<SPI, D>,
    setup: AdisSetup,
}

impl<SPI, D> core::fmt::Debug for AdisImu<SPI, D> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let s = match self.state {
            AdisState::Unverified(_) => "unverified",
            AdisState::Ready(_) => "ready",
            AdisState::Moving => "moving",
        };
        f.debug_struct("AdisImu").field("state", &s).finish()
    }
}

impl<SPI: SpiDevice, D: DelayNs> AdisImu<SPI, D> {
    /// The IMU on `spi`, not yet checked.
    pub fn new(spi: SPI, delay: D, timing: Timing, setup: AdisSetup) -> Self {
        AdisImu {
            state: AdisState::Unverified(Adis16405::new(spi, delay, timing)),
            setup,
        }
    }

    fn configure(imu: &mut Adis16405<SPI, D, Ready>, s: &AdisSetup) -> Result<(), Fault> {
        let f = |e: Error<SPI::Error>| Fault::from_driver(&e);
        if s.self_test {
            imu.self_test().map_err(f)?;
        }
        imu.set_filter_and_range(s.filter_taps_log2, s.range)
            .map_err(f)?;
        if let Some((base, ns)) = s.sample_period {
            imu.set_sample_period(base, ns).map_err(f)?;
        }
        if let Some((pin, active_high)) = s.data_ready {
            imu.configure_data_ready(true, active_high, pin)
                .map_err(f)?;
        }
        imu.set_calibration(s.gyro_cal, s.mag_cal);
        Ok(())
    }
}

impl<SPI: SpiDevice, D: DelayNs> Imu for AdisImu<SPI, D> {
    fn start(&mut self) -> Result<(), Fault> {
        let (result, next) = match core::mem::replace(&mut self.state, AdisState::Moving) {
            AdisState::Unverified(u) => match u.verify() {
                Ok(mut r) => (Self::configure(&mut r, &self.setup), AdisState::Ready(r)),
                Err((u, e)) => (Err(Fault::from_driver(&e)), AdisState::Unverified(u)),
            },
            AdisState::Ready(mut r) => (Self::configure(&mut r, &self.setup), AdisState::Ready(r)),
            AdisState::Moving => (Err(Fault::NotStarted), AdisState::Moving),
        };
        self.state = next;
        result
    }

    fn set_mag_calibration(&mut self, matrix: [[f32; 3]; 3], bias_t: [f32; 3]) {
        self.setup.mag_cal = Calibration {
            matrix,
            bias: bias_t,
        };
        if let AdisState::Ready(r) = &mut self.state {
            r.set_calibration(self.setup.gyro_cal, self.setup.mag_cal);
        }
    }

    fn read(&mut self) -> Result<ImuReading, Fault> {
        match &mut self.state {
            AdisState::Ready(r) => r
                .read_sample()
                .map(|s| ImuReading {
                    gyro_rad_s: s.gyro_rad_s,
                    mag_t: s.mag_t,
                })
                .map_err(|e| Fault::from_driver(&e)),
            _ => Err(Fault::NotStarted),
        }
    }
}
