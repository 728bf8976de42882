//! Sinclair Interplanetary SS-411 digital sun sensor over NSP (RS-485 UART).
//!
//! The measurement sequence is that of the 2010-era firmware as open-source drivers
//! use it (*uncertain*: each code is a named constant):
//!
//! 1. APP-COMMAND `[0x00, 0x4F]` starts a measurement;
//! 2. APP-TELEMETRY `[0]` is polled until its value byte reads 0 (done);
//! 3. APP-TELEMETRY `[6]` returns `[6][x f32][y f32][z f32][fit i8][geometry i8]`,
//!    little-endian: the sun vector in the sensor's own axes and two quality figures;
//! 4. APP-TELEMETRY `[14]` returns `[14][temperature f32 °C]`.
//!
//! The sensor's axis convention and the quality thresholds are *uncertain* and so are
//! configuration ([`Ss411Config::axes`], [`Ss411Config::min_fit_quality`], …). The
//! output frame has the boresight on +z.

use embedded_hal::delay::DelayNs;
use embedded_io::{Read, ReadReady, Write};

use crate::Error;
use crate::clock::{Clock, PauseClock};
use crate::nsp::{Command, Link, LinkConfig};

/// APP-COMMAND data that starts a measurement (*uncertain*).
pub const START_MEASUREMENT: [u8; 2] = [0x00, 0x4F];
/// APP-TELEMETRY channel that reads 0 once a measurement is done (*uncertain*).
pub const CHANNEL_STATUS: u8 = 0;
/// APP-TELEMETRY channel of the sun vector and qualities (*uncertain*).
pub const CHANNEL_SUN_VECTOR: u8 = 6;
/// APP-TELEMETRY channel of the temperature (*uncertain*).
pub const CHANNEL_TEMPERATURE: u8 = 14;

/// A signed permutation from the sensor's native axes to the output frame:
/// `out[i] = sign[i] · native[index[i]]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct AxisMap {
    /// Native axis feeding each output axis.
    pub index: [u8; 3],
    /// Sign applied to each output axis: `true` negates.
    pub negate: [bool; 3],
}

impl AxisMap {
    /// Output = native.
    pub const IDENTITY: AxisMap = AxisMap {
        index: [0, 1, 2],
        negate: [false; 3],
    };

    /// Apply the map; `None` if an index is not 0, 1 or 2.
    #[must_use]
    pub fn apply(&self, v: [f32; 3]) -> Option<[f32; 3]> {
        let mut out = [0.0; 3];
        for i in 0..3 {
            let x = *v.get(usize::from(self.index[i]))?;
            out[i] = if self.negate[i] { -x } else { x };
        }
        Some(out)
    }
}

/// SS-411 settings.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Ss411Config {
    /// NSP address (set by harness pins; 0x39 on the unit documented).
    pub address: u8,
    /// Bus settings.
    pub link: LinkConfig,
    /// Native → output axes (*uncertain*; identity by default).
    pub axes: AxisMap,
    /// Field-of-view half-angle about +z, degrees (datasheet ±70°).
    pub fov_half_angle_deg: f32,
    /// Lowest acceptable fit quality (*uncertain* scale; 0 by default).
    pub min_fit_quality: i8,
    /// Lowest acceptable geometry quality (*uncertain* scale; 0 by default).
    pub min_geometry_quality: i8,
    /// Largest accepted `| |v| − 1 |` of the reported vector.
    pub unit_tolerance: f32,
    /// How long a measurement may take, µs (5 Hz sensor: 200 ms).
    pub measurement_timeout_us: u32,
    /// Pause between completion polls, µs.
    pub status_poll_us: u32,
}

impl Default for Ss411Config {
    fn default() -> Self {
        Ss411Config {
            address: 0x39,
            link: LinkConfig::default(),
            axes: AxisMap::IDENTITY,
            fov_half_angle_deg: 70.0,
            min_fit_quality: 0,
            min_geometry_quality: 0,
            unit_tolerance: 0.05,
            measurement_timeout_us: 200_000,
            status_poll_us: 5_000,
        }
    }
}

/// Whether a sun reading can be used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SunValidity {
    /// Usable.
    Valid,
    /// A component is NaN or infinite.
    NonFinite,
    /// The vector's length is not within the tolerance of 1.
    NotUnitLength,
    /// The sun is outside the field of view (or behind the sensor).
    OutsideFieldOfView,
    /// Fit quality below the threshold.
    LowFitQuality,
    /// Geometry quality below the threshold.
    LowGeometryQuality,
}

/// One sun measurement.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SunReading {
    /// Sun direction in the sensor frame (+z boresight), normalised when finite and
    /// non-zero [unit vector]; as received otherwise.
    pub sun_s: [f32; 3],
    /// Fit quality as reported.
    pub fit_quality: i8,
    /// Geometry quality as reported.
    pub geometry_quality: i8,
    /// The verdict.
    pub validity: SunValidity,
}

impl SunReading {
    /// True when [`SunValidity::Valid`].
    #[must_use]
    pub fn is_valid(&self) -> bool {
        self.validity == SunValidity::Valid
    }
}

/// Judge a raw reading (already in output axes) against the configuration.
#[must_use]
pub fn judge(v: [f32; 3], fit: i8, geometry: i8, cfg: &Ss411Config) -> SunReading {
    let mut r = SunReading {
        sun_s: v,
        fit_quality: fit,
        geometry_quality: geometry,
        validity: SunValidity::Valid,
    };
    if !v.iter().all(|c| c.is_finite()) {
        r.validity = SunValidity::NonFinite;
        return r;
    }
    // Components of a near-unit vector cannot overflow when squared.
    let scale = v.iter().fold(0.0f32, |m, c| m.max(c.abs()));
    let n = if scale > 0.0 {
        let s = [v[0] / scale, v[1] / scale, v[2] / scale];
        scale * libm::sqrtf(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
    } else {
        0.0
    };
    if (n - 1.0).abs().is_nan() || (n - 1.0).abs() > cfg.unit_tolerance {
        r.validity = SunValidity::NotUnitLength;
        return r;
    }
    r.sun_s = [v[0] / n, v[1] / n, v[2] / n];
    if r.sun_s[2] < libm::cosf(cfg.fov_half_angle_deg * (core::f32::consts::PI / 180.0)) {
        r.validity = SunValidity::OutsideFieldOfView;
    } else if fit < cfg.min_fit_quality {
        r.validity = SunValidity::LowFitQuality;
    } else if geometry < cfg.min_geometry_quality {
        r.validity = SunValidity::LowGeometryQuality;
    }
    r
}

/// The SS-411 on an NSP link.
#[derive(Debug)]
pub struct Ss411<U, D, C = PauseClock> {
    link: Link<U, D, C>,
    cfg: Ss411Config,
}

impl<U, D> Ss411<U, D>
where
    U: Read + ReadReady + Write,
    D: DelayNs,
{
    /// A sensor on `uart`, its reply deadlines counting only the driver's pauses
    /// ([`PauseClock`]).
    pub fn new(uart: U, delay: D, cfg: Ss411Config) -> Self {
        Ss411::with_clock(uart, delay, PauseClock::default(), cfg)
    }
}

impl<U, D, C> Ss411<U, D, C>
where
    U: Read + ReadReady + Write,
    D: DelayNs,
    C: Clock,
{
    /// A sensor on `uart` with reply deadlines on `clock` (a board's monotonic timer).
    pub fn with_clock(uart: U, delay: D, clock: C, cfg: Ss411Config) -> Self {
        Ss411 {
            link: Link::with_clock(uart, delay, clock, cfg.link),
            cfg,
        }
    }

    /// Give back the UART and delay.
    pub fn release(self) -> (U, D) {
        self.link.release()
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &Ss411Config {
        &self.cfg
    }

    /// Start a measurement (APP-COMMAND [`START_MEASUREMENT`]).
    pub fn start_measurement(&mut self) -> Result<(), Error<U::Error>> {
        self.link
            .transact(self.cfg.address, Command::AppCommand, &START_MEASUREMENT)?;
        Ok(())
    }

    /// Poll [`CHANNEL_STATUS`] until it reads 0, within the measurement budget.
    pub fn wait_measurement(&mut self) -> Result<(), Error<U::Error>> {
        let mut waited = 0u32;
        loop {
            let r = self.telemetry(CHANNEL_STATUS, 2)?;
            if r[1] == 0 {
                return Ok(());
            }
            if waited >= self.cfg.measurement_timeout_us {
                return Err(Error::MeasurementTimeout);
            }
            let step = self.cfg.status_poll_us.max(1);
            self.link.delay().delay_us(step);
            waited = waited.saturating_add(step);
        }
    }

    /// Read the sun vector and qualities of the last measurement and judge them.
    pub fn read_sun_vector(&mut self) -> Result<SunReading, Error<U::Error>> {
        let r = self.link.transact(
            self.cfg.address,
            Command::AppTelemetry,
            &[CHANNEL_SUN_VECTOR],
        )?;
        decode_sun_vector(&r, &self.cfg)
    }

    /// Sensor temperature, °C.
    pub fn read_temperature(&mut self) -> Result<f32, Error<U::Error>> {
        let r = self.link.transact(
            self.cfg.address,
            Command::AppTelemetry,
            &[CHANNEL_TEMPERATURE],
        )?;
        decode_temperature(&r)
    }

    /// Start, wait for and read one measurement.
    pub fn measure(&mut self) -> Result<SunReading, Error<U::Error>> {
        self.start_measurement()?;
        self.wait_measurement()?;
        self.read_sun_vector()
    }

    /// APP-TELEMETRY for `channel`; the reply must be `len` bytes starting with the
    /// channel number.
    fn telemetry(
        &mut self,
        channel: u8,
        len: usize,
    ) -> Result<crate::nsp::link::Reply, Error<U::Error>> {
        let r = self
            .link
            .transact(self.cfg.address, Command::AppTelemetry, &[channel])?;
        check_channel(&r, channel, len)?;
        Ok(r)
    }
}

/// A telemetry reply must be `len` bytes and start with its channel number.
fn check_channel<E>(r: &[u8], channel: u8, len: usize) -> Result<(), Error<E>> {
    if r.len() != len {
        return Err(Error::WrongLength {
            expected: len,
            got: r.len(),
        });
    }
    if r[0] != channel {
        return Err(Error::WrongChannel {
            expected: channel,
            got: r[0],
        });
    }
    Ok(())
}

/// Decode APP-TELEMETRY channel 6 data `[6][x f32][y f32][z f32][fit i8][geometry i8]`
/// and judge it against `cfg`.
pub fn decode_sun_vector<E>(r: &[u8], cfg: &Ss411Config) -> Result<SunReading, Error<E>> {
    check_channel(r, CHANNEL_SUN_VECTOR, 15)?;
    let f = |i: usize| f32::from_le_bytes([r[i], r[i + 1], r[i + 2], r[i + 3]]);
    let native = [f(1), f(5), f(9)];
    let v = cfg.axes.apply(native).ok_or(Error::InvalidConfig)?;
    Ok(judge(v, r[13] as i8, r[14] as i8, cfg))
}

/// Decode APP-TELEMETRY channel 14 data `[14][temperature f32]`, °C.
pub fn decode_temperature<E>(r: &[u8]) -> Result<f32, Error<E>> {
    check_channel(r, CHANNEL_TEMPERATURE, 5)?;
    Ok(f32::from_le_bytes([r[1], r[2], r[3], r[4]]))
}
