//! The closed loop: truth models → wire-level sensor models → production drivers →
//! production filter, one step of `step_s` at a time.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;
use std::time::Instant;

use ekf_core::{
    Arw, DatasheetFigures, FilterConfig, Measurement, Mekf, Rrw, SensorId, StarMeasurement,
    UpdateReport, VectorMeasurement, VectorNoise, VectorSensorFigures,
};
use rand::SeedableRng;
use rand::rngs::StdRng;
use sensor_drivers::adis16405::{Adis16405, Calibration, GyroRange, Ready, Timing};
use sensor_drivers::ss411::{Ss411, Ss411Config};
use sensor_drivers::star_tracker::{QuaternionOrder, StarTracker, StarTrackerConfig};
use serde::Serialize;

use crate::astro::{self, Epoch};
use crate::dynamics::{self, AttitudeState, Environment};
use crate::field::{self, Dipole};
use crate::math::{M3, Q, V3, att_error, dcm, dcm_to_q, qexp, qmul, r1, r2, r3, slerp};
use crate::orbit::{self, Elements};
use crate::scenario::{Scenario, thesis_rms_deg};
use crate::sensors::{SpatialError, randn3, scale_misalignment, uniform3};
use crate::wire::adis::{AdisDevice, AdisFeed, AdisInputs};
use crate::wire::nsp::NspUart;
use crate::wire::ss411::{Ss411Device, SunScene};
use crate::wire::star::{StarDevice, StarSolution};

/// A delay that does nothing: the simulated devices answer at once.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoDelay;

impl embedded_hal::delay::DelayNs for NoDelay {
    fn delay_ns(&mut self, _ns: u32) {}
}

/// Why a run could not be made.
#[derive(Debug)]
pub enum SimError {
    /// The scenario is inconsistent.
    Scenario(String),
    /// A driver refused the simulated device (a wire-format mismatch).
    Driver(String),
    /// The filter refused an input it should have taken.
    Filter(String),
    /// A field model failed.
    Field(String),
    /// Writing output files failed.
    Io(std::io::Error),
}

impl std::fmt::Display for SimError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SimError::Scenario(s) => write!(f, "scenario: {s}"),
            SimError::Driver(s) => write!(f, "driver: {s}"),
            SimError::Filter(s) => write!(f, "filter: {s}"),
            SimError::Field(s) => write!(f, "field model: {s}"),
            SimError::Io(e) => write!(f, "output: {e}"),
        }
    }
}

impl std::error::Error for SimError {}

impl From<std::io::Error> for SimError {
    fn from(e: std::io::Error) -> Self {
        SimError::Io(e)
    }
}

/// Per-sensor counts.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct PerSensor<T> {
    /// Star tracker.
    pub star: T,
    /// Sun sensor 1.
    pub sun1: T,
    /// Sun sensor 2.
    pub sun2: T,
    /// Magnetometer.
    pub mag: T,
}

/// One sensor's mounting, as written to `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Mounting {
    /// Body → sensor, row-major.
    pub dcm_body_to_sensor: [[f64; 3]; 3],
}

/// The results of one run (`summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Master seed.
    pub seed: u64,
    /// Start, UTC.
    pub epoch_utc: String,
    /// Truth field model.
    pub field_model: String,
    /// On-board field model for the filter's references.
    pub flight_field_model: String,
    /// Sun-sensor mountings.
    pub mounting: std::collections::BTreeMap<String, Mounting>,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Metrics are over t ≥ this, s.
    pub metrics_from_s: f64,
    /// Per-axis RMS attitude error, deg.
    pub rms_deg: [f64; 3],
    /// The thesis's Table 15 figure for this scenario, deg.
    pub thesis_rms_deg: Option<[f64; 3]>,
    /// Largest attitude error (norm), deg.
    pub max_error_deg: f64,
    /// Per-axis RMS bias error, °/s.
    pub bias_rms_deg_s: [f64; 3],
    /// The filter's own RMS 1σ per axis, deg.
    pub sigma_rms_deg: [f64; 3],
    /// Fraction of steps with the error inside ±3σ, per axis.
    pub in_3sigma: [f64; 3],
    /// Mean NEES of the 6-state error (6 for a consistent filter).
    pub nees_mean: f64,
    /// Mean of `(δθᵢ/σᵢ)²` per attitude axis (1 for a consistent filter).
    pub nees_axis_mean: [f64; 3],
    /// Mean NIS per sensor over its used measurements.
    pub nis_mean: PerSensor<f64>,
    /// Measurements used per sensor.
    pub used: PerSensor<u32>,
    /// Measurements gated per sensor.
    pub gated: PerSensor<u32>,
    /// Time the filter initialised, s.
    pub initialised_at_s: f64,
    /// Wall time of the closed loop, s.
    pub wall_s: f64,
    /// Simulated seconds per wall second.
    pub speed_factor: f64,
}

/// One row of `truth.csv`.
#[derive(Debug, Clone, Copy)]
pub struct TruthRow {
    /// Time, s.
    pub t: f64,
    /// ECI → body.
    pub q: Q,
    /// Body rate, rad/s.
    pub w: V3,
    /// Effective gyro bias (bias plus scale/misalignment error × rate), rad/s.
    pub bias: V3,
    /// ECI position, m.
    pub r: V3,
}

/// One row of `measurements.csv`.
#[derive(Debug, Clone, Copy)]
pub struct MeasRow {
    /// Time tag, s.
    pub t: f64,
    /// `gyro`, `star`, `sun1`, `sun2`, `mag`.
    pub sensor: &'static str,
    /// Value (3 or 4 used).
    pub m: [f64; 4],
    /// Components of `m` used.
    pub n: usize,
    /// Reference vector, if any.
    pub r: Option<[f64; 3]>,
}

/// One row of `estimate.csv`.
#[derive(Debug, Clone, Copy)]
pub struct EstRow {
    /// Time, s.
    pub t: f64,
    /// ECI → body.
    pub q: [f32; 4],
    /// Gyro bias, rad/s.
    pub bias: [f32; 3],
    /// 1σ of the error state.
    pub sigma: [f32; 6],
}

/// Everything a run logged.
#[derive(Debug, Default, Clone)]
pub struct Logs {
    /// Truth.
    pub truth: Vec<TruthRow>,
    /// Measurements.
    pub meas: Vec<MeasRow>,
    /// Estimates.
    pub est: Vec<EstRow>,
    /// Every step after initialisation, for plots.
    pub samples: Vec<Sample>,
    /// Residual angle of each measurement against the estimate before its update:
    /// (t, sensor, deg).
    pub residuals: Vec<(f64, &'static str, f64)>,
}

/// Options of one run beyond the scenario.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions {
    /// Master seed of every random source.
    pub seed: u64,
    /// Keep per-step logs.
    pub log: bool,
    /// Sample a [`Series`] every this many steps (0: none).
    pub series_every: usize,
}

/// One sample of a run's error history (for Monte Carlo statistics and plots).
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// Attitude error per body axis, rad.
    pub err: [f64; 3],
    /// Filter 1σ per attitude axis, rad.
    pub sigma: [f64; 3],
    /// Attitude NEES `δθᵀ P_αα⁻¹ δθ` (3 dof).
    pub nees_att: f64,
    /// Bias error, rad/s.
    pub bias_err: [f64; 3],
    /// Filter 1σ per bias axis, rad/s.
    pub bias_sigma: [f64; 3],
    /// Trace of P.
    pub trace_p: f64,
}

/// A run's samples every `series_every` steps after initialisation.
pub type Series = Vec<Sample>;

/// A run's result.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The summary.
    pub summary: Summary,
    /// The logs, if asked for.
    pub logs: Option<Logs>,
    /// The sampled series, if asked for.
    pub series: Series,
}

fn rng_for(seed: u64, tag: u64) -> StdRng {
    StdRng::seed_from_u64(
        seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ tag.wrapping_mul(0xD1B5_4A32_D192_ED03),
    )
}

fn f32v(v: &V3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn rows(m: &M3) -> [[f64; 3]; 3] {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

fn rows32(m: &M3) -> [[f32; 3]; 3] {
    rows(m).map(|r| r.map(|x| x as f32))
}

/// The filter configuration the flight software would carry for this scenario: the
/// same datasheet figures the truth models use.
pub fn filter_config(sc: &Scenario) -> FilterConfig {
    let sun = |a: f64| VectorSensorFigures {
        dcm_body_to_sensor: rows32(&r2(a.to_radians())),
        noise: VectorNoise::DegRms(sc.sun_sensors.filter_sigma_deg as f32),
    };
    let d = DatasheetFigures {
        gyro_arw: Arw::DegPerSqrtSecond(sc.gyro.arw_deg_sqrt_s as f32),
        gyro_rrw: Rrw::DegPerSecondPerSqrtSecond(sc.gyro.rrw_deg_s_sqrt_s as f32),
        gyro_initial_bias_deg_s: sc.gyro.initial_bias_deg_s.max(0.01) as f32,
        gyro_range_deg_s: sc.gyro.range_deg_s as f32,
        star_arcsec_3sigma: [
            sc.star_tracker.accuracy_arcsec_3sigma as f32,
            sc.star_tracker.accuracy_arcsec_3sigma as f32,
            sc.star_tracker.roll_arcsec_3sigma as f32,
        ],
        star_dcm_body_to_tracker: rows32(&star_mount(sc)),
        vector_sensors: [
            Some(sun(sc.sun_sensors.mount_rot_y_deg[0])),
            Some(sun(sc.sun_sensors.mount_rot_y_deg[1])),
            Some(VectorSensorFigures {
                dcm_body_to_sensor: rows32(&M3::identity()),
                noise: VectorNoise::FieldRms {
                    noise: sc.magnetometer.noise_t as f32,
                    magnitude: 30e-6,
                },
            }),
            None,
        ],
        initial_attitude_deg: sc.filter.initial_attitude_deg as f32,
    };
    let mut cfg = FilterConfig::from_datasheet(&d);
    cfg.gate_probability = sc.filter.gate_probability as f32;
    cfg.max_latency_s = sc.filter.max_latency_s as f32;
    cfg
}

/// The star tracker's mounting, body → tracker.
pub fn star_mount(sc: &Scenario) -> M3 {
    let [yaw, pitch, roll] = sc.star_tracker.mount_euler_321_deg.map(f64::to_radians);
    r1(roll) * r2(pitch) * r3(yaw)
}

/// The filter the simulator flies: the flight MEKF with 64 gyro samples of history
/// (0.64 s at 100 Hz, enough for a 0.2 s-late star tracker at any step the scenarios
/// use).
pub type FlightFilter = Mekf<64>;

/// Seconds to the filter's µs time stamp.
fn us(t: f64) -> u64 {
    ekf_core::time::us_from_secs(t).unwrap_or(0)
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

type Imu = Adis16405<AdisDevice, NoDelay, Ready>;
type SunDriver = Ss411<NspUart<Ss411Device>, NoDelay>;
type StarDriver = StarTracker<NspUart<StarDevice>, NoDelay>;

/// Run `sc` once.
pub fn run(sc: &Scenario, opts: RunOptions) -> Result<RunResult, SimError> {
    sc.validate().map_err(SimError::Scenario)?;
    let seed = opts.seed;
    let dt = sc.step_s;
    let epoch0 = Epoch::parse(&sc.epoch_utc).map_err(|e| SimError::Scenario(e.to_string()))?;
    let a = orbit::RE + sc.orbit.altitude_km * 1e3;
    let inc = match sc.orbit.inclination_deg {
        Some(i) => i.to_radians(),
        None => orbit::sun_synchronous_inclination(a, sc.orbit.nodal_rate_rad_s),
    };
    let elements = Elements {
        a,
        e: sc.orbit.eccentricity,
        i: inc,
        raan: sc.orbit.raan_deg.to_radians(),
        argp: sc.orbit.argp_deg.to_radians(),
        nu: sc.orbit.true_anomaly_deg.to_radians(),
    };
    let period = elements.period();
    let duration = sc.duration_s.unwrap_or(period);
    let n_steps = (duration / dt).round() as usize;
    let mut orb = elements.to_state();

    let inertia = match sc.attitude.inertia_kg_m2 {
        Some(i) => M3::from_diagonal(&V3::from(i)),
        None => dynamics::inertia_6u(),
    };
    let inertia_inv = inertia
        .try_inverse()
        .ok_or_else(|| SimError::Scenario("singular inertia".into()))?;
    let [yaw, pitch, roll] = sc.attitude.euler_321_deg.map(f64::to_radians);
    let q0 = dcm_to_q(&(r1(roll) * r2(pitch) * r3(yaw)));
    let w0 = sc.attitude.rate_rad_s.map(V3::from).unwrap_or(V3::new(
        0.0,
        -std::f64::consts::TAU / period,
        0.0,
    ));
    let mut att = AttitudeState { q: q0, w: w0 };

    // Truth-side sensor errors, one random stream per source.
    let mut rng_gyro = rng_for(seed, 1);
    let mut rng_mag = rng_for(seed, 2);
    let mut rng_sun = rng_for(seed, 3);
    let mut rng_star = rng_for(seed, 4);
    let mut rng_draw = rng_for(seed, 5);
    let mut rng_init = rng_for(seed, 6);
    let deg = std::f64::consts::PI / 180.0;
    let mut gyro_bias = uniform3(&mut rng_draw, sc.gyro.initial_bias_deg_s * deg);
    let gyro_sf = scale_misalignment(&mut rng_draw, sc.gyro.scale_factor, sc.gyro.misalignment);
    let mag_sf = scale_misalignment(
        &mut rng_draw,
        sc.magnetometer.scale_factor,
        sc.magnetometer.misalignment,
    );
    let mag_bias = uniform3(&mut rng_draw, sc.magnetometer.bias_t);
    let sun_maps = [
        SpatialError::draw(&mut rng_draw, sc.sun_sensors.spatial_rms_deg * deg),
        SpatialError::draw(&mut rng_draw, sc.sun_sensors.spatial_rms_deg * deg),
    ];
    let sun_mounts = sc.sun_sensors.mount_rot_y_deg.map(|a| r2(a * deg));
    let (arw, rrw) = (sc.gyro.arw_deg_sqrt_s * deg, sc.gyro.rrw_deg_s_sqrt_s * deg);
    // Star-tracker noise per tracker axis (x, y across the boresight, z about it).
    let star_sigma = V3::new(
        sc.star_tracker.accuracy_arcsec_3sigma,
        sc.star_tracker.accuracy_arcsec_3sigma,
        sc.star_tracker.roll_arcsec_3sigma,
    ) * (deg / 3.0 / 3600.0);
    let q_mount = dcm_to_q(&star_mount(sc));

    // Devices and the production drivers on them.
    let feed = Rc::new(RefCell::new(AdisFeed::default()));
    let imu: Result<Imu, _> =
        Adis16405::new(AdisDevice::new(feed.clone()), NoDelay, Timing::default()).verify();
    let mut imu = imu.map_err(|(_, e)| SimError::Driver(format!("ADIS16405 start-up: {e:?}")))?;
    imu.set_filter_and_range(4, gyro_range(sc.gyro.range_deg_s))
        .map_err(|e| SimError::Driver(format!("ADIS16405 SENS_AVG: {e:?}")))?;
    // On-board magnetometer calibration: the drawn errors, less the residual.
    let keep = 1.0 - sc.magnetometer.calibration_residual;
    let sf_known = M3::identity() + (mag_sf - M3::identity()) * keep;
    let mag_cal = Calibration {
        matrix: rows32(&sf_known.try_inverse().unwrap_or(M3::identity())),
        bias: f32v(&(mag_bias * keep)),
    };
    imu.set_calibration(Calibration::default(), mag_cal);

    let scenes = [
        Rc::new(RefCell::new(SunScene::default())),
        Rc::new(RefCell::new(SunScene::default())),
    ];
    let mut suns: Vec<SunDriver> = [0x39u8, 0x3A]
        .iter()
        .zip(scenes.iter())
        .map(|(&addr, scene)| {
            let dev = Ss411Device::new(addr, sc.sun_sensors.fov_deg, scene.clone());
            let cfg = Ss411Config {
                address: addr,
                fov_half_angle_deg: sc.sun_sensors.fov_deg as f32,
                ..Ss411Config::default()
            };
            Ss411::new(NspUart::new(dev), NoDelay, cfg)
        })
        .collect();
    let solution = Rc::new(RefCell::new(None::<StarSolution>));
    let mut tracker: StarDriver = StarTracker::new(
        NspUart::new(StarDevice::new(
            0x0E,
            sc.star_tracker.scalar_first,
            solution.clone(),
        )),
        NoDelay,
        StarTrackerConfig {
            order: if sc.star_tracker.scalar_first {
                QuaternionOrder::ScalarFirst
            } else {
                QuaternionOrder::ScalarLast
            },
            body_to_tracker: [q_mount[0], q_mount[1], q_mount[2], q_mount[3]],
            ..StarTrackerConfig::default()
        },
    );

    let mut filter = FlightFilter::with_history(filter_config(sc))
        .map_err(|e| SimError::Filter(format!("configuration: {e:?}")))?;
    let dipole = Dipole::new(
        sc.field.dipole_b0_t,
        sc.field.dipole_tilt_deg,
        sc.field.dipole_pole_lon_deg,
    );

    let sun_every = ((1.0 / sc.sun_sensors.rate_hz) / dt).round().max(1.0) as usize;
    let mag_every = ((1.0 / sc.magnetometer.rate_hz) / dt).round().max(1.0) as usize;
    let star_period = 1.0 / sc.star_tracker.rate_hz;
    let latency = sc.star_tracker.latency_s;
    let mut next_image = 0.0f64;
    let mut history: VecDeque<(f64, Q)> = VecDeque::new();
    let history_len = (latency / dt).ceil() as usize + 3;

    let mut logs = opts.log.then(Logs::default);
    let mut series: Series = Vec::new();
    let mut acc = Accumulator::default();
    let mut initialised_at = f64::NAN;
    let mut w_mean = att.w;
    let prec = astro::precession(epoch0.centuries());
    let sun_refresh = (1.0 / dt).round().max(1.0) as usize;
    let mut sun_dir = astro::sun_eci_with(&prec, &epoch0).normalize();
    let mut set: Vec<Measurement> = Vec::with_capacity(4);
    let mut vectors: Vec<VectorMeasurement> = Vec::with_capacity(3);
    let started = Instant::now();
    let gyro_noise_sd = (arw * arw / dt + rrw * rrw * dt / 12.0).sqrt();

    for k in 0..=n_steps {
        let t = k as f64 * dt;
        let epoch = epoch0.plus(t);
        // The Sun moves 0.04° an hour: evaluate the ephemeris once a simulated second.
        if k % sun_refresh == 0 {
            sun_dir = astro::sun_eci_with(&prec, &epoch).normalize();
        }
        let eclipse = astro::in_shadow(&orb.r, &sun_dir, orbit::RE);
        let mut gyro_meas = V3::zeros();
        if k > 0 {
            let env = Environment {
                r: orb.r,
                v: orb.v,
                sun: sun_dir,
                eclipse,
            };
            let tau = dynamics::torque(&sc.torques, &inertia, &att.q, &env);
            let (next, wm) = dynamics::step(&att, &inertia, &inertia_inv, &tau, dt);
            att = next;
            w_mean = wm;
            orb = orbit::step(&orb, dt);
            let b_next = gyro_bias + randn3(&mut rng_gyro) * (rrw * dt.sqrt());
            // Discrete gyro model (Crassidis & Junkins §7.2.1) with scale/misalignment.
            gyro_meas = gyro_sf * w_mean
                + (gyro_bias + b_next) * 0.5
                + randn3(&mut rng_gyro) * gyro_noise_sd;
            gyro_bias = b_next;
        }
        let a_true = dcm(&att.q);
        let b_truth = field::field_eci_with(sc.field.truth, &dipole, &orb.r, &epoch, &prec)
            .map_err(|e| SimError::Field(e.to_string()))?;
        let b_ref = if sc.field.flight == sc.field.truth {
            b_truth
        } else {
            field::field_eci_with(sc.field.flight, &dipole, &orb.r, &epoch, &prec)
                .map_err(|e| SimError::Field(e.to_string()))?
        };
        let mag_sensed =
            mag_sf * (a_true * b_truth) + mag_bias + randn3(&mut rng_mag) * sc.magnetometer.noise_t;
        {
            let mut f = feed.borrow_mut();
            f.inputs = AdisInputs {
                gyro_rad_s: gyro_meas.into(),
                mag_t: mag_sensed.into(),
                accel_m_s2: [0.0; 3],
                temperature_c: 25.0,
            };
            f.fresh = true;
        }
        let sample = imu
            .read_sample()
            .map_err(|e| SimError::Driver(format!("ADIS16405 burst: {e:?}")))?;
        history.push_back((t, att.q));
        while history.len() > history_len {
            history.pop_front();
        }

        set.clear();
        vectors.clear();
        let log_meas = |logs: &mut Option<Logs>, row: MeasRow| {
            if let Some(l) = logs.as_mut() {
                l.meas.push(row);
            }
        };
        if k > 0 {
            let g = sample.gyro_rad_s.map(f64::from);
            log_meas(
                &mut logs,
                MeasRow {
                    t,
                    sensor: "gyro",
                    m: [g[0], g[1], g[2], 0.0],
                    n: 3,
                    r: None,
                },
            );
        }
        // Magnetometer.
        if sc.magnetometer.enabled && k % mag_every == 0 {
            let bn = b_ref.norm();
            let v = VectorMeasurement {
                slot: 2,
                dir_sensor: sample.mag_t,
                ref_eci: f32v(&b_ref),
                t_us: us(t),
                sigma_rad: Some((sc.magnetometer.noise_t / bn) as f32),
            };
            vectors.push(v);
            let m = sample.mag_t.map(f64::from);
            log_meas(
                &mut logs,
                MeasRow {
                    t,
                    sensor: "mag",
                    m: [m[0], m[1], m[2], 0.0],
                    n: 3,
                    r: Some(b_ref.into()),
                },
            );
        }
        // Sun sensors.
        if sc.sun_sensors.enabled && k % sun_every == 0 {
            for i in 0..2 {
                let s_s = sun_mounts[i] * (a_true * sun_dir);
                let white = randn3(&mut rng_sun) * (sc.sun_sensors.white_deg * deg);
                let measured: V3 = sun_maps[i].apply(&s_s, (white.x, white.y));
                *scenes[i].borrow_mut() = SunScene {
                    sun_s: measured.into(),
                    eclipse,
                    temperature_c: 20.0,
                };
                let reading = suns[i]
                    .measure()
                    .map_err(|e| SimError::Driver(format!("SS-411 #{}: {e:?}", i + 1)))?;
                if reading.is_valid() {
                    vectors.push(VectorMeasurement {
                        slot: i as u8,
                        dir_sensor: reading.sun_s,
                        ref_eci: f32v(&sun_dir),
                        t_us: us(t),
                        sigma_rad: None,
                    });
                    let m = reading.sun_s.map(f64::from);
                    log_meas(
                        &mut logs,
                        MeasRow {
                            t,
                            sensor: if i == 0 { "sun1" } else { "sun2" },
                            m: [m[0], m[1], m[2], 0.0],
                            n: 3,
                            r: Some(sun_dir.into()),
                        },
                    );
                }
            }
        }
        // Star tracker: the image taken at `next_image` is delivered `latency` later.
        let mut star = None;
        let mut star_body = None;
        if sc.star_tracker.enabled && t + 1e-9 >= next_image + latency {
            let q_img = truth_at(&history, next_image).unwrap_or(att.q);
            // Noise in the tracker frame: A(q_meas) = A(δq(n)) C A(q_true).
            let q_tr = qmul(&q_mount, &q_img);
            let n = randn3(&mut rng_star).component_mul(&star_sigma);
            let noisy = qmul(&qexp(&n), &q_tr);
            *solution.borrow_mut() = Some(StarSolution {
                q: noisy.into(),
                rate_rad_s: att.w.into(),
                epoch_s: next_image,
                valid: true,
            });
            let result = tracker
                .read_result()
                .map_err(|e| SimError::Driver(format!("star tracker: {e:?}")))?;
            if let Some(a) = result.attitude {
                let m = a.q_eci_to_body.map(f64::from);
                log_meas(
                    &mut logs,
                    MeasRow {
                        t: result.epoch_s,
                        sensor: "star",
                        m,
                        n: 4,
                        r: None,
                    },
                );
                star = Some(StarMeasurement {
                    q_eci_to_tracker: a.q_eci_to_tracker,
                    t_us: us(result.epoch_s),
                });
                star_body = Some(a.q_eci_to_body);
            }
            next_image += star_period;
        }

        // The filter.
        if !filter.is_initialised() || filter.reinit_requested() {
            let first = !filter.is_initialised();
            if let Some(s) = star {
                filter
                    .init_from_star(&s, [0.0; 3])
                    .map_err(|e| SimError::Filter(format!("init: {e:?}")))?;
                if first {
                    initialised_at = t;
                }
            } else if let (Some(sun), Some(mag)) = (
                vectors.iter().find(|v| v.slot < 2),
                vectors.iter().find(|v| v.slot == 2),
            ) {
                let pair = [*sun, *mag];
                if filter.init_from_vectors(&pair, [0.0; 3]).is_ok() && first {
                    initialised_at = t;
                }
            }
            // Optionally start further off than the first fix: a random rotation of up to
            // `filter.initial_error_deg` about a uniformly random axis.
            if first && filter.is_initialised() && sc.filter.initial_error_deg > 0.0 {
                let axis = randn3(&mut rng_init).normalize();
                let angle =
                    rand::Rng::gen_range(&mut rng_init, 0.0..=sc.filter.initial_error_deg) * deg;
                if let Some(e) = filter.estimate() {
                    let q = qmul(
                        &qexp(&(axis * angle)),
                        &Q::from(e.q_eci_to_body.map(f64::from)),
                    );
                    filter
                        .init(
                            [q[0] as f32, q[1] as f32, q[2] as f32, q[3] as f32],
                            [0.0; 3],
                            e.t_us,
                        )
                        .map_err(|e| SimError::Filter(format!("init: {e:?}")))?;
                }
            }
        } else {
            if let (Some(l), Some(e)) = (logs.as_mut(), filter.estimate()) {
                residuals(
                    l,
                    t,
                    &e.q_eci_to_body,
                    &vectors,
                    star_body.as_ref(),
                    &sun_mounts,
                );
            }
            filter
                .propagate(sample.gyro_rad_s, us(t))
                .map_err(|e| SimError::Filter(format!("propagate at {t} s: {e:?}")))?;
            set.extend(vectors.iter().map(|v| Measurement::Vector(*v)));
            if let Some(s) = star {
                set.push(Measurement::Star(s));
            }
            let report = filter
                .update(&set)
                .map_err(|e| SimError::Filter(format!("update at {t} s: {e:?}")))?;
            acc.nis(&report);
        }

        let bias_eff = gyro_bias + (gyro_sf - M3::identity()) * w_mean;
        if let Some(l) = logs.as_mut() {
            l.truth.push(TruthRow {
                t,
                q: att.q,
                w: att.w,
                bias: bias_eff,
                r: orb.r,
            });
        }
        if let Some(e) = filter.estimate() {
            let err = att_error(&att.q, &Q::from(e.q_eci_to_body.map(f64::from)));
            let sig = [e.sigma[0], e.sigma[1], e.sigma[2]].map(f64::from);
            let p = filter.covariance().unwrap_or([[0.0; 6]; 6]);
            let bias_err = bias_eff - V3::from(e.gyro_bias_rad_s.map(f64::from));
            let in_series = opts.series_every > 0 && k % opts.series_every == 0;
            if logs.is_some() || in_series {
                let pa = M3::from_fn(|i, j| f64::from(p[i][j]));
                let nees_att = pa
                    .try_inverse()
                    .map_or(f64::NAN, |inv| (err.transpose() * inv * err)[(0, 0)]);
                let snap = Sample {
                    t,
                    err: err.into(),
                    sigma: sig,
                    nees_att,
                    bias_err: bias_err.into(),
                    bias_sigma: [e.sigma[3], e.sigma[4], e.sigma[5]].map(f64::from),
                    trace_p: (0..6).map(|i| f64::from(p[i][i])).sum(),
                };
                if in_series {
                    series.push(snap);
                }
                if let Some(l) = logs.as_mut() {
                    l.samples.push(snap);
                    l.est.push(EstRow {
                        t,
                        q: e.q_eci_to_body,
                        bias: e.gyro_bias_rad_s,
                        sigma: e.sigma,
                    });
                }
            }
            if t >= sc.metrics_from_s - 1e-9 {
                acc.add(&err, &bias_err, &sig, &p);
            }
        }
    }
    let wall = started.elapsed().as_secs_f64();
    let h = filter.health();
    let used = PerSensor {
        star: h.star.fused,
        sun1: h.vector[0].fused,
        sun2: h.vector[1].fused,
        mag: h.vector[2].fused,
    };
    let gated = PerSensor {
        star: h.star.gated,
        sun1: h.vector[0].gated,
        sun2: h.vector[1].gated,
        mag: h.vector[2].gated,
    };
    let mut mounting = std::collections::BTreeMap::new();
    for (i, m) in sun_mounts.iter().enumerate() {
        mounting.insert(
            format!("sun{}", i + 1),
            Mounting {
                dcm_body_to_sensor: rows(m),
            },
        );
    }
    let summary = Summary {
        scenario: sc.name.clone(),
        seed,
        epoch_utc: sc.epoch_utc.clone(),
        field_model: sc.field.truth.name().into(),
        flight_field_model: sc.field.flight.name().into(),
        mounting,
        duration_s: n_steps as f64 * dt,
        metrics_from_s: sc.metrics_from_s,
        rms_deg: acc.rms(&acc.err2).map(f64::to_degrees),
        thesis_rms_deg: thesis_rms_deg(&sc.name),
        max_error_deg: acc.max_err.to_degrees(),
        bias_rms_deg_s: acc.rms(&acc.bias2).map(f64::to_degrees),
        sigma_rms_deg: acc.rms(&acc.sig2).map(f64::to_degrees),
        in_3sigma: acc.in3.map(|c| {
            if acc.n > 0 {
                c as f64 / acc.n as f64
            } else {
                0.0
            }
        }),
        nees_mean: if acc.n > 0 {
            acc.nees / acc.n as f64
        } else {
            f64::NAN
        },
        nees_axis_mean: acc.nes.map(|x| {
            if acc.n > 0 {
                x / acc.n as f64
            } else {
                f64::NAN
            }
        }),
        nis_mean: acc.nis_mean(),
        used,
        gated,
        initialised_at_s: initialised_at,
        wall_s: wall,
        speed_factor: n_steps as f64 * dt / wall,
    };
    Ok(RunResult {
        summary,
        logs,
        series,
    })
}

/// Log the angle between each measurement and its prediction from the estimate `q`
/// before the update, degrees.
fn residuals(
    l: &mut Logs,
    t: f64,
    q: &[f32; 4],
    vectors: &[VectorMeasurement],
    star_body: Option<&[f32; 4]>,
    mounts: &[M3; 2],
) {
    let qe = Q::from(q.map(f64::from));
    let a = dcm(&qe);
    for v in vectors {
        let b = V3::from(v.dir_sensor.map(f64::from)).normalize();
        let r = V3::from(v.ref_eci.map(f64::from)).normalize();
        let (m, name) = match v.slot {
            0 => (mounts[0], "sun1"),
            1 => (mounts[1], "sun2"),
            _ => (M3::identity(), "mag"),
        };
        l.residuals.push((
            t,
            name,
            b.dot(&(m * a * r)).clamp(-1.0, 1.0).acos().to_degrees(),
        ));
    }
    if let Some(s) = star_body {
        let qm = Q::from(s.map(f64::from));
        l.residuals
            .push((t, "star", att_error(&qm, &qe).norm().to_degrees()));
    }
}

/// The true attitude at `t` from the recent history (slerp between steps).
fn truth_at(history: &VecDeque<(f64, Q)>, t: f64) -> Option<Q> {
    let mut prev: Option<&(f64, Q)> = None;
    for h in history {
        if (h.0 - t).abs() < 1e-9 {
            return Some(h.1);
        }
        if h.0 > t {
            let p = prev?;
            return Some(slerp(&p.1, &h.1, (t - p.0) / (h.0 - p.0)));
        }
        prev = Some(h);
    }
    None
}

#[derive(Default)]
struct Accumulator {
    n: usize,
    err2: [f64; 3],
    bias2: [f64; 3],
    sig2: [f64; 3],
    in3: [usize; 3],
    nes: [f64; 3],
    nees: f64,
    max_err: f64,
    nis_sum: [f64; 4],
    nis_n: [u32; 4],
}

impl Accumulator {
    fn add(&mut self, err: &V3, bias_err: &V3, sig: &[f64; 3], p: &[[f32; 6]; 6]) {
        self.n += 1;
        for i in 0..3 {
            self.err2[i] += err[i] * err[i];
            self.bias2[i] += bias_err[i] * bias_err[i];
            self.sig2[i] += sig[i] * sig[i];
            self.nes[i] += (err[i] / sig[i]).powi(2);
            if err[i].abs() <= 3.0 * sig[i] {
                self.in3[i] += 1;
            }
        }
        self.max_err = self.max_err.max(err.norm());
        let pm = nalgebra::Matrix6::<f64>::from_fn(|i, j| f64::from(p[i][j]));
        let dx = nalgebra::Vector6::new(err.x, err.y, err.z, bias_err.x, bias_err.y, bias_err.z);
        if let Some(inv) = pm.try_inverse() {
            self.nees += (dx.transpose() * inv * dx)[(0, 0)];
        }
    }

    fn rms(&self, s: &[f64; 3]) -> [f64; 3] {
        s.map(|x| {
            if self.n > 0 {
                (x / self.n as f64).sqrt()
            } else {
                f64::NAN
            }
        })
    }

    /// Collect the NIS of every fused measurement of a set.
    fn nis(&mut self, report: &UpdateReport) {
        for s in report.statuses().iter().filter(|s| s.is_fused()) {
            let i = match s.sensor {
                SensorId::Star => 0,
                SensorId::Vector(slot) => 1 + usize::from(slot).min(2),
            };
            self.nis_sum[i] += f64::from(s.nis);
            self.nis_n[i] += 1;
        }
    }

    fn nis_mean(&self) -> PerSensor<f64> {
        let m = |i: usize| {
            if self.nis_n[i] > 0 {
                self.nis_sum[i] / f64::from(self.nis_n[i])
            } else {
                f64::NAN
            }
        };
        PerSensor {
            star: m(0),
            sun1: m(1),
            sun2: m(2),
            mag: m(3),
        }
    }
}
