//! The closed loop, one application tick per step: the world ([`crate::world`]) →
//! the sensor models and wire-level devices ([`crate::instruments`]) → the flight
//! application with the production drivers ([`crate::spacecraft::onboard`]) → its telemetry,
//! decoded on the ground ([`crate::ground`]) → the metrics ([`crate::run::metrics`]).
//!
//! The attitude estimate scored, and `estimate.csv`, are what the spacecraft sent
//! down. The consistency metrics (NEES) need the whole covariance, which telemetry
//! does not carry; they read it from the application's filter.
//!
//! The spacecraft is a [`Spacecraft`]: the application compiled for the host
//! ([`run`]) or the release firmware under QEMU ([`crate::spacecraft::pil`]); [`fly`] is the same
//! loop for both.

pub mod gyroless;
pub mod metrics;
pub mod record;

use std::time::Instant;

use ekf_core::Measurement;
use flight::link::Command;
use flight::sdls::Security;
use std::cell::RefCell;
use std::rc::Rc;

use crate::ground::Ground;
use crate::instruments::{DeviceSet, Instruments};
use crate::noise::{Stream, randn3, rng_for};
use crate::run::metrics::Accumulator;
use crate::scenario::Scenario;
use crate::spacecraft::onboard;
use crate::spacecraft::{FilterView, OnHost, Spacecraft};
use crate::truth::math::{M3, Q, V3, att_error, dcm, qexp, qmul};
use crate::world::World;
use pil_protocol::Counts;

use crate::error::SimError;
use crate::run::record::{EstRow, MeasRow, Mounting, PerSensor, TelecommandVerdict, TruthRow};
/// The run's options and results, named here beside [`run`] that takes and returns them.
pub use crate::run::record::{Logs, RunOptions, RunResult, Sample, Series, Summary};
use crate::scenario::mounting::star_mount;
use crate::wire::raw_log::Tapped;

/// A verdict as the ground decoded it: (APID, sequence count, code).
fn verdict(&(apid, seq, code): &(u16, u16, u8)) -> TelecommandVerdict {
    TelecommandVerdict { apid, seq, code }
}

/// The filter's gyro correction `N̂` as a matrix, when it applies one.
fn gyro_correction(view: Option<&FilterView>) -> Option<M3> {
    let terms = view?.gyro_correction?;
    let mut n = M3::zeros();
    for (v, &(r, c)) in terms.iter().zip(ekf_core::GYRO_CAL_TERMS.iter()) {
        n[(r, c)] = f64::from(*v);
    }
    Some(n)
}

/// Seconds to the board's µs clock.
fn us(t: f64) -> u64 {
    ekf_core::time::us_from_secs(t).unwrap_or(0)
}

fn rows(m: &M3) -> [[f64; 3]; 3] {
    core::array::from_fn(|i| core::array::from_fn(|j| m[(i, j)]))
}

/// A command the ground sends at a time.
enum Uplink {
    SetTime,
    StateVector,
    /// A command from `ground.telecommands`, signed when it is sent.
    Command(Command),
    /// A frame from `ground.telecommands` with `sign = false`, sent byte for byte.
    Frame(Vec<u8>),
    /// One routine command of `ground.pass`.
    Routine,
    /// The operational key's rotation (`ground.rotate_key_at_s`).
    RotateKey,
    /// A TLE fitted to the truth orbit from now on (`ground.tle_at_s`).
    Tle,
}

/// The command in a clear frame of `ground.telecommands`.
fn clear_command(k: usize, bytes: &[u8]) -> Result<Command, SimError> {
    crate::ground::clear_command(bytes).map_err(|e| {
        SimError::Scenario(format!(
            "ground.telecommands[{k}]: not a command in the clear the ground can sign \
             ({e:?}); set sign = false to send the bytes as they are"
        ))
    })
}

/// The ground's command plan for the scenario, in time order.
fn uplink_plan(sc: &Scenario) -> Result<Vec<(f64, Uplink)>, SimError> {
    let mut plan: Vec<(f64, Uplink)> = sc
        .ground
        .state_vector_at_s
        .iter()
        .map(|&t| (t, Uplink::StateVector))
        .collect();
    if let Some(t) = sc.ground.set_time_at_s {
        plan.push((t, Uplink::SetTime));
    }
    if let Some(p) = &sc.ground.pass {
        plan.extend(
            (0..p.commands).map(|i| (p.start_s + f64::from(i) * p.every_s, Uplink::Routine)),
        );
    }
    if let Some(t) = sc.ground.rotate_key_at_s {
        plan.push((t, Uplink::RotateKey));
    }
    plan.extend(sc.ground.tle_at_s.iter().map(|&t| (t, Uplink::Tle)));
    for (k, tc) in sc.ground.telecommands.iter().enumerate() {
        let bytes = tc
            .bytes()
            .map_err(|e| SimError::Scenario(format!("ground.telecommands[{k}]: {e}")))?;
        let up = if tc.sign {
            Uplink::Command(clear_command(k, &bytes)?)
        } else {
            Uplink::Frame(bytes)
        };
        plan.push((tc.at_s, up));
    }
    // A stable sort: frames due at the same time keep their order.
    plan.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(plan)
}

/// The world and the instruments of a run, before a spacecraft flies them.
pub struct Start {
    /// The world, the instruments and the steps.
    pub truth: Truth,
    /// The wire-level devices.
    pub devices: DeviceSet,
}

impl std::fmt::Debug for Start {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Start")
            .field("truth", &self.truth)
            .finish_non_exhaustive()
    }
}

impl Start {
    /// Draw `sc`'s world and instruments for `seed`.
    pub fn new(sc: &Scenario, seed: u64) -> Result<Start, SimError> {
        sc.validate().map_err(SimError::Scenario)?;
        let world = World::new(sc)?;
        let duration = sc.duration_s.unwrap_or(world.period_s);
        let n_steps = (duration / sc.step_s).round() as usize;
        let (inst, devices) = Instruments::new(sc, seed, &world);
        Ok(Start {
            truth: Truth {
                world,
                inst,
                n_steps,
            },
            devices,
        })
    }
}

/// Run `sc` once, the application compiled for the host.
pub fn run(sc: &Scenario, opts: RunOptions) -> Result<RunResult, SimError> {
    run_observed(sc, opts, None)
}

/// [`run`], with `observer` shown every scored step.
pub fn run_observed(
    sc: &Scenario,
    opts: RunOptions,
    observer: Option<&mut dyn Observer>,
) -> Result<RunResult, SimError> {
    fly_on_host(sc, opts, observer, None)
}

/// [`run`] with the board's wire traffic recorded (the raw log, [`crate::raw`]).
pub fn run_recorded(
    sc: &Scenario,
    opts: RunOptions,
) -> Result<(RunResult, crate::wire::raw_log::RawLog), SimError> {
    let tap: crate::wire::raw_log::Tap = std::rc::Rc::default();
    let result = fly_on_host(sc, opts, None, Some(tap.clone()))?;
    let log = std::rc::Rc::try_unwrap(tap)
        .map(std::cell::RefCell::into_inner)
        .map_err(|_| SimError::Filter("raw log still shared".into()))?;
    Ok((result, log))
}

/// The application compiled for the host on the simulated devices, its wire traffic
/// recorded into `tap` when given.
fn fly_on_host(
    sc: &Scenario,
    opts: RunOptions,
    observer: Option<&mut dyn Observer>,
    tap: Option<crate::wire::raw_log::Tap>,
) -> Result<RunResult, SimError> {
    let Start { truth, devices } = Start::new(sc, opts.seed)?;
    let setup = onboard::adis_setup(sc, &truth.inst.mag_sf, &truth.inst.mag_bias);
    if let Some(t) = &tap {
        t.borrow_mut().mag_calibration = Some((setup.mag_cal.matrix, setup.mag_cal.bias));
    }
    let bus = onboard::nsp_bus(
        devices.suns,
        devices.star,
        devices.bus_noise,
        devices.protocol.clone(),
    );
    let time = crate::wire::uart::SimTime::default();
    let bus = std::cell::RefCell::new(onboard::paced_nsp(
        Tapped::new(bus.into_inner(), tap.clone()),
        &time,
    ));
    let mut imu = devices.imu;
    imu.set_clock(time.clone());
    let imu = crate::wire::Shared::new(Tapped::new(imu, tap.clone()));
    let receiver = devices.gps_receiver;
    // The security record's store keeps its contents through the computer's resets.
    let keys = crate::ground::KeyFile::for_scenario(sc)?;
    let store = Rc::new(RefCell::new(keys.integrated_store()));
    // A flight computer on the devices, as it comes out of reset.
    let boot = || {
        let hw = onboard::hardware(sc, imu.handle(), &bus, setup, &time);
        let security = Security::boot(keys.sealed(), &mut *store.borrow_mut());
        let app = onboard::app(sc, security)?;
        let craft = OnHost::new(app, hw, time.clone(), receiver.clone(), store.clone());
        Ok(match &tap {
            Some(t) => craft.recording(t.clone()),
            None => craft,
        })
    };
    let resets: Vec<(u64, u64)> = sc
        .faults
        .iter()
        .filter_map(|f| match f {
            crate::scenario::faults::Fault::McuReset {
                start_s,
                duration_s,
            } => Some((us(*start_s), us(start_s + duration_s))),
            _ => None,
        })
        .collect();
    if resets.is_empty() {
        let mut craft = boot()?;
        return fly(sc, opts, truth, &mut craft, observer);
    }
    let mut craft = crate::spacecraft::Rebooting::new(Box::new(boot), resets)?;
    fly(sc, opts, truth, &mut craft, observer)
}

/// One scored step as the loop saw it (for long-run statistics such as the soak).
#[derive(Debug, Clone, Copy)]
pub struct StepView<'a> {
    /// Time, s.
    pub t: f64,
    /// Attitude error of the estimate sent down, per body axis, rad.
    pub err: V3,
    /// The filter's attitude estimate after the tick (scalar last).
    pub q: [f32; 4],
    /// The filter's covariance after the tick.
    pub p: &'a [[f32; 6]; 6],
    /// The gyro correction `N̂` the filter applies (by `ekf_core::GYRO_CAL_TERMS`):
    /// its gyro states' estimate, or a ground calibration; `None` without one.
    pub gyro_correction: Option<[f32; 9]>,
    /// What the ground has decoded so far.
    pub ground: &'a Ground,
}

/// Sees every scored step of a run.
pub trait Observer {
    /// One scored step.
    fn step(&mut self, v: &StepView<'_>);
}

/// The truth side of a run: the world at t = 0, the instruments' drawn errors, and
/// the steps to fly.
pub struct Truth {
    /// The truth at t = 0.
    pub world: World,
    /// The instruments' drawn errors.
    pub inst: Instruments,
    /// Steps to fly.
    pub n_steps: usize,
}

impl std::fmt::Debug for Truth {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Truth")
            .field("t", &self.world.t)
            .field("n_steps", &self.n_steps)
            .finish_non_exhaustive()
    }
}

/// What a run accumulates step by step.
#[derive(Debug, Default)]
struct Tally {
    logs: Option<Logs>,
    series: Series,
    acc: Accumulator,
    instructions: Vec<u32>,
    initialised_at: Option<f64>,
    /// The spacecraft's mode-change count at the first scored step.
    transitions_at_scoring: Option<u16>,
    /// Error of the position the application believed, per UTC day of the run: sum of
    /// squares, count, largest (m², -, m).
    position: Vec<(f64, u64, f64)>,
    /// The gyro-less packets scored.
    gyroless: gyroless::GyroLessTally,
    /// Each mode the attitude packets reported, from the step it was first seen.
    modes: Vec<(f64, flight::link::Mode)>,
}

/// Fly `craft` through the truth for its steps and score it.
pub fn fly(
    sc: &Scenario,
    opts: RunOptions,
    truth: Truth,
    craft: &mut dyn Spacecraft,
    mut observer: Option<&mut dyn Observer>,
) -> Result<RunResult, SimError> {
    let Truth {
        mut world,
        mut inst,
        n_steps,
    } = truth;
    let keys = crate::ground::KeyFile::for_scenario(sc)?;
    let mut ground = Ground::new(keys.signer());
    let mut downlink: Vec<u8> = Vec::with_capacity(1024);
    let mut uplink = Uplinks {
        plan: uplink_plan(sc)?,
        next: 0,
        attacker: crate::attacker::Attacker::new(sc, &keys),
        keys,
    };
    let mut rng_init = rng_for(opts.seed, Stream::InitialEstimate);
    let mut tally = Tally {
        logs: opts.log.then(Logs::default),
        ..Tally::default()
    };
    let started = Instant::now();
    for k in 0..=n_steps {
        if k > 0 {
            world.advance(sc.step_s)?;
            inst.observe(&world, true);
        }
        let t = world.t;
        uplink.send_due(sc, &world, &mut inst, &mut ground, craft);
        if let Some(bytes) = inst.gps_bytes(&world) {
            craft.gps(&bytes);
        }
        let tick = craft.tick(us(t), &mut downlink)?;
        if let Some(v) = inst.protocol.first() {
            return Err(SimError::Protocol(format!("t = {t:.2} s: {v}")));
        }
        let statuses = ground.status_packets;
        ground.receive(&downlink);
        downlink.clear();
        if tick.initialised && tally.initialised_at.is_none() {
            tally.initialised_at = Some(t);
            start_off(sc, craft, &mut rng_init)?;
        }
        if tick.updated {
            tally.acc.nis(&craft.fused_nis());
        }
        if let Some(n) = craft.instructions() {
            tally.instructions.push(n);
        }
        // The filter as it stands after the tick, taken once for the logs and the score.
        let view = craft.filter();
        let correction = gyro_correction(view.as_ref());
        if let Some(l) = tally.logs.as_mut() {
            // A status packet came down on this tick.
            let status = (ground.status_packets > statuses)
                .then_some(ground.status)
                .flatten();
            log_tick(
                l,
                (&inst, &world, &*craft),
                correction.as_ref(),
                &ground,
                status,
            );
        }
        let step = Step {
            k,
            t,
            opts: &opts,
            view: view.as_ref(),
            correction: correction.as_ref(),
        };
        tally.score(sc, &step, (&world, &inst, &ground), observer.as_deref_mut());
        if let Some(a) = ground.attitude.filter(|a| a.t_us == us(t)) {
            tally.gyroless.step(&world, &a);
            if tally.modes.last().is_none_or(|m| m.1 != a.mode) {
                tally.modes.push((t, a.mode));
            }
        }
        if let Some((gps_s, r)) = craft.believed_position() {
            // The truth at the references' time (within a tick of now).
            let dt = gps_s - world.gps_s();
            let truth = world.orbit.r + world.orbit.v * dt;
            tally.position_error(t, (V3::from(r) - truth).norm());
        }
    }
    let wall = started.elapsed().as_secs_f64();
    let mut summary = summarize(
        sc, opts.seed, &world, &inst, &*craft, &ground, &tally, n_steps, wall,
    );
    summary.uplink_attack = uplink
        .attacker
        .as_ref()
        .map(|a| crate::run::record::AttackTally::of(a, &ground));
    Ok(RunResult {
        summary,
        logs: tally.logs,
        series: tally.series,
        instructions: tally.instructions,
    })
}

/// The TLE command of a set fitted to the truth orbit from `world`'s time on; `None`
/// (nothing sent) when the fit fails, which the ground would see as no set to send.
fn fitted_tle(sc: &Scenario, world: &World) -> Option<Command> {
    let e = world.epoch();
    let (y, doy) = e.year_and_day();
    let utc = (y, f64::from(doy) + e.sec / 86_400.0);
    let f = crate::tle_fit::fit(&world.orbit, world.gps_s(), sc.gps.leap_s, utc).ok()?;
    let mut lines = [[0u8; flight::refs::tle::LINE_LEN]; 2];
    for (l, text) in lines.iter_mut().zip(&f.lines) {
        l.copy_from_slice(text.as_bytes());
    }
    Some(Command::Tle { lines })
}

/// The scenario's telecommands and the next one to send, the keys they are signed
/// with, and any attacker listening.
struct Uplinks {
    plan: Vec<(f64, Uplink)>,
    next: usize,
    keys: crate::ground::KeyFile,
    attacker: Option<crate::attacker::Attacker>,
}

impl Uplinks {
    /// Send every command due by the world's time, as the ground station frames it.
    fn send_due(
        &mut self,
        sc: &Scenario,
        world: &World,
        inst: &mut Instruments,
        ground: &mut Ground,
        craft: &mut dyn Spacecraft,
    ) {
        while let Some((at, cmd)) = self.plan.get(self.next)
            && *at <= world.t + 1e-9
        {
            let c = match cmd {
                Uplink::Frame(bytes) => {
                    craft.uplink(bytes);
                    self.next += 1;
                    continue;
                }
                Uplink::RotateKey => {
                    for f in ground.rotate_key(&self.keys) {
                        self.send(&f, craft);
                    }
                    self.next += 1;
                    continue;
                }
                Uplink::Routine => Command::GateProbability(sc.filter.gate_probability as f32),
                Uplink::Tle => match fitted_tle(sc, world) {
                    Some(c) => c,
                    None => {
                        self.next += 1;
                        continue;
                    }
                },
                Uplink::Command(c) => *c,
                Uplink::SetTime => Command::SetTime {
                    gps_s: world.gps_s(),
                    leap_s: sc.gps.leap_s as u8,
                },
                Uplink::StateVector => {
                    let (r_m, v_m_s) = inst.ground_state_vector(world);
                    Command::StateVector {
                        epoch_gps_s: world.gps_s(),
                        r_m,
                        v_m_s,
                    }
                }
            };
            let f = ground.command(&c);
            self.send(&f, craft);
            self.next += 1;
        }
        if let Some(a) = &mut self.attacker {
            for f in a.due(world.t) {
                craft.uplink(&f);
            }
        }
    }

    /// A ground frame up, overheard by the attacker.
    fn send(&mut self, frame: &[u8], craft: &mut dyn Spacecraft) {
        if let Some(a) = &mut self.attacker {
            a.overhear(frame);
        }
        craft.uplink(frame);
    }
}

/// Optionally start further off than the first fix: a random rotation of up to
/// `filter.initial_error_deg` about a uniformly random axis.
fn start_off(
    sc: &Scenario,
    craft: &mut dyn Spacecraft,
    rng: &mut rand::rngs::StdRng,
) -> Result<(), SimError> {
    if sc.filter.initial_error_deg > 0.0
        && let Some(e) = craft.filter()
    {
        let deg = std::f64::consts::PI / 180.0;
        let axis = randn3(rng).normalize();
        let angle = rand::Rng::gen_range(rng, 0.0..=sc.filter.initial_error_deg) * deg;
        let q = qmul(&qexp(&(axis * angle)), &Q::from(e.q.map(f64::from)));
        craft.init_attitude(q.map(|c| c as f32).into(), [0.0; 3], e.t_us)?;
    }
    Ok(())
}

/// The logs of one tick: mode changes, the step's truth and measurements, status
/// packets.
fn log_tick(
    l: &mut Logs,
    (inst, world, craft): (&Instruments, &World, &dyn Spacecraft),
    correction: Option<&M3>,
    ground: &Ground,
    status: Option<flight::link::Status>,
) {
    let t = world.t;
    if let Some(a) = ground.attitude
        && l.modes.last().is_none_or(|m| m.1 != a.mode)
    {
        l.modes.push((t, a.mode));
    }
    log_step(l, inst, world, craft, correction, ground);
    if let Some(s) = status {
        l.status.push((t, s));
    }
}

/// Where the loop is, and the filter as the tick left it.
struct Step<'a> {
    k: usize,
    t: f64,
    opts: &'a RunOptions,
    view: Option<&'a FilterView>,
    /// The gyro correction the filter applies, as a matrix.
    correction: Option<&'a M3>,
}

impl Tally {
    /// Score what came down on this step, once the spacecraft says its filter runs.
    /// One believed position's error, m, at run time `t`, s.
    fn position_error(&mut self, t: f64, e: f64) {
        let day = (t / 86_400.0) as usize;
        if self.position.len() <= day {
            self.position.resize(day + 1, (0.0, 0, 0.0));
        }
        let d = &mut self.position[day];
        d.0 += e * e;
        d.1 += 1;
        d.2 = d.2.max(e);
    }

    fn score(
        &mut self,
        sc: &Scenario,
        step: &Step<'_>,
        (world, inst, ground): (&World, &Instruments, &Ground),
        observer: Option<&mut (dyn Observer + '_)>,
    ) {
        let t = step.t;
        let view = step.view;
        let bias_eff = inst.filter_bias(world, step.correction);
        let Some(tm) = ground
            .attitude
            .filter(|a| a.flags & 1 == 1 && a.t_us == us(t))
        else {
            return;
        };
        let err = att_error(&world.att.q, &Q::from(tm.q.map(f64::from)));
        let sig = [tm.sigma[0], tm.sigma[1], tm.sigma[2]].map(f64::from);
        let bias_err = bias_eff - V3::from(tm.bias_rad_s.map(f64::from));
        let every = step.opts.series_every;
        let in_series = every > 0 && step.k.is_multiple_of(every);
        let scored = t >= sc.metrics_from_s - 1e-9;
        if scored && self.transitions_at_scoring.is_none() {
            self.transitions_at_scoring = Some(ground.status.map_or(0, |s| s.mode_transitions));
        }
        if !(scored || in_series || self.logs.is_some()) {
            return;
        }
        let p = view.map_or([[0.0; 6]; 6], |f| f.p);
        if scored && let Some(o) = observer {
            o.step(&StepView {
                t,
                err,
                q: view.map_or([f32::NAN; 4], |f| f.q),
                p: &p,
                gyro_correction: view.and_then(|f| f.gyro_correction),
                ground,
            });
        }
        if self.logs.is_some() || in_series {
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
                bias_sigma: [tm.sigma[3], tm.sigma[4], tm.sigma[5]].map(f64::from),
                trace_p: (0..6).map(|i| f64::from(p[i][i])).sum(),
            };
            if in_series {
                self.series.push(snap);
            }
            if let Some(l) = self.logs.as_mut() {
                l.samples.push(snap);
                l.est.push(EstRow {
                    t,
                    q: tm.q,
                    bias: tm.bias_rad_s,
                    sigma: tm.sigma,
                });
            }
        }
        if scored {
            self.acc.add(&err, &bias_err, &sig, &p);
        }
    }
}

/// The sensors' mountings as flown and their knowledge errors, for the summary.
fn mountings(inst: &Instruments) -> std::collections::BTreeMap<String, Mounting> {
    [
        ("sun1", &inst.sun_mounts[0], inst.mount_errors[0]),
        ("sun2", &inst.sun_mounts[1], inst.mount_errors[1]),
        ("star", &inst.star_mount, inst.mount_errors[2]),
        ("mag", &inst.mag_mount, inst.mount_errors[3]),
    ]
    .into_iter()
    .map(|(name, m, e)| {
        let mounting = Mounting {
            dcm_body_to_sensor: rows(m),
            knowledge_error_deg: (e * (180.0 / std::f64::consts::PI)).into(),
        };
        (name.to_string(), mounting)
    })
    .collect()
}

/// Frames and readings the application refused, from its last status packet.
fn rejected(ground: &Ground) -> u64 {
    ground.status.map_or(0, |s| {
        let c = s.counters;
        [
            c.imu_faults,
            c.sun_faults,
            c.star_faults,
            c.star_invalid,
            c.mag_invalid,
            c.gps_errors,
        ]
        .iter()
        .map(|&x| u64::from(x))
        .sum()
    })
}

/// The run's summary from what it accumulated.
#[allow(clippy::too_many_arguments)]
fn summarize(
    sc: &Scenario,
    seed: u64,
    world: &World,
    inst: &Instruments,
    craft: &dyn Spacecraft,
    ground: &Ground,
    tally: &Tally,
    n_steps: usize,
    wall: f64,
) -> Summary {
    let acc = &tally.acc;
    let [star, sun1, sun2, mag] = craft.counts();
    let per = |f: fn(&Counts) -> u32| PerSensor {
        star: f(&star),
        sun1: f(&sun1),
        sun2: f(&sun2),
        mag: f(&mag),
    };
    let mean = |x: f64| {
        if acc.n > 0 {
            x / acc.n as f64
        } else {
            f64::NAN
        }
    };
    let rms_from = |ss: f64, n: u64| (ss / n.max(1) as f64).sqrt();
    let (field_ss, field_n, field_max) = inst.field_error;
    let (albedo_ss, albedo_n, albedo_max) = inst.albedo_error;
    let duration_s = n_steps as f64 * sc.step_s;
    Summary {
        scenario: sc.name.clone(),
        seed,
        raan_deg: sc.orbit.raan_deg,
        initial_euler_321_deg: sc.attitude.euler_321_deg,
        initial_rate_rad_s: world.initial_rate.into(),
        epoch_utc: sc.epoch_utc.clone(),
        field_model: sc.field.truth.name().into(),
        flight_field_model: sc.field.flight.name().into(),
        onboard_field_error_nt: [rms_from(field_ss, field_n) * 1e9, field_max * 1e9],
        sun_albedo_error_deg: [
            rms_from(albedo_ss, albedo_n).to_degrees(),
            albedo_max.to_degrees(),
        ],
        mounting: mountings(inst),
        duration_s,
        metrics_from_s: sc.metrics_from_s,
        scored_steps: acc.n,
        rms_deg: acc.rms(&acc.err2).map(f64::to_degrees),
        thesis_rms_deg: sc.thesis_reference(),
        max_error_deg: if acc.n > 0 {
            acc.max_err.to_degrees()
        } else {
            f64::NAN
        },
        bias_rms_deg_s: acc.rms(&acc.bias2).map(f64::to_degrees),
        sigma_rms_deg: acc.rms(&acc.sig2).map(f64::to_degrees),
        in_3sigma: acc.in3.map(|c| mean(c as f64)),
        nees_mean: mean(acc.nees),
        nees_axis_mean: acc.nes.map(mean),
        nis_mean: acc.nis_mean(),
        used: per(|c| c.fused),
        gated: per(|c| c.gated),
        initialised_at_s: tally.initialised_at.unwrap_or(f64::NAN),
        mode_transitions: ground.status.map_or(0, |s| s.mode_transitions),
        mode_transitions_scored: ground.status.map_or(0, |s| {
            s.mode_transitions
                .wrapping_sub(tally.transitions_at_scoring.unwrap_or(s.mode_transitions))
        }),
        telemetry_frames: ground.frames,
        telemetry_errors: ground.errors,
        telemetry_lost: ground.lost,
        rejected: rejected(ground),
        filter_inits: ground.status.map_or(0, |s| s.counters.inits),
        telecommand_verdicts: ground.verdicts.iter().map(verdict).collect(),
        uplink_attack: None,
        command_security: ground.status.map(|s| s.security.counters.into()),
        believed_position_error: tally
            .position
            .iter()
            .enumerate()
            .filter(|(_, d)| d.1 > 0)
            .map(|(day, d)| crate::run::record::PositionError {
                day: day as u32,
                rms_m: (d.0 / d.1 as f64).sqrt(),
                max_m: d.2,
            })
            .collect(),
        gyroless: tally
            .gyroless
            .summary(ground.status.map(|s| s.counters.false_sun)),
        modes: tally
            .modes
            .iter()
            .map(|&(t_s, m)| crate::run::record::ModeChange {
                t_s,
                mode: format!("{m:?}"),
            })
            .collect(),
        wall_s: wall,
        speed_factor: duration_s / wall,
    }
}

/// One step's truth, the gyro sample and the measurements the application offered its
/// filter (as the drivers decoded them, with the references it gave them), and each
/// measurement's residual against the last estimate sent down before it. `gyro` is the
/// driver's reading the spacecraft reports, else (no tick yet) the simulated rate
/// before the wire.
fn log_step(
    l: &mut Logs,
    inst: &Instruments,
    world: &World,
    craft: &dyn Spacecraft,
    correction: Option<&M3>,
    g: &Ground,
) {
    let (gyro, offered) = (craft.gyro(), &craft.measurements());
    let t = world.t;
    l.truth.push(TruthRow {
        t,
        q: world.att.q,
        w: world.att.w,
        bias: inst.filter_bias(world, correction),
        r: world.orbit.r,
        eclipse: world.eclipse,
        sun_visible: [inst.sun_visible(world, 0), inst.sun_visible(world, 1)],
        star_valid: inst.star_tracker_valid(),
    });
    if t > 0.0 {
        let g = gyro.map_or(inst.last_gyro, |g| V3::from(g.map(f64::from)));
        l.meas.push(MeasRow {
            t,
            sensor: "gyro",
            m: [g.x, g.y, g.z, 0.0],
            n: 3,
            r: None,
        });
    }
    let before = g
        .previous_attitude
        .filter(|a| a.flags & 1 == 1)
        .map(|a| Q::from(a.q.map(f64::from)));
    for m in offered {
        match m {
            Measurement::Vector(v) => {
                let name = sensor_name(m);
                let b = v.dir_sensor.map(f64::from);
                let r = v.ref_eci.map(f64::from);
                l.meas.push(MeasRow {
                    t: v.t_us as f64 * 1e-6,
                    sensor: name,
                    m: [b[0], b[1], b[2], 0.0],
                    n: 3,
                    r: Some(r),
                });
                if let Some(qe) = before {
                    l.residuals
                        .push((t, name, residual_deg(&inst.scenario, m, &qe)));
                }
            }
            Measurement::Star(s) => {
                // As the body attitude the flight software takes it: A(q_body) = Cᵀ
                // A(q_tracker), C the configured mounting.
                let q = star_body(&inst.scenario, s);
                l.meas.push(MeasRow {
                    t: s.t_us as f64 * 1e-6,
                    sensor: "star",
                    m: q.into(),
                    n: 4,
                    r: None,
                });
                if let Some(qe) = before {
                    l.residuals
                        .push((t, "star", residual_deg(&inst.scenario, m, &qe)));
                }
            }
        }
    }
}

/// A star solution as the body attitude the flight software takes it:
/// `A(q_body) = Cᵀ A(q_tracker)`, `C` the configured mounting.
fn star_body(sc: &Scenario, s: &ekf_core::StarMeasurement) -> Q {
    let q_mount = crate::truth::math::dcm_to_q(&star_mount(sc));
    let q_tr = Q::from(s.q_eci_to_tracker.map(f64::from));
    qmul(&crate::truth::math::qconj(&q_mount), &q_tr)
}

/// A measurement's residual against the estimate `before` it, deg: the angle between a
/// direction and its prediction `M A(q) r`, or the star solution's rotation from the
/// estimate (`residuals.png`).
pub fn residual_deg(sc: &Scenario, m: &Measurement, before: &Q) -> f64 {
    match m {
        Measurement::Vector(v) => {
            let mount = match v.slot {
                0 | 1 => crate::scenario::mounting::sun_mount(sc, usize::from(v.slot)),
                _ => M3::identity(),
            };
            let bn = V3::from(v.dir_sensor.map(f64::from)).normalize();
            let pred = mount * dcm(before) * V3::from(v.ref_eci.map(f64::from)).normalize();
            bn.dot(&pred).clamp(-1.0, 1.0).acos().to_degrees()
        }
        Measurement::Star(s) => att_error(&star_body(sc, s), before).norm().to_degrees(),
    }
}

/// The name `measurements.csv` and `residuals.png` give a measurement's sensor.
pub fn sensor_name(m: &Measurement) -> &'static str {
    match m {
        Measurement::Star(_) => "star",
        Measurement::Vector(v) => match v.slot {
            0 => "sun1",
            1 => "sun2",
            _ => "mag",
        },
    }
}
