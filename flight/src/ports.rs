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
    Adis16405, Calibration, DataReadyPin, DiagStat, GyroRange, Ready, Sample, TimeBase, Timing,
    Unverified, register,
};
use sensor_drivers::clock::Clock;
use sensor_drivers::ss411::{Ss411, SunReading};
use sensor_drivers::star_tracker::{StarResult, StarTracker};
// The shared-bus handle, and so the NSP assembly, is not built for msp430: its receive
// ring needs atomics that target lacks (sensor-drivers gates its `uart`).
#[cfg(not(target_arch = "msp430"))]
use sensor_drivers::{ss411::Ss411Config, star_tracker::StarTrackerConfig, uart::SharedUart};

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
    /// The star tracker has no new result since the last read; the IMU's burst words
    /// have no new-data bit (a missed data-ready, or a device in reset).
    Stale,
    /// The IMU flagged an error or alarm in its output words; DIAG_STAT as read
    /// (over-range, supply out of range, SPI failure…).
    Alarm(u16),
    /// An IMU sample no physical state explains: supply word outside
    /// [`SUPPLY_MIN_V`]–[`SUPPLY_MAX_V`], or a gyro jump above
    /// [`GYRO_JUMP_LIMIT_RAD_S`] (a corrupted SPI word).
    Implausible,
    /// The IMU's configuration read back differs from the one written (the device
    /// reset): written again, this sample refused.
    ConfigLost,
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

/// Where the sensors answer on the NSP bus: the two SS-411 sun sensors and the star
/// tracker share one RS-485 pair, each at its address (docs/sensors.md). The one table
/// every build of the application (board, processor in the loop, simulator) uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NspAddresses {
    /// Sun sensors 1 and 2.
    pub sun: [u8; 2],
    /// The star tracker.
    pub star_tracker: u8,
}

/// The spacecraft's NSP addresses.
pub const NSP_ADDRESSES: NspAddresses = NspAddresses {
    sun: [0x39, 0x3A],
    star_tracker: 0x0E,
};

/// The sensors, as the application's ports.
#[derive(Debug)]
pub struct Hardware<I, S1, S2, T> {
    /// The IMU.
    pub imu: I,
    /// Sun sensor in slot 0.
    pub sun1: S1,
    /// Sun sensor in slot 1.
    pub sun2: S2,
    /// The star tracker.
    pub star: T,
}

/// The flight hardware on one NSP bus: the IMU, and the two sun sensors and the star
/// tracker sharing `bus`.
#[cfg(not(target_arch = "msp430"))]
pub type NspHardware<'a, I, U, D, C> = Hardware<
    I,
    Ss411<SharedUart<'a, U>, D, C>,
    Ss411<SharedUart<'a, U>, D, C>,
    StarTracker<SharedUart<'a, U>, D, C>,
>;

/// Fit the flight hardware: `imu`, and the NSP sensors on `bus` at [`NSP_ADDRESSES`]
/// (whatever address the configurations carry), each with a copy of `delay` and
/// `clock`. The one assembly the board, the processor-in-the-loop build and the
/// simulator use; only the bus, the delay and the clock differ between them.
#[cfg(not(target_arch = "msp430"))]
pub fn nsp_hardware<I, U, D, C>(
    imu: I,
    bus: &core::cell::RefCell<U>,
    delay: D,
    clock: C,
    sun: Ss411Config,
    star: StarTrackerConfig,
) -> NspHardware<'_, I, U, D, C>
where
    U: Read + Write + ReadReady,
    D: DelayNs + Clone,
    C: Clock + Clone,
{
    let sun_at = |address: u8| {
        let cfg = Ss411Config { address, ..sun };
        Ss411::with_clock(SharedUart::new(bus), delay.clone(), clock.clone(), cfg)
    };
    let star = StarTrackerConfig {
        address: NSP_ADDRESSES.star_tracker,
        ..star
    };
    Hardware {
        imu,
        sun1: sun_at(NSP_ADDRESSES.sun[0]),
        sun2: sun_at(NSP_ADDRESSES.sun[1]),
        star: StarTracker::with_clock(SharedUart::new(bus), delay, clock, star),
    }
}

/// One IMU sample: the gyro and the magnetometer of the burst read.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ImuReading {
    /// Angular rate, body axes, rad/s (bias included); the fault when the device
    /// flagged its gyros alone (the rest of the sample is good).
    pub gyro: Result<[f32; 3], Fault>,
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
    /// Start a measurement and return at once, so several sensors measure at the same
    /// time; [`SunSensor::finish`] collects it. A sensor that cannot split the two
    /// does nothing here.
    fn start(&mut self) -> Result<(), Fault> {
        Ok(())
    }
    /// The measurement [`SunSensor::start`] began (by default, a whole one now).
    fn finish(&mut self) -> Result<SunReading, Fault> {
        self.measure()
    }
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

    fn start(&mut self) -> Result<(), Fault> {
        self.start_measurement().map_err(|e| Fault::from_driver(&e))
    }

    fn finish(&mut self) -> Result<SunReading, Fault> {
        self.wait_measurement()
            .and_then(|()| self.read_sun_vector())
            .map_err(|e| Fault::from_driver(&e))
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
    /// Bartlett-window taps exponent (SENS_AVG bits 2:0, 2ᴺ taps per stage).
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
    /// Reads since PROD_ID and SENS_AVG were last checked.
    since_check: u16,
    /// Check before the next sample is trusted (after any anomaly).
    check_due: bool,
    /// The last gyro sample passed on, rad/s.
    last_gyro: Option<[f32; 3]>,
    /// Samples refused in a row for a gyro jump.
    jumps_in_row: u8,
}

/// Supply-word range a sample is believed in, V: DIAG_STAT's own thresholds
/// (ADIS16400/16405 datasheet Rev. B, bits 1:0: 4.75 V and 5.25 V). A burst read from
/// a device that is not driving MISO (in reset) reads 0 V.
pub const SUPPLY_MIN_V: f32 = 4.75;
/// See [`SUPPLY_MIN_V`].
pub const SUPPLY_MAX_V: f32 = 5.25;

/// Largest change of any gyro axis between consecutive samples believed, rad/s
/// (2 °/s): sixteen times the ADIS16405's per-sample noise at 20 Hz
/// (0.028 °/√s ÷ √0.05 s = 0.125 °/s, thesis Table 11) and five times the rate change
/// in 50 ms of a torque-free 6U tumbling at 30 °/s. The burst words carry no check
/// sum: a flipped high bit is only seen this way.
pub const GYRO_JUMP_LIMIT_RAD_S: f32 = 2.0 * core::f32::consts::PI / 180.0;

/// A jump seen on this many samples in a row is the new rate, not a corrupted word.
pub const GYRO_JUMP_REBASE: u8 = 3;

/// Samples between read-backs of PROD_ID and SENS_AVG (1 s at 20 Hz): a device that
/// reset between two reads (a power glitch) would otherwise be read with the power-on
/// range and filter.
pub const ADIS_CHECK_EVERY: u16 = 20;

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
            since_check: 0,
            check_due: false,
            last_gyro: None,
            jumps_in_row: 0,
        }
    }

    /// PROD_ID and SENS_AVG as configured; a lost configuration is written again.
    fn check(imu: &mut Adis16405<SPI, D, Ready>, s: &AdisSetup) -> Result<(), Fault> {
        let f = |e: Error<SPI::Error>| Fault::from_driver(&e);
        let id = imu.read_register(register::PROD_ID).map_err(f)?;
        if id != register::PRODUCT_ID_16405 {
            return Err(Fault::WrongProductId(id));
        }
        let avg = imu.read_register(register::SENS_AVG).map_err(f)?;
        if avg != s.range.bits() | u16::from(s.filter_taps_log2) {
            Self::configure(imu, s)?;
            return Err(Fault::ConfigLost);
        }
        Ok(())
    }

    /// The checks a sample must pass before the application sees it: `Err` refuses
    /// the whole sample; `Ok(Err)` only its gyro words, when DIAG_STAT flags nothing but
    /// the gyros' self-test ([`DiagStat::GYRO_SELF_TEST`] and the self-test error bit):
    /// the magnetometer in the same burst is still good.
    fn vet(&mut self, s: &Sample) -> Result<Result<[f32; 3], Fault>, Fault> {
        if !s.new_data {
            return Err(Fault::Stale);
        }
        let gyro_only = DiagStat::GYRO_SELF_TEST | DiagStat::SELF_TEST;
        let mut gyro = Ok(s.gyro_rad_s);
        if let Some(d) = s.diag.filter(|d| d.any()) {
            if d.0 & !gyro_only != 0 {
                return Err(Fault::Alarm(d.0));
            }
            gyro = Err(Fault::Alarm(d.0));
        }
        if !(SUPPLY_MIN_V..=SUPPLY_MAX_V).contains(&s.supply_v) {
            return Err(Fault::Implausible);
        }
        if gyro.is_err() {
            // The next good gyro sample starts the jump check afresh.
            self.last_gyro = None;
            self.jumps_in_row = 0;
            return Ok(gyro);
        }
        if let Some(last) = self.last_gyro {
            let jump = s.gyro_rad_s.iter().zip(last).any(|(a, b)| {
                let d = libm::fabsf(a - b);
                d.is_nan() || d > GYRO_JUMP_LIMIT_RAD_S
            });
            if jump && self.jumps_in_row + 1 < GYRO_JUMP_REBASE {
                self.jumps_in_row += 1;
                return Err(Fault::Implausible);
            }
        }
        self.jumps_in_row = 0;
        self.last_gyro = Some(s.gyro_rad_s);
        Ok(gyro)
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
        self.since_check = 0;
        self.check_due = false;
        self.last_gyro = None;
        self.jumps_in_row = 0;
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

    /// One burst, vetted: no new data ([`Fault::Stale`]), an alarm, an implausible
    /// word, or a device found reset ([`Fault::ConfigLost`]) refuse the sample; any of
    /// them has PROD_ID and SENS_AVG read back before the next one is trusted, as does
    /// every [`ADIS_CHECK_EVERY`]th read.
    fn read(&mut self) -> Result<ImuReading, Fault> {
        let AdisState::Ready(r) = &mut self.state else {
            return Err(Fault::NotStarted);
        };
        self.since_check = self.since_check.saturating_add(1);
        if self.check_due || self.since_check >= ADIS_CHECK_EVERY {
            self.check_due = true;
            Self::check(r, &self.setup)?;
            self.check_due = false;
            self.since_check = 0;
        }
        let s = match r.read_sample() {
            Ok(s) => s,
            Err(e) => {
                self.check_due = true;
                return Err(Fault::from_driver(&e));
            }
        };
        let verdict = self.vet(&s);
        if !matches!(verdict, Ok(Ok(_))) {
            self.check_due = true;
        }
        verdict.map(|gyro| ImuReading {
            gyro,
            mag_t: s.mag_t,
        })
    }
}
