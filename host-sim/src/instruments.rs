//! The sensor models: each instrument's own errors (drawn once per run from the
//! scenario's figures) applied to the truth, delivered to the wire-level devices the
//! drivers talk to. One random stream per source, so changing one sensor's model does
//! not move another's noise.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

use rand::rngs::StdRng;

use crate::noise::{
    GaussMarkov, SpatialError, Stream, randn3, rng_for, scale_misalignment, uniform3,
};
use crate::scenario::Scenario;
use crate::scenario::faults::Fault;
use crate::scenario::mounting::{star_mount, sun_mount};
use crate::truth::math::{M3, Q, V3, dcm, dcm_to_q, qexp, qmul, slerp};
use crate::wire::ProtocolLog;
use crate::wire::adis::{AdisDevice, AdisFeed, AdisInputs};
use crate::wire::gps::bestxyz_frame;
use crate::wire::ss411::{Ss411Device, SunErrors, SunScene};
use crate::wire::star::{StarDevice, StarSolution};
use crate::world::World;

fn inside(t: f64, intervals: &[[f64; 2]]) -> bool {
    intervals.iter().any(|[a, b]| t >= *a && t < *b)
}

/// The devices' shared inputs, and what the spacecraft would need them for.
#[derive(Debug)]
pub struct Instruments {
    feed: Rc<RefCell<AdisFeed>>,
    scenes: [Rc<RefCell<SunScene>>; 2],
    solution: Rc<RefCell<Option<StarSolution>>>,
    /// Gyro bias now, rad/s.
    pub gyro_bias: V3,
    /// Gyro scale factor and misalignment.
    pub gyro_sf: M3,
    /// Magnetometer scale factor and misalignment.
    pub mag_sf: M3,
    /// Magnetometer bias, T.
    pub mag_bias: V3,
    /// Body → sun-sensor mountings.
    pub sun_mounts: [M3; 2],
    /// Body → star-tracker mounting.
    pub star_mount: M3,
    /// Body → magnetometer axes (identity when mounted as configured).
    pub mag_mount: M3,
    /// The mounting knowledge errors drawn for this run: rotation vectors, rad, of the
    /// true mounting from the configured one in the sensor frame (sun 1, sun 2, star
    /// tracker, magnetometer).
    pub mount_errors: [V3; 4],
    rrw: f64,
    gyro_sd: f64,
    /// The bias-instability process (rad/s) and its random stream.
    bias_gm: GaussMarkov,
    rng_gm: StdRng,
    mag_noise_t: f64,
    /// The external field perturbation (ECI, T) and its random stream.
    field_ext: GaussMarkov,
    rng_ext: StdRng,
    /// The on-board field model's error against the field flown (external part
    /// included), accumulated per step: Σ|ΔB|², the count, the largest |ΔB|, T.
    pub field_error: (f64, u64, f64),
    /// With albedo on: the angle between the light's centroid and the Sun for the
    /// sensor samples with the Sun in view: Σ angle², count, largest, rad.
    pub albedo_error: (f64, u64, f64),
    /// Per sun sensor: when the Earth light is next worked out, and its last value.
    albedo_cache: [(f64, crate::truth::albedo::EarthLight); 2],
    star_sigma: V3,
    q_mount: Q,
    star_period: f64,
    latency: f64,
    next_image: f64,
    images: u32,
    /// The tracker's body-rate limit and reacquisition.
    star_lock: RateLock,
    /// Images the tracker could not solve because the body turned too fast.
    pub star_rate_lost: u64,
    history: VecDeque<(f64, Q)>,
    history_len: usize,
    rng_gyro: StdRng,
    rng_mag: StdRng,
    rng_star: StdRng,
    rng_gps: StdRng,
    gps_next_s: f64,
    gps_receiver: Rc<RefCell<crate::wire::gps::Receiver>>,
    sc: Scenario,
    /// The last gyro output (rad/s), for the measurement log.
    pub last_gyro: V3,
    /// The scenario flown.
    pub scenario: Scenario,
    /// The tracker's latest image gave a valid solution (for `truth.csv`).
    pub star_valid: bool,
    /// Simulation time for the bus faults, s.
    clock: Rc<std::cell::Cell<f64>>,
    /// Fault state: the one-shot faults (gyro bias steps, IMU resets) already
    /// triggered, each stuck axis's held value, the last spike period seen, the
    /// attitude a stuck tracker repeats.
    triggered: Vec<bool>,
    stuck_mag: Vec<Option<f64>>,
    last_spike: Vec<i64>,
    stuck_q: Option<[f64; 4]>,
    rng_fault: StdRng,
    /// The sensors' clock jitter (realism options).
    rng_clock: StdRng,
    /// The last sample interval's end offset (jitter), s.
    jitter_prev_s: f64,
    /// Internal-sampling gyro model: the true rate at the last step's end (rad/s),
    /// the time of the next internal sample (s), and the latest internal samples,
    /// newest first.
    internal_w_prev: V3,
    internal_next_s: f64,
    internal: VecDeque<V3>,
    /// What the device models saw that a correct driver never sends.
    pub protocol: ProtocolLog,
}

/// The ADIS16405's internal sample rate at SMPL_PRD's power-on value 0x0001:
/// 1/(0.61035 ms × 2), SPS (datasheet; docs/sensors.md).
pub const ADIS_INTERNAL_SPS: f64 = 819.2;
/// Most taps per Bartlett stage (B = 7).
const ADIS_MAX_TAPS: usize = 128;

/// The devices built for a run.
#[derive(Debug)]
pub struct DeviceSet {
    /// The ADIS16405.
    pub imu: AdisDevice,
    /// The two SS-411s.
    pub suns: [Ss411Device; 2],
    /// The star tracker.
    pub star: StarDevice,
    /// Bus faults for the NSP bus, if the scenario has any.
    pub bus_noise: Option<crate::wire::nsp::BusNoise>,
    /// The run's protocol log, for the bus model.
    pub protocol: ProtocolLog,
    /// The GPS receiver's COM1 configuration (factory or configured, `gps.factory_state`).
    pub gps_receiver: Rc<RefCell<crate::wire::gps::Receiver>>,
}

impl Instruments {
    /// Draw the instruments' errors for seed `seed` and build their devices.
    pub fn new(sc: &Scenario, seed: u64, world: &World) -> (Instruments, DeviceSet) {
        let mut rng_draw = rng_for(seed, Stream::InstrumentDraw);
        let deg = std::f64::consts::PI / 180.0;
        let gyro_bias = uniform3(&mut rng_draw, sc.gyro.initial_bias_deg_s * deg);
        let gyro_sf = scale_misalignment(&mut rng_draw, sc.gyro.scale_factor, sc.gyro.misalignment);
        let mag_sf = scale_misalignment(
            &mut rng_draw,
            sc.magnetometer.scale_factor,
            sc.magnetometer.misalignment,
        );
        let mag_bias = uniform3(&mut rng_draw, sc.magnetometer.bias_t);
        let maps = [
            SpatialError::draw(&mut rng_draw, sc.sun_sensors.spatial_rms_deg * deg),
            SpatialError::draw(&mut rng_draw, sc.sun_sensors.spatial_rms_deg * deg),
        ];
        let dt = sc.step_s;
        let (arw, rrw) = (sc.gyro.arw_deg_sqrt_s * deg, sc.gyro.rrw_deg_s_sqrt_s * deg);
        let feed = Rc::new(RefCell::new(AdisFeed::default()));
        let scenes = [
            Rc::new(RefCell::new(SunScene::default())),
            Rc::new(RefCell::new(SunScene::default())),
        ];
        let solution = Rc::new(RefCell::new(None::<StarSolution>));
        let mounted = Mounted::draw(sc, seed);
        let mut rng_gm = rng_for(seed, Stream::GaussMarkov);
        let mut rng_ext = rng_for(seed, Stream::ExternalField);
        let clock = Rc::new(std::cell::Cell::new(world.t));
        let protocol = ProtocolLog::default();
        let gps_receiver = Rc::new(RefCell::new(if sc.gps.factory_state {
            crate::wire::gps::Receiver::factory()
        } else {
            crate::wire::gps::Receiver::configured()
        }));
        let devices = device_set(
            sc,
            seed,
            maps,
            DeviceLinks {
                feed: &feed,
                scenes: &scenes,
                solution: &solution,
                clock: &clock,
                protocol: &protocol,
                gps_receiver: &gps_receiver,
            },
        );
        let latency = sc.star_tracker.latency_s;
        let mut inst = Instruments {
            feed,
            scenes,
            solution,
            gyro_bias,
            gyro_sf,
            mag_sf,
            mag_bias,
            sun_mounts: mounted.sun,
            star_mount: mounted.star,
            mag_mount: mounted.mag,
            mount_errors: mounted.errors,
            rrw,
            gyro_sd: (arw * arw / dt + rrw * rrw * dt / 12.0).sqrt(),
            internal_w_prev: world.att.w,
            internal_next_s: world.t,
            internal: VecDeque::with_capacity(2 * ADIS_MAX_TAPS),
            bias_gm: GaussMarkov::new(
                &mut rng_gm,
                sc.gyro.bias_instability_deg_s * deg,
                sc.gyro.bias_instability_tau_s,
                dt,
            ),
            rng_gm,
            mag_noise_t: sc.magnetometer.noise_t,
            field_ext: GaussMarkov::new(
                &mut rng_ext,
                sc.field.external_sigma_t,
                sc.field.external_tau_s,
                dt,
            ),
            rng_ext,
            field_error: (0.0, 0, 0.0),
            albedo_error: (0.0, 0, 0.0),
            albedo_cache: [(
                f64::NEG_INFINITY,
                crate::truth::albedo::EarthLight::default(),
            ); 2],
            star_sigma: V3::new(
                sc.star_tracker.accuracy_arcsec_3sigma,
                sc.star_tracker.accuracy_arcsec_3sigma,
                sc.star_tracker.roll_arcsec_3sigma,
            ) * (deg / 3.0 / 3600.0),
            q_mount: dcm_to_q(&mounted.star),
            star_period: 1.0 / sc.star_tracker.rate_hz,
            latency,
            next_image: 0.0,
            images: 0,
            star_lock: RateLock::of(&sc.star_tracker),
            star_rate_lost: 0,
            history: VecDeque::new(),
            history_len: (latency / dt).ceil() as usize + 3,
            rng_gyro: rng_for(seed, Stream::Gyro),
            rng_mag: rng_for(seed, Stream::Magnetometer),
            rng_star: rng_for(seed, Stream::StarTracker),
            rng_gps: rng_for(seed, Stream::Gps),
            gps_next_s: world.gps_s().ceil(),
            gps_receiver: gps_receiver.clone(),
            sc: sc.clone(),
            last_gyro: V3::zeros(),
            star_valid: false,
            scenario: sc.clone(),
            clock,
            triggered: vec![false; sc.faults.len()],
            stuck_mag: vec![None; sc.faults.len()],
            last_spike: vec![-1; sc.faults.len()],
            stuck_q: None,
            rng_fault: rng_for(seed, Stream::Faults),
            rng_clock: rng_for(seed, Stream::Clock),
            jitter_prev_s: 0.0,
            protocol,
        };
        inst.observe(world, false);
        (inst, devices)
    }

    /// Whether the tracker's latest image gave a valid solution (false when it is
    /// not fitted).
    pub fn star_tracker_valid(&self) -> bool {
        self.sc.star_tracker.enabled && self.star_valid
    }

    /// Whether the Sun is inside sun sensor `i`'s field of view and not eclipsed.
    pub fn sun_visible(&self, world: &World, i: usize) -> bool {
        let s = self.sun_mounts[i] * (dcm(&world.att.q) * world.sun_eci);
        !world.eclipse && s.z >= self.sc.sun_sensors.fov_deg.to_radians().cos()
    }

    /// The effective gyro bias now: bias plus the scale/misalignment error times the
    /// mean rate, rad/s.
    pub fn effective_bias(&self, world: &World) -> V3 {
        self.gyro_bias + self.bias_gm.x + (self.gyro_sf - M3::identity()) * world.w_mean
    }

    /// The gyro bias as the flight filter models it, rad/s. With the filter carrying
    /// the scale and misalignment terms (`filter.gyro_calibration`), which then model
    /// the rest, the additive bias alone. Otherwise the bias `β` its rate model
    /// `ω = (I − N̂)(ω̃ − β)` needs, with `N̂` the fixed correction it applies
    /// (`correction`, a ground calibration; zero without one): from `ω̃ = G ω + b`,
    /// `β = b + (G − (I − N̂)⁻¹) ω`, at the step's mean rate.
    pub fn filter_bias(&self, world: &World, correction: Option<&M3>) -> V3 {
        let bias = self.gyro_bias + self.bias_gm.x;
        if self.sc.filter.gyro_calibration != crate::scenario::GyroCalMode::Off {
            return bias;
        }
        let Some(n) = correction else {
            return self.effective_bias(world);
        };
        // A correction the flight software accepted is within 5 % and 0.01 rad per term,
        // so I − N̂ is invertible.
        let g_seen = (M3::identity() - n)
            .try_inverse()
            .unwrap_or_else(M3::identity);
        bias + (self.gyro_sf - g_seen) * world.w_mean
    }

    /// Present the world at its current time to every device: the IMU's next sample
    /// (gyro over the last step when `stepped`), the sun sensors' view, and any star
    /// solution whose delivery time has come.
    pub fn observe(&mut self, world: &World, stepped: bool) {
        let t = world.t;
        self.clock.set(t);
        self.apply_bias_steps(t);
        let imu = self.imu_faults(t);
        let gyro = self.gyro_sample(world, stepped, &imu);
        self.last_gyro = gyro;
        let a = dcm(&world.att.q);
        let mag = self.magnetometer_sample(world, stepped, &a);
        self.feed_imu(gyro, mag, &imu);
        let sky = Sky::seen(world, &a);
        for i in 0..2 {
            self.sun_sensor_scene(i, world, &sky);
        }
        self.history.push_back((world.t, world.att.q));
        while self.history.len() > self.history_len {
            self.history.pop_front();
        }
        self.star_tracker_image(world, &sky);
    }

    /// Gyro bias steps whose time has come (each once).
    fn apply_bias_steps(&mut self, t: f64) {
        let deg = std::f64::consts::PI / 180.0;
        for (i, f) in self.sc.faults.iter().enumerate() {
            if let Fault::GyroBiasStep {
                start_s,
                step_deg_s,
                ..
            } = f
                && t >= *start_s
                && !self.triggered[i]
            {
                self.gyro_bias += V3::from(*step_deg_s) * deg;
                self.triggered[i] = true;
            }
        }
    }

    /// The gyro's sample over the step just ended (zero before the first step).
    fn gyro_sample(&mut self, world: &World, stepped: bool, imu: &ImuFaults) -> V3 {
        let dt = self.sc.step_s;
        let mut gyro = V3::zeros();
        if stepped {
            let b_next = self.gyro_bias + randn3(&mut self.rng_gyro) * (self.rrw * dt.sqrt());
            // Discrete gyro model (Crassidis & Junkins §7.2.1) with scale/misalignment;
            // with jitter the sample covers (t − dt + j₋, t + j] of a rate held over the
            // step.
            let stretch = (dt + imu.jitter_s - self.jitter_prev_s) / dt;
            self.jitter_prev_s = imu.jitter_s;
            let gm = if self.sc.gyro.bias_instability_deg_s > 0.0 {
                self.bias_gm.step(&mut self.rng_gm)
            } else {
                V3::zeros()
            };
            let bias = (self.gyro_bias + b_next) * 0.5 + gm;
            gyro = if self.sc.gyro.internal_sampling {
                let (taps, sps) = {
                    let f = self.feed.borrow();
                    (f.taps_log2, f.internal_sps)
                };
                self.internal_samples(world, bias, taps, sps)
            } else {
                self.gyro_sf * world.w_mean * stretch
                    + bias
                    + randn3(&mut self.rng_gyro) * self.gyro_sd
            };
            self.gyro_bias = b_next;
        }
        gyro
    }

    /// The magnetometer's reading in body axes, T, with its faults; the on-board
    /// model's error against the field flown is accumulated.
    fn magnetometer_sample(&mut self, world: &World, stepped: bool, a: &M3) -> V3 {
        let t = world.t;
        let b_true = if self.sc.field.external_sigma_t > 0.0 {
            if stepped {
                self.field_ext.step(&mut self.rng_ext);
            }
            world.b_eci + self.field_ext.x
        } else {
            world.b_eci
        };
        let db = (b_true - world.b_flight_eci).norm();
        self.field_error.0 += db * db;
        self.field_error.1 += 1;
        self.field_error.2 = self.field_error.2.max(db);
        let mut mag = self.mag_sf * (self.mag_mount * *a * b_true)
            + self.mag_bias
            + randn3(&mut self.rng_mag) * self.mag_noise_t;
        self.mag_faults(t, &mut mag);
        mag
    }

    /// Hand the IMU device its next sample and its fault state.
    fn feed_imu(&mut self, gyro: V3, mag: V3, imu: &ImuFaults) {
        let mut f = self.feed.borrow_mut();
        if !imu.missed {
            f.inputs = AdisInputs {
                gyro_rad_s: gyro.into(),
                mag_t: mag.into(),
                accel_m_s2: [0.0; 3],
                temperature_c: 25.0,
            };
            f.fresh = true;
        }
        f.reset |= imu.reset;
        f.silent = imu.silent;
        f.spi_ber = imu.spi_ber;
        f.saturate_deg_s = imu.saturate_deg_s;
        f.gyro_failed = imu.gyro_failed;
    }

    /// What sun sensor `i` sees: the Sun, the Earth's light, its faults.
    fn sun_sensor_scene(&mut self, i: usize, world: &World, sky: &Sky) {
        let t = world.t;
        let r = world.orbit.r;
        let Sky {
            s_body,
            nadir_body,
            earth_radius_rad,
        } = *sky;
        let on = |f: &Fault| match f {
            Fault::SunDead { sensor, .. } => usize::from(*sensor) == i && f.active(t),
            _ => false,
        };
        let blind = |f: &Fault| match f {
            Fault::SunBlind { sensor, .. } => usize::from(*sensor) == i && f.active(t),
            _ => false,
        };
        let mut sun_s = self.sun_mounts[i] * s_body;
        let mut eclipse = world.eclipse;
        let albedo = self
            .sc
            .faults
            .iter()
            .filter(|f| f.active(t))
            .filter_map(|f| match f {
                Fault::SunAlbedo { sensor, ratio, .. } if usize::from(*sensor) == i => Some(*ratio),
                _ => None,
            })
            .fold(0.0, f64::max);
        if albedo > 0.0 {
            // The false source: the point of the Earth's disc nearest the
            // boresight (the boresight itself when it looks at the Earth).
            let e = self.sun_mounts[i] * nadir_body;
            let theta = e.z.clamp(-1.0, 1.0).acos();
            let axis = e.cross(&V3::z());
            let p = if axis.norm() < 1e-12 {
                e
            } else {
                let k = axis.normalize();
                let a = theta.min(earth_radius_rad);
                e * a.cos() + k.cross(&e) * a.sin() + k * k.dot(&e) * (1.0 - a.cos())
            };
            let cos_fov = self.sc.sun_sensors.fov_deg.to_radians().cos();
            if p.z >= cos_fov {
                let sun_w = if !eclipse && sun_s.z >= cos_fov {
                    1.0
                } else {
                    0.0
                };
                sun_s = (sun_s * sun_w + p * albedo).normalize();
                eclipse = false;
            }
        }
        let rho = self.sc.sun_sensors.albedo;
        if rho > 0.0 {
            let cos_fov = self.sc.sun_sensors.fov_deg.to_radians().cos();
            let true_sun = self.sun_mounts[i] * s_body;
            // The Earth's light changes with the orbit and attitude, slowly: it is
            // worked out again once per sensor sample period (0.2 s at 5 Hz, when
            // the orbit moves 0.013°), the Sun's own direction every step.
            if t + 1e-9 >= self.albedo_cache[i].0 {
                self.albedo_cache[i] = (
                    t + 1.0 / self.sc.sun_sensors.rate_hz.max(1e-3),
                    crate::truth::albedo::earth_light(
                        &(self.sun_mounts[i] * nadir_body),
                        r.norm() / crate::truth::orbit::RE,
                        &true_sun,
                        cos_fov,
                        rho,
                    ),
                );
            }
            let light = self.albedo_cache[i].1;
            let sun_w = if !world.eclipse && true_sun.z >= cos_fov {
                true_sun.z
            } else {
                0.0
            };
            let v = true_sun * sun_w + light.vector;
            if sun_w + light.irradiance >= self.sc.sun_sensors.detect_fraction {
                let apparent = v.normalize();
                if sun_w > 0.0 {
                    let e = apparent.dot(&true_sun).clamp(-1.0, 1.0).acos();
                    self.albedo_error.0 += e * e;
                    self.albedo_error.1 += 1;
                    self.albedo_error.2 = self.albedo_error.2.max(e);
                }
                // The combined light: a reading even in eclipse.
                sun_s = (sun_s * sun_w + light.vector).normalize();
                eclipse = false;
            } else {
                eclipse = true;
            }
        }
        *self.scenes[i].borrow_mut() = SunScene {
            dead: self.sc.faults.iter().any(on),
            blind: self.sc.faults.iter().any(blind),
            sun_s: sun_s.into(),
            eclipse,
            temperature_c: 20.0,
        };
    }

    /// The star tracker's next solution, when its image is due (delivered `latency`
    /// after it was taken), with its faults.
    fn star_tracker_image(&mut self, world: &World, sky: &Sky) {
        let deg = std::f64::consts::PI / 180.0;
        let Sky {
            s_body,
            nadir_body,
            earth_radius_rad,
        } = *sky;
        if self.sc.star_tracker.enabled && world.t + 1e-9 >= self.next_image + self.latency {
            let q_img = truth_at(&self.history, self.next_image).unwrap_or(world.att.q);
            // Noise in the tracker frame: A(q_meas) = A(δq(n)) C A(q_true).
            let q_tr = qmul(&self.q_mount, &q_img);
            let n = randn3(&mut self.rng_star).component_mul(&self.star_sigma);
            let mut noisy = qmul(&qexp(&n), &q_tr);
            let img = self.next_image;
            let locked = self.star_lock.solves(img, world.att.w.norm());
            if !locked {
                self.star_rate_lost += 1;
            }
            let active =
                |k: &dyn Fn(&Fault) -> bool| self.sc.faults.iter().any(|f| k(f) && f.active(img));
            let outage = active(&|f| matches!(f, Fault::StarOutage { .. }));
            let boresight = self.star_mount.transpose() * V3::z();
            let angle = |v: &V3| boresight.dot(v).clamp(-1.0, 1.0).acos();
            let excluded = active(&|f| match f {
                Fault::StarExclusion {
                    sun_deg,
                    earth_limb_deg,
                    ..
                } => {
                    angle(&s_body) < sun_deg * deg
                        || angle(&nadir_body) < earth_radius_rad + earth_limb_deg * deg
                }
                _ => false,
            });
            let invalid =
                excluded || !locked || active(&|f| matches!(f, Fault::StarInvalid { .. }));
            let stuck = active(&|f| matches!(f, Fault::StarStuck { .. }));
            let mut epoch = img;
            for f in self.sc.faults.iter().filter(|f| f.active(img)) {
                match f {
                    Fault::StarOutlier { angle_deg, .. } => {
                        let axis = randn3(&mut self.rng_fault).normalize();
                        noisy = qmul(&qexp(&(axis * (angle_deg * deg))), &noisy);
                    }
                    Fault::StarTimeOffset { offset_s, .. } => epoch += offset_s,
                    _ => {}
                }
            }
            epoch += self.sc.star_tracker.clock_offset_s;
            if self.sc.star_tracker.clock_jitter_s > 0.0 {
                let j: f64 = rand_distr::Distribution::sample(
                    &rand_distr::StandardNormal,
                    &mut self.rng_clock,
                );
                epoch += j * self.sc.star_tracker.clock_jitter_s;
            }
            if stuck {
                noisy = Q::from(*self.stuck_q.get_or_insert(noisy.into()));
            } else {
                self.stuck_q = Some(noisy.into());
            }
            self.star_valid = false;
            if !outage {
                let valid = !invalid && !inside(img, &self.sc.star_tracker.outages);
                self.star_valid = valid;
                *self.solution.borrow_mut() = Some(StarSolution {
                    q: noisy.into(),
                    rate_rad_s: world.att.w.into(),
                    epoch_s: epoch,
                    valid,
                    sequence: self.images,
                });
                self.images = self.images.wrapping_add(1);
            }
            self.next_image += self.star_period;
        }
    }

    /// The ADIS16405's internal samples over the step just ended (at `sps`, the rate
    /// SMPL_PRD sets; the true rate interpolated linearly across the step,
    /// scale/misalignment and `bias` applied, white noise of the ARW density as if each
    /// sample averaged its own interval), and the Bartlett filter's output now:
    /// two cascaded N = 2^`taps_log2`-sample averages, i.e. triangular weights
    /// (N − |k − (N−1)|)/N² on the 2N − 1 newest samples.
    fn internal_samples(&mut self, world: &World, bias: V3, taps_log2: u8, sps: f64) -> V3 {
        let dt = self.sc.step_s;
        let t0 = world.t - dt;
        let sps = if sps.is_finite() && sps > 0.0 {
            sps
        } else {
            ADIS_INTERNAL_SPS
        };
        let sd = self.sc.gyro.arw_deg_sqrt_s.to_radians() * sps.sqrt();
        while self.internal_next_s <= world.t + 1e-12 {
            let f = ((self.internal_next_s - t0) / dt).clamp(0.0, 1.0);
            let w = self.internal_w_prev * (1.0 - f) + world.att.w * f;
            let x = self.gyro_sf * w + bias + randn3(&mut self.rng_gyro) * sd;
            self.internal.push_front(x);
            self.internal.truncate(2 * ADIS_MAX_TAPS);
            self.internal_next_s += 1.0 / sps;
        }
        self.internal_w_prev = world.att.w;
        let n = 1usize << taps_log2.min(7);
        let mut out = V3::zeros();
        let mut total = 0.0;
        for (k, x) in self.internal.iter().take(2 * n - 1).enumerate() {
            let wgt = (n as f64 - (k as f64 - (n as f64 - 1.0)).abs()) / (n * n) as f64;
            out += x * wgt;
            total += wgt;
        }
        // Until the filter has filled (the first few milliseconds), the weights seen.
        if total > 0.0 { out / total } else { out }
    }

    /// The IMU faults at `t`: a reset starting now, the device silent, a missed
    /// sample, the interval's jitter, the gyro's clip level, the MISO bit-error rate,
    /// the gyros failed.
    fn imu_faults(&mut self, t: f64) -> ImuFaults {
        let mut out = ImuFaults::default();
        if self.sc.gyro.sample_jitter_s > 0.0 {
            let j: f64 =
                rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut self.rng_clock);
            out.jitter_s = j.clamp(-3.0, 3.0) * self.sc.gyro.sample_jitter_s;
        }
        for (i, f) in self.sc.faults.iter().enumerate() {
            if let Fault::ImuReset { start_s, .. } = f
                && t >= *start_s
                && !self.triggered[i]
            {
                self.triggered[i] = true;
                out.reset = true;
            }
            if !f.active(t) {
                continue;
            }
            match *f {
                Fault::ImuReset { .. } => out.silent = true,
                Fault::ImuMissedReady { probability, .. } => {
                    out.missed |= rand::Rng::gen_bool(&mut self.rng_fault, probability);
                }
                Fault::ImuJitter { sigma_s, .. } => {
                    let j: f64 = rand_distr::Distribution::sample(
                        &rand_distr::StandardNormal,
                        &mut self.rng_fault,
                    );
                    out.jitter_s = j.clamp(-3.0, 3.0) * sigma_s;
                }
                Fault::GyroSaturation { limit_deg_s, .. } => {
                    out.saturate_deg_s = Some(
                        out.saturate_deg_s
                            .map_or(limit_deg_s, |l| l.min(limit_deg_s)),
                    );
                }
                Fault::SpiBitFlips { ber, .. } => out.spi_ber = out.spi_ber.max(ber),
                Fault::GyroFailed { .. } => out.gyro_failed = true,
                _ => {}
            }
        }
        out
    }

    /// The magnetometer faults active at `t`, applied to the reading `mag` (T, body).
    fn mag_faults(&mut self, t: f64, mag: &mut V3) {
        for (i, f) in self.sc.faults.iter().enumerate() {
            if !f.active(t) {
                if matches!(f, Fault::MagStuckAxis { .. }) {
                    self.stuck_mag[i] = None;
                }
                continue;
            }
            match *f {
                Fault::MagTorquer {
                    start_s,
                    offset_t,
                    on_s,
                    period_s,
                    ..
                } if (t - start_s).rem_euclid(period_s) < on_s => {
                    *mag += V3::from(offset_t);
                }
                Fault::MagSpike {
                    start_s,
                    magnitude_t,
                    every_s,
                    ..
                } => {
                    let k = ((t - start_s) / every_s).floor() as i64;
                    if k != self.last_spike[i] {
                        self.last_spike[i] = k;
                        let axis = rand::Rng::gen_range(&mut self.rng_fault, 0..3);
                        mag[axis] += magnitude_t;
                    }
                }
                Fault::MagStuckAxis { axis, .. } => {
                    let a = usize::from(axis);
                    mag[a] = *self.stuck_mag[i].get_or_insert(mag[a]);
                }
                _ => {}
            }
        }
    }

    /// The GPS receiver's output for this step: a BESTXYZB frame when a whole GPS
    /// second has been reached (the receiver's solution time), none in an outage.
    pub fn gps_bytes(&mut self, world: &World) -> Option<Vec<u8>> {
        if !self.sc.gps.enabled || world.gps_s() + 1e-9 < self.gps_next_s {
            return None;
        }
        let at = world.gps_s();
        self.gps_next_s = at.floor() + 1.0;
        // Only a receiver told to log sends BESTXYZB.
        if inside(world.t, &self.sc.gps.outages) || !self.gps_receiver.borrow().logging {
            return None;
        }
        let (r, v) = world.ecef_state();
        let r = r + randn3(&mut self.rng_gps) * self.sc.gps.position_sigma_m;
        let v = v + randn3(&mut self.rng_gps) * self.sc.gps.velocity_sigma_m_s;
        Some(bestxyz_frame(
            r.into(),
            v.into(),
            self.sc.gps.position_sigma_m as f32,
            self.sc.gps.velocity_sigma_m_s as f32,
            at,
        ))
    }

    /// The ground's orbit determination at the current time: the true ECI state with
    /// the scenario's uplink errors.
    pub fn ground_state_vector(&mut self, world: &World) -> ([f64; 3], [f64; 3]) {
        let r = world.orbit.r + randn3(&mut self.rng_gps) * self.sc.ground.state_vector_sigma_m;
        let v = world.orbit.v + randn3(&mut self.rng_gps) * self.sc.ground.state_vector_sigma_m_s;
        (r.into(), v.into())
    }
}

/// The sensors' mountings as flown: the nominal ones turned by drawn knowledge errors.
struct Mounted {
    /// The errors, rotation vectors, rad: sun 1, sun 2, star tracker, magnetometer.
    errors: [V3; 4],
    /// Body → sun sensor `i`.
    sun: [M3; 2],
    /// Body → star tracker.
    star: M3,
    /// Body → magnetometer.
    mag: M3,
}

impl Mounted {
    /// Mounting errors from their own stream: scenarios without them draw nothing
    /// else differently.
    fn draw(sc: &Scenario, seed: u64) -> Mounted {
        let deg = std::f64::consts::PI / 180.0;
        let mut rng_mount = rng_for(seed, Stream::Mounting);
        let mut mount_err = |sd_deg: f64| randn3(&mut rng_mount) * (sd_deg * deg);
        let errors = [
            mount_err(sc.sun_sensors.mount_error_deg),
            mount_err(sc.sun_sensors.mount_error_deg),
            mount_err(sc.star_tracker.mount_error_deg),
            mount_err(sc.magnetometer.mount_error_deg),
        ];
        let turned = |e: &V3, nominal: M3| dcm(&qexp(e)) * nominal;
        Mounted {
            sun: [
                turned(&errors[0], sun_mount(sc, 0)),
                turned(&errors[1], sun_mount(sc, 1)),
            ],
            star: turned(&errors[2], star_mount(sc)),
            mag: turned(&errors[3], M3::identity()),
            errors,
        }
    }
}

/// What the instruments share with their devices.
struct DeviceLinks<'a> {
    feed: &'a Rc<RefCell<AdisFeed>>,
    scenes: &'a [Rc<RefCell<SunScene>>; 2],
    solution: &'a Rc<RefCell<Option<StarSolution>>>,
    clock: &'a Rc<std::cell::Cell<f64>>,
    protocol: &'a ProtocolLog,
    gps_receiver: &'a Rc<RefCell<crate::wire::gps::Receiver>>,
}

/// The wire-level devices on the links the instruments drive, with the sun sensors'
/// drawn spatial errors `maps` and the bus faults of the scenario.
fn device_set(sc: &Scenario, seed: u64, maps: [SpatialError; 2], l: DeviceLinks<'_>) -> DeviceSet {
    let deg = std::f64::consts::PI / 180.0;
    let [m1, m2] = maps;
    let sun_dev = |i: usize, addr: u8, map: SpatialError| {
        Ss411Device::new(addr, sc.sun_sensors.fov_deg, l.scenes[i].clone()).with_errors(SunErrors {
            map,
            white_rad: sc.sun_sensors.white_deg * deg,
            rng: rng_for(seed, Stream::SunSensor(i)),
        })
    };
    let bus_faults: Vec<_> = sc
        .faults
        .iter()
        .filter(|f| f.on_nsp_bus())
        .cloned()
        .collect();
    DeviceSet {
        imu: AdisDevice::new(
            l.feed.clone(),
            l.protocol.clone(),
            rng_for(seed, Stream::ImuDevice),
        ),
        // The devices' own addresses (docs/sensors.md): the truth side does not read
        // the flight side's table, so a wrong address there fails on the bus.
        suns: [sun_dev(0, 0x39, m1), sun_dev(1, 0x3A, m2)],
        star: StarDevice::new(0x0E, sc.star_tracker.scalar_first, l.solution.clone()),
        bus_noise: (!bus_faults.is_empty()).then(|| crate::wire::nsp::BusNoise {
            faults: bus_faults,
            clock: l.clock.clone(),
            rng: rng_for(seed, Stream::NspBus),
            flipped: 0,
            dropped: 0,
            late: Vec::new(),
        }),
        protocol: l.protocol.clone(),
        gps_receiver: l.gps_receiver.clone(),
    }
}

/// The Sun and the Earth as the body sees them this step.
#[derive(Debug, Clone, Copy)]
struct Sky {
    /// Unit Sun vector, body axes.
    s_body: V3,
    /// Unit nadir vector, body axes.
    nadir_body: V3,
    /// The Earth's angular radius seen from the spacecraft, rad.
    earth_radius_rad: f64,
}

impl Sky {
    fn seen(world: &World, a: &M3) -> Sky {
        let r = world.orbit.r;
        Sky {
            s_body: a * world.sun_eci,
            nadir_body: a * (-r / r.norm()),
            earth_radius_rad: (crate::truth::orbit::RE / r.norm()).min(1.0).asin(),
        }
    }
}

/// The IMU faults in force at one step.
#[derive(Debug, Default)]
struct ImuFaults {
    reset: bool,
    silent: bool,
    missed: bool,
    jitter_s: f64,
    saturate_deg_s: Option<f64>,
    spi_ber: f64,
    gyro_failed: bool,
}

/// A star tracker's body-rate limit: above `limit` (rad/s) the stars smear and it
/// solves nothing; once the rate is back under it, the first solution comes
/// `reacquire_s` later (a lost-in-space solve). A limit of 0 is no limit.
#[derive(Debug, Clone, Copy)]
pub struct RateLock {
    limit: f64,
    reacquire_s: f64,
    /// When it solves again (infinite while the rate is over the limit), s.
    lock_at: f64,
}

impl RateLock {
    /// Locked from the start.
    pub fn new(limit_rad_s: f64, reacquire_s: f64) -> RateLock {
        RateLock {
            limit: limit_rad_s,
            reacquire_s,
            lock_at: 0.0,
        }
    }

    /// The configured tracker's.
    pub fn of(c: &crate::scenario::StarConfig) -> RateLock {
        RateLock::new(c.max_rate_deg_s.to_radians(), c.reacquire_s)
    }

    /// Whether an image taken at `t` (s, increasing) with the body turning at `rate`
    /// (rad/s) is solved.
    pub fn solves(&mut self, t: f64, rate: f64) -> bool {
        if self.limit <= 0.0 {
            return true;
        }
        if rate > self.limit {
            self.lock_at = f64::INFINITY;
        } else if self.lock_at.is_infinite() {
            self.lock_at = t + self.reacquire_s;
        }
        t + 1e-9 >= self.lock_at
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

#[cfg(test)]
mod tests {
    use super::RateLock;

    #[test]
    fn the_tracker_loses_lock_above_its_rate_and_reacquires_after_the_settling_time() {
        let limit = 1f64.to_radians();
        let mut lock = RateLock::new(limit, 3.0);
        let rate = |t: f64| {
            if (10.0..20.0).contains(&t) {
                2.0 * limit
            } else {
                0.5 * limit
            }
        };
        let solved: Vec<bool> = (0..30)
            .map(|k| lock.solves(f64::from(k), rate(f64::from(k))))
            .collect();
        // Solved before the fast stretch, none inside it, none for 3 s after it (20,
        // 21, 22), then solved again from 23 s.
        assert!(solved[..10].iter().all(|&s| s));
        assert!(solved[10..23].iter().all(|&s| !s));
        assert!(solved[23..].iter().all(|&s| s));
        let mut free = RateLock::new(0.0, 3.0);
        assert!(free.solves(0.0, 100.0));
    }
}
