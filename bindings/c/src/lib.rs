//! The MEKF for C flight software (bindings/c/README.md): create a filter from a
//! configuration struct in datasheet units, propagate it on gyro samples, update it
//! with a set of measurements and read the per-measurement report, the estimate and
//! the health. The header, `ekf.h`, is generated from this file by cbindgen
//! (`cargo xtask c-header`).
//!
//! - **No allocation.** The filters live in a static pool of [`EKF_MAX_FILTERS`]; a
//!   filter is named by a handle. Access is serialised by `critical-section` (the
//!   standard library's lock on a host, interrupts masked on a single-core Cortex-M).
//! - **Every error a code** ([`EkfStatus`]): 0 is success, a negative value names what
//!   was wrong — a null pointer, a bad handle, the configuration field refused, the
//!   measurement refused. Nothing panics on any input.
//! - **Units**: SI inside (rad, rad/s, s, µs time stamps); the configuration takes the
//!   datasheet units its field names say (°/√s, arcsec 3σ, …) and converts them once,
//!   as `ekf_core::FilterConfig::from_datasheet` does.
//! - **Conventions**: quaternions scalar last, mapping ECI to body; matrices row-major.
#![cfg_attr(target_os = "none", no_std)]
#![deny(missing_docs)]

use core::cell::RefCell;

use critical_section::Mutex;
use ekf_core::config::{
    Arw, CorrelatedFigures, DatasheetFigures, Rrw, VectorNoise, VectorSensorFigures,
};
use ekf_core::{
    ConfigError, FilterConfig, FilterError, MAX_SET, MAX_VECTOR_SENSORS, Measurement, Mekf,
    Outcome, RecoveryCause, SensorId, StarMeasurement, VectorMeasurement,
};

mod codes;
pub use codes::*;

// Links cortex-m's single-core critical-section implementation into the library.
#[cfg(all(target_arch = "arm", target_os = "none"))]
use cortex_m as _;

/// Filters the pool holds (each about 2.6 kB).
pub const EKF_MAX_FILTERS: usize = 2;
/// Vector-sensor slots (sun sensors, magnetometers).
pub const EKF_VECTOR_SLOTS: usize = 4;
/// Measurements in one update.
pub const EKF_MAX_SET: usize = 8;

const _: () = assert!(EKF_VECTOR_SLOTS == MAX_VECTOR_SENSORS && EKF_MAX_SET == MAX_SET);

/// Three numbers (a rate, a bias), body axes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EkfVec3 {
    /// x, y, z.
    pub v: [f32; 3],
}

/// A quaternion, scalar last.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EkfQuat {
    /// x, y, z, w.
    pub v: [f32; 4],
}

/// One vector sensor as its datasheet and the mechanical drawing give it.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EkfVectorSensor {
    /// 1 when this slot is fitted, 0 when empty.
    pub fitted: u8,
    /// Rotation body → sensor, row-major.
    pub dcm_body_to_sensor: [f32; 9],
    /// Direction noise, degrees rms (a sun sensor); ignored when `field_magnitude` > 0.
    pub noise_deg_rms: f32,
    /// A field sensor's per-axis noise, 1σ, in the unit of `field_magnitude`.
    pub field_noise: f32,
    /// A field sensor's typical field magnitude (> 0 marks a field sensor; e.g.
    /// 30e-6 T with `field_noise` 1.25e-7 T).
    pub field_magnitude: f32,
    /// A slowly varying error's stationary 1σ per axis, degrees; 0 for none.
    pub correlated_deg_rms: f32,
    /// Its correlation time, s.
    pub correlated_tau_s: f32,
}

/// The filter's configuration in datasheet units.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EkfConfig {
    /// Gyro angle random walk, °/√s.
    pub gyro_arw_deg_sqrt_s: f32,
    /// Gyro rate random walk, °/s/√s.
    pub gyro_rrw_deg_s_sqrt_s: f32,
    /// Gyro initial bias uncertainty, °/s 1σ.
    pub gyro_initial_bias_deg_s: f32,
    /// Gyro range, °/s: faster samples are refused.
    pub gyro_range_deg_s: f32,
    /// Rate of the gyro samples, Hz.
    pub gyro_rate_hz: f32,
    /// Star-tracker accuracy, arcsec 3σ, about its x, y (across the boresight) and z
    /// (roll) axes.
    pub star_arcsec_3sigma: [f32; 3],
    /// Star-tracker mounting: rotation body → tracker, row-major.
    pub star_dcm_body_to_tracker: [f32; 9],
    /// Vector sensors by slot.
    pub vector: [EkfVectorSensor; EKF_VECTOR_SLOTS],
    /// Initial attitude uncertainty, degrees 1σ per axis.
    pub initial_attitude_deg: f32,
}

/// A vector-sensor measurement.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EkfVectorMeasurement {
    /// Slot, 0–3.
    pub slot: u8,
    /// Measured direction, sensor frame (any non-zero length).
    pub dir_sensor: [f32; 3],
    /// The same direction in ECI from the on-board model (any non-zero length).
    pub ref_eci: [f32; 3],
    /// Time of the measurement, µs on the filter's clock.
    pub t_us: u64,
    /// This measurement's 1σ per axis, rad; 0 for the configured one.
    pub sigma_rad: f32,
}

/// A star-tracker solution.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EkfStarMeasurement {
    /// ECI → tracker, scalar last.
    pub q_eci_to_tracker: [f32; 4],
    /// Image time, µs on the filter's clock.
    pub t_us: u64,
}

/// The measurements of one update: `n_vector` vector measurements, and a star solution
/// when `has_star` is 1.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EkfMeasurementSet {
    /// Vector measurements used, 0–8 (with the star solution, at most 8 in all).
    pub n_vector: u32,
    /// The vector measurements.
    pub vector: [EkfVectorMeasurement; EKF_MAX_SET],
    /// 1 when `star` holds a solution.
    pub has_star: u8,
    /// The star solution.
    pub star: EkfStarMeasurement,
}

/// What became of one measurement.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EkfFusion {
    /// 0 the star tracker, 1 + slot a vector sensor.
    pub sensor: u8,
    /// [`EKF_FUSED`], [`EKF_GATED`] or [`EKF_INVALID`].
    pub outcome: u8,
    /// When invalid, why (an `EKF_E_…` code); else 0.
    pub error: EkfStatus,
    /// NIS divided by the gate threshold (below 1 fused, above 1 gated).
    pub test_ratio: f32,
    /// Normalised innovation squared.
    pub nis: f32,
    /// Degrees of freedom: 3 star tracker, 2 vector sensor, 0 invalid.
    pub dof: u8,
    /// Innovation, rad (the star tracker's in ECI axes; a vector sensor's two
    /// tangent-plane components, the third 0).
    pub innov: [f32; 3],
    /// Diagonal of the innovation covariance, rad².
    pub innov_var: [f32; 3],
    /// Age of the measurement when fused, s.
    pub age_s: f32,
}

/// The report of one update.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EkfReport {
    /// Entries used, in the order the set gave them (vector measurements, then the
    /// star solution).
    pub n: u32,
    /// Measurements fused, gated and refused.
    pub fused: u32,
    /// See `fused`.
    pub gated: u32,
    /// See `fused`.
    pub invalid: u32,
    /// One per measurement.
    pub entries: [EkfFusion; EKF_MAX_SET],
}

/// The estimate.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EkfEstimate {
    /// Filter time, µs.
    pub t_us: u64,
    /// Attitude ECI → body, scalar last, q4 ≥ 0.
    pub q_eci_to_body: [f32; 4],
    /// Gyro bias, rad/s, body axes.
    pub gyro_bias_rad_s: [f32; 3],
    /// Body rate from the last gyro sample less the bias, rad/s.
    pub rate_rad_s: [f32; 3],
    /// 1σ: attitude about the body axes, rad ×3; bias, rad/s ×3.
    pub sigma: [f32; 6],
}

/// One sensor's counters.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EkfSensorHealth {
    /// Measurements fused, gated, refused.
    pub fused: u32,
    /// See `fused`.
    pub gated: u32,
    /// See `fused`.
    pub invalid: u32,
    /// Gated in a row.
    pub gated_in_row: u16,
}

/// The filter's health.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EkfHealth {
    /// The star tracker's counters.
    pub star: EkfSensorHealth,
    /// Each vector slot's counters.
    pub vector: [EkfSensorHealth; EKF_VECTOR_SLOTS],
    /// Propagation steps, state resets, refused gyro samples, covariance recoveries.
    pub propagations: u32,
    /// See `propagations`.
    pub resets: u32,
    /// See `propagations`.
    pub refused_samples: u32,
    /// See `propagations`.
    pub recoveries: u32,
    /// The last recovery's cause: 0 none, 1 non-finite, 2 not positive definite, 3
    /// divergence, 4 time gap.
    pub last_recovery: u8,
    /// 1 when the filter asks to be initialised again.
    pub reinit_requested: u8,
    /// 1 when the filter has an estimate.
    pub initialised: u8,
    /// Trace of P after the last update (a size figure, mixed units).
    pub trace_p: f32,
}

static POOL: Mutex<RefCell<[Option<Mekf>; EKF_MAX_FILTERS]>> =
    Mutex::new(RefCell::new([const { None }; EKF_MAX_FILTERS]));

fn rows(m: &[f32; 9]) -> [[f32; 3]; 3] {
    [[m[0], m[1], m[2]], [m[3], m[4], m[5]], [m[6], m[7], m[8]]]
}

/// The configuration as ekf-core's datasheet figures.
fn figures(c: &EkfConfig) -> DatasheetFigures {
    let vector = core::array::from_fn(|i| {
        let v = &c.vector[i];
        (v.fitted != 0).then(|| VectorSensorFigures {
            dcm_body_to_sensor: rows(&v.dcm_body_to_sensor),
            noise: if v.field_magnitude > 0.0 {
                VectorNoise::FieldRms {
                    noise: v.field_noise,
                    magnitude: v.field_magnitude,
                }
            } else {
                VectorNoise::DegRms(v.noise_deg_rms)
            },
            correlated: (v.correlated_deg_rms > 0.0).then_some(CorrelatedFigures {
                deg_rms: v.correlated_deg_rms,
                tau_s: v.correlated_tau_s,
            }),
        })
    });
    DatasheetFigures {
        gyro_arw: Arw::DegPerSqrtSecond(c.gyro_arw_deg_sqrt_s),
        gyro_rrw: Rrw::DegPerSecondPerSqrtSecond(c.gyro_rrw_deg_s_sqrt_s),
        gyro_initial_bias_deg_s: c.gyro_initial_bias_deg_s,
        gyro_range_deg_s: c.gyro_range_deg_s,
        gyro_rate_hz: c.gyro_rate_hz,
        star_arcsec_3sigma: c.star_arcsec_3sigma,
        star_dcm_body_to_tracker: rows(&c.star_dcm_body_to_tracker),
        vector_sensors: vector,
        initial_attitude_deg: c.initial_attitude_deg,
    }
}

/// Run `f` on filter `handle`: [`EKF_OK`], or the code `f` failed with.
fn with_filter(handle: u32, f: impl FnOnce(&mut Mekf) -> Result<(), EkfStatus>) -> EkfStatus {
    critical_section::with(|cs| {
        let mut pool = POOL.borrow_ref_mut(cs);
        match pool.get_mut(handle as usize).and_then(Option::as_mut) {
            Some(m) => f(m).map_or_else(|e| e, |()| EKF_OK),
            None => EKF_E_HANDLE,
        }
    })
}

/// The thesis's sensor set (ekf-core's `DatasheetFigures::thesis`) in `out`: a start
/// for a configuration.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub extern "C" fn ekf_config_thesis(out: Option<&mut EkfConfig>) -> EkfStatus {
    let Some(out) = out else { return EKF_E_NULL };
    let d = DatasheetFigures::thesis();
    let flat = |m: &[[f32; 3]; 3]| core::array::from_fn(|k| m[k / 3][k % 3]);
    let vector = core::array::from_fn(|i| match d.vector_sensors[i] {
        None => EkfVectorSensor::default(),
        Some(v) => {
            let (deg, noise, magnitude) = match v.noise {
                VectorNoise::DegRms(x) => (x, 0.0, 0.0),
                VectorNoise::FieldRms { noise, magnitude } => (0.0, noise, magnitude),
            };
            EkfVectorSensor {
                fitted: 1,
                dcm_body_to_sensor: flat(&v.dcm_body_to_sensor),
                noise_deg_rms: deg,
                field_noise: noise,
                field_magnitude: magnitude,
                correlated_deg_rms: v.correlated.map_or(0.0, |c| c.deg_rms),
                correlated_tau_s: v.correlated.map_or(0.0, |c| c.tau_s),
            }
        }
    });
    let (Arw::DegPerSqrtSecond(arw), Rrw::DegPerSecondPerSqrtSecond(rrw)) =
        (d.gyro_arw, d.gyro_rrw)
    else {
        return EKF_E_CONFIG;
    };
    *out = EkfConfig {
        gyro_arw_deg_sqrt_s: arw,
        gyro_rrw_deg_s_sqrt_s: rrw,
        gyro_initial_bias_deg_s: d.gyro_initial_bias_deg_s,
        gyro_range_deg_s: d.gyro_range_deg_s,
        gyro_rate_hz: d.gyro_rate_hz,
        star_arcsec_3sigma: d.star_arcsec_3sigma,
        star_dcm_body_to_tracker: flat(&d.star_dcm_body_to_tracker),
        vector,
        initial_attitude_deg: d.initial_attitude_deg,
    };
    EKF_OK
}

/// Create a filter from `config` and write its handle to `handle`. [`EKF_E_FULL`] when
/// the pool holds [`EKF_MAX_FILTERS`] already; a configuration error names the field
/// refused (`EKF_E_CONFIG_…`).
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub extern "C" fn ekf_create(config: Option<&EkfConfig>, handle: Option<&mut u32>) -> EkfStatus {
    let (Some(config), Some(handle)) = (config, handle) else {
        return EKF_E_NULL;
    };
    let mekf = match Mekf::new(FilterConfig::from_datasheet(&figures(config))) {
        Ok(m) => m,
        Err(e) => return config_code(&e),
    };
    critical_section::with(|cs| {
        let mut pool = POOL.borrow_ref_mut(cs);
        match pool.iter().position(Option::is_none) {
            Some(i) => {
                pool[i] = Some(mekf);
                *handle = i as u32;
                EKF_OK
            }
            None => EKF_E_FULL,
        }
    })
}

/// Free filter `handle`'s place in the pool.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub extern "C" fn ekf_destroy(handle: u32) -> EkfStatus {
    critical_section::with(|cs| {
        let mut pool = POOL.borrow_ref_mut(cs);
        match pool.get_mut(handle as usize) {
            Some(slot @ Some(_)) => {
                *slot = None;
                EKF_OK
            }
            _ => EKF_E_HANDLE,
        }
    })
}

/// Start filter `handle` from attitude `q` (ECI → body, scalar last) and gyro bias
/// `bias` (rad/s) at `t_us`, with the configured P₀.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub extern "C" fn ekf_init(
    handle: u32,
    q: Option<&EkfQuat>,
    bias: Option<&EkfVec3>,
    t_us: u64,
) -> EkfStatus {
    let (Some(q), Some(bias)) = (q, bias) else {
        return EKF_E_NULL;
    };
    with_filter(handle, |m| {
        m.init(q.v, bias.v, t_us).map_err(|e| filter_code(&e))
    })
}

/// Propagate filter `handle` on gyro sample `gyro` (rad/s, body axes, bias included)
/// taken at `t_us`.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub extern "C" fn ekf_propagate(handle: u32, gyro: Option<&EkfVec3>, t_us: u64) -> EkfStatus {
    let Some(gyro) = gyro else { return EKF_E_NULL };
    with_filter(handle, |m| {
        m.propagate(gyro.v, t_us).map_err(|e| filter_code(&e))
    })
}

/// The set's measurements in ekf-core's form, written to `out`: their count, or `None`
/// past the set's capacity.
fn measurements(set: &EkfMeasurementSet, out: &mut [Measurement; EKF_MAX_SET]) -> Option<usize> {
    let n = set.n_vector as usize;
    let total = n.checked_add(usize::from(set.has_star != 0))?;
    if total > EKF_MAX_SET {
        return None;
    }
    for (o, v) in out.iter_mut().zip(&set.vector[..n]) {
        *o = Measurement::Vector(VectorMeasurement {
            slot: v.slot,
            dir_sensor: v.dir_sensor,
            ref_eci: v.ref_eci,
            t_us: v.t_us,
            sigma_rad: (v.sigma_rad != 0.0).then_some(v.sigma_rad),
        });
    }
    if set.has_star != 0 {
        out[n] = Measurement::Star(StarMeasurement {
            q_eci_to_tracker: set.star.q_eci_to_tracker,
            t_us: set.star.t_us,
        });
    }
    Some(total)
}

/// Update filter `handle` with the measurements of `set`; the per-measurement report
/// goes to `report` (which may be null). The filter's own refusal of the whole set (not
/// initialised, too many) is the return code; each measurement's fate is in the report.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub extern "C" fn ekf_update(
    handle: u32,
    set: Option<&EkfMeasurementSet>,
    report: Option<&mut EkfReport>,
) -> EkfStatus {
    let Some(set) = set else { return EKF_E_NULL };
    let blank = Measurement::Star(StarMeasurement {
        q_eci_to_tracker: [0.0, 0.0, 0.0, 1.0],
        t_us: 0,
    });
    let mut buf = [blank; EKF_MAX_SET];
    let Some(n) = measurements(set, &mut buf) else {
        return filter_code(&FilterError::SetTooLarge);
    };
    with_filter(handle, |m| {
        let r = m.update(&buf[..n]).map_err(|e| filter_code(&e))?;
        if let Some(out) = report {
            *out = report_of(r);
        }
        Ok(())
    })
}

fn report_of(r: &ekf_core::UpdateReport) -> EkfReport {
    let mut out = EkfReport {
        n: r.statuses().len() as u32,
        fused: u32::from(r.fused),
        gated: u32::from(r.gated),
        invalid: u32::from(r.invalid),
        ..EkfReport::default()
    };
    for (o, s) in out.entries.iter_mut().zip(r.statuses()) {
        let (outcome, ratio, error) = match s.outcome {
            Outcome::Fused { test_ratio } => (EKF_FUSED, test_ratio, 0),
            Outcome::Gated { test_ratio } => (EKF_GATED, test_ratio, 0),
            Outcome::Invalid(e) => (EKF_INVALID, 0.0, filter_code(&e)),
        };
        *o = EkfFusion {
            sensor: match s.sensor {
                SensorId::Star => 0,
                SensorId::Vector(k) => k.saturating_add(1),
            },
            outcome,
            error,
            test_ratio: ratio,
            nis: s.nis,
            dof: s.dof,
            innov: s.innov,
            innov_var: s.innov_var,
            age_s: s.age_s,
        };
    }
    out
}

/// Filter `handle`'s estimate in `out`; [`EKF_E_NOT_INITIALISED`] before it has one.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub extern "C" fn ekf_estimate(handle: u32, out: Option<&mut EkfEstimate>) -> EkfStatus {
    let Some(out) = out else { return EKF_E_NULL };
    with_filter(handle, |m| {
        let e = m
            .estimate()
            .ok_or(filter_code(&FilterError::NotInitialised))?;
        *out = EkfEstimate {
            t_us: e.t_us,
            q_eci_to_body: e.q_eci_to_body,
            gyro_bias_rad_s: e.gyro_bias_rad_s,
            rate_rad_s: e.rate_rad_s,
            sigma: e.sigma,
        };
        Ok(())
    })
}

/// Filter `handle`'s health in `out`.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub extern "C" fn ekf_health(handle: u32, out: Option<&mut EkfHealth>) -> EkfStatus {
    let Some(out) = out else { return EKF_E_NULL };
    with_filter(handle, |m| {
        let h = m.health();
        let sensor = |s: &ekf_core::SensorHealth| EkfSensorHealth {
            fused: s.fused,
            gated: s.gated,
            invalid: s.invalid,
            gated_in_row: s.gated_in_row,
        };
        *out = EkfHealth {
            star: sensor(&h.star),
            vector: core::array::from_fn(|i| sensor(&h.vector[i])),
            propagations: h.propagations,
            resets: h.resets,
            refused_samples: h.refused_samples,
            recoveries: h.recoveries,
            last_recovery: match h.last_recovery {
                None => 0,
                Some(RecoveryCause::NonFinite) => 1,
                Some(RecoveryCause::NotPositiveDefinite) => 2,
                Some(RecoveryCause::Divergence(_)) => 3,
                Some(RecoveryCause::TimeGap) => 4,
            },
            reinit_requested: u8::from(h.reinit_requested),
            initialised: u8::from(m.is_initialised()),
            trace_p: h.trace_p,
        };
        Ok(())
    })
}

/// The code of a configuration error.
fn config_code(e: &ConfigError) -> EkfStatus {
    match e {
        ConfigError::GyroNoise => EKF_E_CONFIG_GYRO_NOISE,
        ConfigError::StarSigma => EKF_E_CONFIG_STAR_SIGMA,
        ConfigError::StarMounting => EKF_E_CONFIG_STAR_MOUNTING,
        ConfigError::VectorSigma { .. } => EKF_E_CONFIG_VECTOR_SIGMA,
        ConfigError::Mounting { .. } => EKF_E_CONFIG_VECTOR_MOUNTING,
        ConfigError::Correlated { .. } | ConfigError::TooManyCorrelated => EKF_E_CONFIG_CORRELATED,
        ConfigError::InitialSigma => EKF_E_CONFIG_INITIAL_SIGMA,
        ConfigError::HistoryTooShort { .. } | ConfigError::Limits => EKF_E_CONFIG_RATE,
        _ => EKF_E_CONFIG,
    }
}

/// The code of a filter error.
fn filter_code(e: &FilterError) -> EkfStatus {
    match e {
        FilterError::NotInitialised => EKF_E_NOT_INITIALISED,
        FilterError::NonFinite => EKF_E_NON_FINITE,
        FilterError::ZeroLength => EKF_E_ZERO_LENGTH,
        FilterError::RateOutOfRange => EKF_E_RATE_OUT_OF_RANGE,
        FilterError::BadTimeStep => EKF_E_BAD_TIME_STEP,
        FilterError::UnknownSensor { .. } => EKF_E_UNKNOWN_SENSOR,
        FilterError::FromTheFuture | FilterError::TooOld | FilterError::BeyondHistory => {
            EKF_E_MEASUREMENT_TIME
        }
        FilterError::SetTooLarge => EKF_E_SET_TOO_LARGE,
        _ => EKF_E_NUMERICAL,
    }
}

/// The panic handler of a bare-metal image that links this library alone: no input
/// reaches a panic (the crate's tests and ekf-core's), so it only stops the core.
#[cfg(all(target_os = "none", not(test)))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {
        core::hint::spin_loop();
    }
}
