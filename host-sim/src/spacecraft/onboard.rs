//! The spacecraft side of the loop: the flight application's configuration for a
//! scenario (what the team would upload: datasheet figures, mountings, the ground's
//! calibration of this unit) and its hardware — the production drivers, as the
//! application's ports, on the simulated devices.

use ekf_core::{
    Arw, CorrelatedFigures, DatasheetFigures, FilterConfig, GyroCalibrationConfig, Rrw,
    VectorNoise, VectorSensorFigures,
};
use flight::app::{AppConfig, FlightApp};
use flight::ports::{AdisImu, AdisSetup, NspHardware, nsp_hardware};
use flight::refs::field::{Dipole as FlightDipole, FieldModel as FlightField};
use flight::refs::service::ServiceConfig;
use sensor_drivers::adis16405::{Calibration, GyroRange, TimeBase, Timing};
use sensor_drivers::clock::PauseClock;
use sensor_drivers::ss411::Ss411Config;
use sensor_drivers::star_tracker::{QuaternionOrder, StarTrackerConfig};
use std::cell::RefCell;

use crate::error::SimError;
use crate::scenario::mounting::{star_mount, sun_mount};
use crate::scenario::{GyroCalMode, Scenario};
use crate::truth::field::FieldModel;
use crate::truth::math::{M3, V3, dcm_to_q};
use crate::wire::Shared;
use crate::wire::adis::AdisDevice;
use crate::wire::nsp::{NspBus, NspUart};
use crate::wire::raw_log::Tapped;
use crate::wire::ss411::Ss411Device;
use crate::wire::star::StarDevice;
use crate::wire::uart::{SimTime, StrictTx};
use sensor_drivers::paced_tx::{PacedTx, TxConfig};

/// The application the simulator flies: 128 gyro samples of filter history, so the
/// default 0.75 s latency limit holds at gyro rates up to 170 Hz (a faster step is
/// refused at start-up with `HistoryTooShort`). The flight firmware keeps 32 at 20 Hz.
pub type SimApp = FlightApp<128>;
/// The NSP bus: both SS-411s and the star tracker on one simulated RS-485 pair, as on
/// the board.
pub type NspWire = RefCell<NspUart<NspBus>>;
/// The production drivers on any SPI device and any UART (the sun sensors and the
/// star tracker sharing it), pausing on the board's clock.
pub type DriversOn<'a, SPI, U> = NspHardware<'a, AdisImu<SPI, SimTime>, U, SimTime, PauseClock>;
/// The NSP bus as the board's USART2 drives it: the bus model behind a transmitter
/// that takes bytes at the baud ([`StrictTx`]), behind the board's pacing adapter.
pub type PacedNsp<U> = PacedTx<StrictTx<U>, SimTime, SimTime>;
/// The spacecraft's sensors: the drivers on the simulated ADIS16405 and NSP bus, their
/// traffic recorded on request ([`Tapped`]).
pub type SimHardware<'a> =
    DriversOn<'a, Shared<Tapped<AdisDevice>>, PacedNsp<Tapped<NspUart<NspBus>>>>;

/// `line` behind the board's USART at the NSP baud and its pacing adapter, on `time`.
pub fn paced_nsp<U>(line: U, time: &SimTime) -> PacedNsp<U> {
    let baud = NSP_BAUD;
    PacedTx::new(
        StrictTx::new(line, time.clone(), baud),
        time.clone(),
        time.clone(),
        TxConfig::for_baud(baud),
    )
}

/// The NSP bus baud (the board's USART2).
pub const NSP_BAUD: u32 = 115_200;
/// The telemetry link's baud (the board's USART1).
pub const TM_BAUD: u32 = 115_200;

/// The NSP bus with its three devices, and the bus faults if any.
pub fn nsp_bus(
    suns: [Ss411Device; 2],
    star: StarDevice,
    noise: Option<crate::wire::nsp::BusNoise>,
    protocol: crate::wire::ProtocolLog,
) -> NspWire {
    let [a, b] = suns;
    let mut uart = NspUart::new(NspBus {
        devices: vec![Box::new(a), Box::new(b), Box::new(star)],
    });
    uart.noise = noise;
    uart.protocol = protocol;
    RefCell::new(uart)
}

fn rows(m: &M3) -> [[f32; 3]; 3] {
    core::array::from_fn(|i| core::array::from_fn(|j| m[(i, j)] as f32))
}

/// The datasheet figures of this scenario's sensors, as the flight software carries
/// them: the same figures the truth models use.
pub fn datasheet_figures(sc: &Scenario) -> DatasheetFigures {
    let correlated = (sc.sun_sensors.filter_correlated_deg > 0.0).then_some(CorrelatedFigures {
        deg_rms: sc.sun_sensors.filter_correlated_deg as f32,
        tau_s: sc.sun_sensors.filter_correlation_s as f32,
    });
    let sun = |i: usize| VectorSensorFigures {
        dcm_body_to_sensor: rows(&sun_mount(sc, i)),
        noise: VectorNoise::DegRms(sc.sun_sensors.filter_sigma_deg as f32),
        correlated,
    };
    DatasheetFigures {
        gyro_arw: Arw::DegPerSqrtSecond(sc.gyro.arw_deg_sqrt_s as f32),
        gyro_rrw: Rrw::DegPerSecondPerSqrtSecond(sc.gyro.rrw_deg_s_sqrt_s as f32),
        gyro_initial_bias_deg_s: sc.gyro.initial_bias_deg_s.max(0.01) as f32,
        gyro_range_deg_s: sc.gyro.range_deg_s as f32,
        gyro_rate_hz: (1.0 / sc.step_s) as f32,
        star_arcsec_3sigma: [
            sc.star_tracker.accuracy_arcsec_3sigma as f32,
            sc.star_tracker.accuracy_arcsec_3sigma as f32,
            sc.star_tracker.roll_arcsec_3sigma as f32,
        ],
        star_dcm_body_to_tracker: rows(&star_mount(sc)),
        vector_sensors: [
            Some(sun(0)),
            Some(sun(1)),
            Some(VectorSensorFigures {
                dcm_body_to_sensor: rows(&M3::identity()),
                noise: VectorNoise::FieldRms {
                    noise: sc.magnetometer.filter_sigma() as f32,
                    magnitude: 30e-6,
                },
                correlated: None,
            }),
            None,
        ],
        initial_attitude_deg: sc.filter.initial_attitude_deg as f32,
    }
}

/// The filter configuration the flight software carries for this scenario: its
/// [`datasheet_figures`] and the scenario's filter settings.
pub fn filter_config(sc: &Scenario) -> FilterConfig {
    let mut cfg = FilterConfig::from_datasheet(&datasheet_figures(sc));
    cfg.gate_probability = sc.filter.gate_probability as f32;
    if sc.filter.gyro_calibration != GyroCalMode::Off {
        // Uniform bounds to 1σ; a bound of 0 still gets a sliver of uncertainty.
        let sigma = |bound: f64| ((bound / 3f64.sqrt()) as f32).max(1e-6);
        cfg.gyro_calibration = Some(GyroCalibrationConfig {
            scale_sigma: sigma(sc.gyro.scale_factor),
            misalignment_sigma_rad: sigma(sc.gyro.misalignment),
            consider: sc.filter.gyro_calibration == GyroCalMode::Consider,
        });
    }
    cfg.max_latency_s = sc.filter.max_latency_s as f32;
    cfg
}

/// Ticks between polls of a sensor at `hz` when the application ticks at `tick_hz`
/// (0 when the sensor is not used).
fn every(enabled: bool, tick_hz: f64, hz: f64) -> u16 {
    if enabled {
        (tick_hz / hz).round().clamp(1.0, f64::from(u16::MAX)) as u16
    } else {
        0
    }
}

/// The application's configuration for this scenario.
pub fn app_config(sc: &Scenario) -> AppConfig {
    let tick_hz = (1.0 / sc.step_s).round();
    let field = match sc.field.flight {
        FieldModel::Dipole => FlightField::Dipole(FlightDipole::new(
            sc.field.dipole_b0_t,
            sc.field.dipole_tilt_deg,
            sc.field.dipole_pole_lon_deg,
        )),
        // IGRF-14 is a truth model only; `Scenario::validate` refuses it on board.
        FieldModel::Wmm | FieldModel::Igrf => FlightField::Wmm,
    };
    AppConfig {
        filter: filter_config(sc),
        refs: ServiceConfig {
            field,
            leap_s: sc.gps.leap_s,
        },
        sun_every: every(sc.sun_sensors.enabled, tick_hz, sc.sun_sensors.rate_hz),
        sun_fitted: [sc.sun_sensors.enabled; 2],
        tick_hz: tick_hz as u16,
        star_every: every(sc.star_tracker.enabled, tick_hz, sc.star_tracker.rate_hz),
        mag_every: every(sc.magnetometer.enabled, tick_hz, sc.magnetometer.rate_hz),
        mag_noise_t: sc.magnetometer.filter_sigma() as f32,
        star_lost_s: (10.0 / sc.star_tracker.rate_hz) as f32,
        housekeeping_every: tick_hz as u16,
        imu_fault_limit: 20,
        star_clock_offset_s: 0.0,
    }
}

fn gyro_range(deg_s: f64) -> GyroRange {
    if deg_s <= 75.0 {
        GyroRange::Dps75
    } else if deg_s <= 150.0 {
        GyroRange::Dps150
    } else {
        GyroRange::Dps300
    }
}

/// The ADIS16405 set-up: a 32-tap Bartlett filter (B = 5), the scenario's range, and
/// the ground's
/// magnetometer calibration of this unit — the drawn scale/misalignment `mag_sf` and
/// bias `mag_bias`, known to all but `magnetometer.calibration_residual` of them.
pub fn adis_setup(sc: &Scenario, mag_sf: &M3, mag_bias: &V3) -> AdisSetup {
    let keep = 1.0 - sc.magnetometer.calibration_residual;
    let sf_known = M3::identity() + (mag_sf - M3::identity()) * keep;
    let b = mag_bias * keep;
    AdisSetup {
        // At 819.2 SPS two 32-tap stages span 63 samples (77 ms), so consecutive 20 Hz
        // reads share every internal sample and the rate integrated over ticks keeps
        // the sensor's own angle random walk (×1.006); with B = 4 the 38 ms window
        // leaves a quarter of the samples unread and the walk is ×1.31 (worked out
        // in host-sim/README.md, measured with `gyro.internal_sampling`).
        filter_taps_log2: 5,
        range: gyro_range(sc.gyro.range_deg_s),
        gyro_cal: Calibration::default(),
        mag_cal: Calibration {
            matrix: rows(&sf_known.try_inverse().unwrap_or(M3::identity())),
            bias: [b.x as f32, b.y as f32, b.z as f32],
        },
        self_test: true,
        // The simulated device's data arrive each step; no data-ready line to set
        // up. SMPL_PRD as the scenario says the flight software writes it.
        sample_period: sc.gyro.smpl_prd.map(|p| {
            let base = if p & 0x80 != 0 {
                TimeBase::Long
            } else {
                TimeBase::Short
            };
            (base, (p & 0x7F) as u8)
        }),
        data_ready: None,
    }
}

/// The drivers on the devices, as the application's hardware: the IMU on its SPI
/// device, the sun sensors and the star tracker sharing `bus` at the flight
/// software's addresses, their pauses on the board's clock `time`.
pub fn hardware<'a, SPI, U>(
    sc: &Scenario,
    imu: SPI,
    bus: &'a RefCell<U>,
    setup: AdisSetup,
    time: &SimTime,
) -> DriversOn<'a, SPI, U>
where
    SPI: embedded_hal::spi::SpiDevice,
    U: embedded_io::Read + embedded_io::Write + embedded_io::ReadReady,
{
    let q_mount = dcm_to_q(&star_mount(sc));
    let sun = Ss411Config {
        fov_half_angle_deg: sc.sun_sensors.fov_deg as f32,
        ..Ss411Config::default()
    };
    let star = StarTrackerConfig {
        order: if sc.star_tracker.scalar_first {
            QuaternionOrder::ScalarFirst
        } else {
            QuaternionOrder::ScalarLast
        },
        body_to_tracker: [q_mount[0], q_mount[1], q_mount[2], q_mount[3]],
        ..StarTrackerConfig::default()
    };
    let imu = AdisImu::new(imu, time.clone(), Timing::default(), setup);
    nsp_hardware(imu, bus, time.clone(), PauseClock::default(), sun, star)
}

/// The application for `sc`, in `Boot`, taking commands through `security`.
pub fn app(sc: &Scenario, security: flight::sdls::Security) -> Result<SimApp, SimError> {
    SimApp::new(app_config(sc), security)
        .map_err(|e| SimError::Filter(format!("configuration: {e}")))
}
