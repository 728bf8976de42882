//! The flight application against test doubles of its ports: modes, the star
//! tracker's poll schedule, commands (applied, or refused with nothing changed), and
//! the telemetry stream as the ground decodes it.

use std::cell::Cell;
use std::rc::Rc;

use ekf_core::{Arw, DatasheetFigures, FilterConfig, Rrw, VectorNoise, VectorSensorFigures};
use flight::app::{AppConfig, FlightApp, Hardware};
use flight::link::{
    self, Command, Deframer, MAX_FRAME, Mode, Status, Telemetry, frame_command, parse_telemetry,
};
use flight::ports::{Absent, Fault, Imu, ImuReading, StarCamera};
use flight::refs::field::{Dipole, FieldModel};
use flight::refs::service::{OrbitSource, ServiceConfig};
use flight::sdls::store::{RamStore, RecordStore};
use flight::sdls::{SPI_OPERATIONAL, SealedKeys, Security, Signer};
use sensor_drivers::star_tracker::{Attitude, StarResult};

const IDENTITY: [[f32; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
/// The spacecraft's true attitude (ECI → body = ECI → tracker here), scalar last.
const Q_TRUE: [f32; 4] = [0.1, -0.2, 0.3, 0.927_361_85];

fn config() -> AppConfig {
    let d = DatasheetFigures {
        gyro_arw: Arw::DegPerSqrtSecond(0.05),
        gyro_rrw: Rrw::DegPerSecondPerSqrtSecond(1e-4),
        gyro_initial_bias_deg_s: 0.1,
        gyro_range_deg_s: 150.0,
        gyro_rate_hz: 20.0,
        star_arcsec_3sigma: [70.0; 3],
        star_dcm_body_to_tracker: IDENTITY,
        vector_sensors: [
            Some(VectorSensorFigures {
                dcm_body_to_sensor: IDENTITY,
                noise: VectorNoise::DegRms(1.0),
                correlated: None,
            }),
            None,
            None,
            None,
        ],
        initial_attitude_deg: 5.0,
    };
    AppConfig {
        filter: FilterConfig::from_datasheet(&d),
        refs: ServiceConfig {
            field: FieldModel::Dipole(Dipole::new(3.0e-5, 10.0, -72.0)),
            leap_s: 18.0,
        },
        tick_hz: 20,
        sun_every: 0,
        sun_fitted: [false; 2],
        star_every: 20,
        mag_every: 0,
        mag_noise_t: 1e-7,
        star_lost_s: 5.0,
        housekeeping_every: 20,
        imu_fault_limit: 5,
        star_clock_offset_s: 0.0,
    }
}

/// The last magnetometer calibration the IMU was given: matrix, bias.
type MagCal = Rc<Cell<Option<([[f32; 3]; 3], [f32; 3])>>>;

/// An IMU that refuses its start-up `start_failures` times, then reads still; not
/// started, it reads nothing (as the driver).
struct FakeImu {
    start_failures: u32,
    started: bool,
    read_fails: Rc<Cell<bool>>,
    mag_cal: MagCal,
}

impl Imu for FakeImu {
    fn start(&mut self) -> Result<(), Fault> {
        if self.start_failures > 0 {
            self.start_failures -= 1;
            return Err(Fault::SelfTest(0x0400));
        }
        self.started = true;
        Ok(())
    }
    fn set_mag_calibration(&mut self, matrix: [[f32; 3]; 3], bias_t: [f32; 3]) {
        self.mag_cal.set(Some((matrix, bias_t)));
    }
    fn read(&mut self) -> Result<ImuReading, Fault> {
        if !self.started {
            return Err(Fault::NotStarted);
        }
        if self.read_fails.get() {
            return Err(Fault::Bus);
        }
        Ok(ImuReading {
            gyro: Ok([0.0; 3]),
            mag_t: [2e-5, 0.0, 1e-5],
        })
    }
}

/// A tracker that takes an image at every whole second of board time and delivers it
/// 0.1 s later; off (no solution) while `off` is set. Counts the polls.
struct FakeStar {
    now_s: Rc<Cell<f64>>,
    off: Rc<Cell<bool>>,
    polls: Rc<Cell<u32>>,
}

impl StarCamera for FakeStar {
    fn read(&mut self) -> Result<StarResult, Fault> {
        self.polls.set(self.polls.get() + 1);
        let epoch = (self.now_s.get() - 0.1).floor();
        // The tracker's noise: a few arcseconds, different in every image (a tracker
        // that repeats an attitude exactly is stuck, and refused).
        let mut q = Q_TRUE;
        q[0] += 1e-5 * ((epoch as f32) * 1.7).sin();
        let n = q.iter().map(|c| c * c).sum::<f32>().sqrt();
        let q = q.map(|c| c / n);
        Ok(StarResult {
            sequence: epoch as u32,
            return_code: 0x5C,
            epoch_s: epoch,
            attitude: (!self.off.get() && epoch >= 0.0).then_some(Attitude {
                q_eci_to_body: q,
                q_eci_to_tracker: q,
                rate_rad_s: [0.0; 3],
            }),
        })
    }
}

struct Rig {
    app: FlightApp<32>,
    hw: Hardware<FakeImu, Absent, Absent, FakeStar>,
    now_s: Rc<Cell<f64>>,
    star_off: Rc<Cell<bool>>,
    imu_fails: Rc<Cell<bool>>,
    polls: Rc<Cell<u32>>,
    mag_cal: MagCal,
    k: u64,
    ground: Vec<Telemetry>,
    seqs: Vec<(u16, Telemetry)>,
    deframer: Deframer,
    seq: u16,
    store: RamStore,
    signer: Signer,
}

const SEALED: SealedKeys = SealedKeys {
    master: [0x11; 32],
    recovery: [0x22; 32],
};
const FIRST_KEY: [u8; 32] = [0x33; 32];

/// A store holding the record of a freshly integrated spacecraft.
fn integrated_store() -> RamStore {
    let mut store = RamStore::new();
    store
        .save(&Security::provisioned_record(&SEALED, &FIRST_KEY).unwrap())
        .unwrap();
    store
}

impl Rig {
    fn new(start_failures: u32) -> Rig {
        let now_s = Rc::new(Cell::new(0.0));
        let star_off = Rc::new(Cell::new(false));
        let imu_fails = Rc::new(Cell::new(false));
        let polls = Rc::new(Cell::new(0));
        let mag_cal = Rc::new(Cell::new(None));
        let mut store = integrated_store();
        Rig {
            app: FlightApp::new(config(), Security::boot(SEALED, &mut store)).unwrap(),
            hw: Hardware {
                imu: FakeImu {
                    start_failures,
                    started: false,
                    read_fails: imu_fails.clone(),
                    mag_cal: mag_cal.clone(),
                },
                sun1: Absent,
                sun2: Absent,
                star: FakeStar {
                    now_s: now_s.clone(),
                    off: star_off.clone(),
                    polls: polls.clone(),
                },
            },
            now_s,
            star_off,
            imu_fails,
            polls,
            mag_cal,
            k: 0,
            ground: Vec::new(),
            seqs: Vec::new(),
            deframer: Deframer::new(),
            seq: 0,
            store,
            signer: Signer {
                spi: SPI_OPERATIONAL,
                key: FIRST_KEY,
                next_sn: 1,
            },
        }
    }

    fn now_us(&self) -> u64 {
        self.k * 50_000
    }

    fn take(&mut self, bytes: &[u8]) {
        for &b in bytes {
            if let Some(r) = self.deframer.push(b) {
                let (seq, tm) = parse_telemetry(r.expect("framing")).expect("packet");
                self.ground.push(tm);
                self.seqs.push((seq, tm));
            }
        }
    }

    /// Run `n` ticks of 50 ms.
    fn ticks(&mut self, n: u64) {
        for _ in 0..n {
            self.now_s.set(self.k as f64 * 0.05);
            let mut tm = Vec::new();
            let now = self.now_us();
            self.app.tick(now, &mut self.hw, &mut tm);
            self.take(&tm);
            self.k += 1;
        }
    }

    /// One 50 ms tick that the board's timer ran: no IMU sample to read.
    fn timer_tick(&mut self) {
        self.now_s.set(self.k as f64 * 0.05);
        let mut tm = Vec::new();
        let now = self.now_us();
        self.app.tick_without_imu(now, &mut self.hw, &mut tm);
        self.take(&tm);
        self.k += 1;
    }

    fn send(&mut self, frame: &[u8]) -> Option<u8> {
        let mut tm = Vec::new();
        let now = self.now_us();
        self.app.uplink_rx(now, frame, &mut tm, &mut self.store);
        let before = self.ground.len();
        self.take(&tm);
        self.ground[before..].iter().find_map(|t| match t {
            Telemetry::Verdict { code, .. } => Some(*code),
            _ => None,
        })
    }

    fn command(&mut self, cmd: &Command) -> Option<u8> {
        let mut f = [0u8; MAX_FRAME];
        self.seq += 1;
        let n = self.signer.seal(cmd, self.seq, &mut f).unwrap();
        self.send(&f[..n])
    }

    fn last_status(&self) -> Status {
        self.ground
            .iter()
            .rev()
            .find_map(|t| match t {
                Telemetry::Status(s) => Some(*s),
                _ => None,
            })
            .expect("a status packet")
    }

    fn modes(&self) -> Vec<Mode> {
        let mut out: Vec<Mode> = Vec::new();
        for t in &self.ground {
            if let Telemetry::Attitude(a) = t
                && out.last() != Some(&a.mode)
            {
                out.push(a.mode);
            }
        }
        out
    }
}

#[test]
fn modes_follow_the_imu_and_the_star_tracker() {
    let mut r = Rig::new(3);
    r.ticks(4);
    // Boot, then three failed IMU start-ups.
    assert_eq!(r.app.mode(), Mode::WaitImu);
    r.ticks(60);
    assert_eq!(r.app.mode(), Mode::Fine);
    assert_eq!(r.app.counters().imu_faults, 3);
    // Tracker off for 20 s: coarse after 5 s without a fused solution, fine again
    // with the first solution after.
    r.star_off.set(true);
    r.ticks(20 * 20);
    assert_eq!(r.app.mode(), Mode::Coarse);
    r.star_off.set(false);
    r.ticks(3 * 20);
    assert_eq!(r.app.mode(), Mode::Fine);
    assert_eq!(
        r.modes(),
        [
            Mode::Boot,
            Mode::WaitImu,
            Mode::Coarse,
            Mode::Fine,
            Mode::Coarse,
            Mode::Fine
        ]
    );
    r.ticks(20);
    assert_eq!(r.last_status().mode_transitions, 5);
    // The estimate is the tracker's attitude.
    let q = r.app.filter().estimate().unwrap().q_eci_to_body;
    let dot: f32 = q.iter().zip(Q_TRUE).map(|(a, b)| a * b).sum::<f32>() / 0.999_999_9;
    assert!(dot.abs() > 0.999_99, "{q:?}");
}

/// The angle between two attitudes, rad.
fn angle_between(a: [f32; 4], b: [f32; 4]) -> f32 {
    use ekf_core::quat::Quat;
    let b = Quat::from_array(b).normalized().unwrap();
    Quat::from_array(a).error_from(&b).norm()
}

#[test]
fn imu_faults_send_the_application_gyroless_and_back() {
    use flight::link::attitude_flags as flag;
    let mut r = Rig::new(0);
    r.ticks(60);
    assert_eq!(r.app.mode(), Mode::Fine);
    r.imu_fails.set(true);
    r.ticks(4);
    assert_eq!(r.app.mode(), Mode::Fine, "four faults are below the limit");
    r.ticks(1);
    assert_eq!(r.app.mode(), Mode::GyroLess);
    assert!(!r.app.filter().is_initialised());
    // The star tracker alone fixes the attitude: each solution is a gyro-less one,
    // carried between solutions once two rates from solutions 2 s apart agree.
    r.ticks(200);
    let at = r.app.attitude_tm(r.now_us());
    assert_eq!(at.mode, Mode::GyroLess);
    assert_ne!(at.flags & flag::GYROLESS_ATTITUDE, 0, "{at:?}");
    assert!(angle_between(at.q, Q_TRUE) < 1e-4, "{at:?}");
    // The rate from two solutions 2 s apart: the tracker's attitude hardly moves.
    assert_eq!(at.flags & flag::RATE_ACROSS_FIELD, 0);
    assert!(at.rate_rad_s.iter().all(|w| w.abs() < 1e-4), "{at:?}");
    // No magnetometer sample without the IMU: no B-dot.
    assert_eq!(at.flags & flag::BDOT_VALID, 0);
    // The IMU back: after GYRO_RETURN_SAMPLES good samples the filter starts again
    // from the tracker and the mode is Fine within a solution or two.
    r.imu_fails.set(false);
    r.ticks(u64::from(flight::app::GYRO_RETURN_SAMPLES) - 1);
    assert_eq!(r.app.mode(), Mode::GyroLess);
    r.ticks(1);
    assert_eq!(r.app.mode(), Mode::Coarse);
    r.ticks(50);
    assert_eq!(r.app.mode(), Mode::Fine);
    assert_eq!(r.app.counters().inits, 2);
    assert_eq!(
        r.modes(),
        [
            Mode::Boot,
            Mode::WaitImu,
            Mode::Coarse,
            Mode::Fine,
            Mode::GyroLess,
            Mode::Coarse,
            Mode::Fine
        ]
    );
}

#[test]
fn an_imu_that_never_starts_leaves_the_application_gyroless() {
    let mut r = Rig::new(1000);
    r.ticks(6);
    // Boot, then five failed start-ups (the limit).
    assert_eq!(r.app.mode(), Mode::GyroLess);
    r.ticks(200);
    let at = r.app.attitude_tm(r.now_us());
    assert!(angle_between(at.q, Q_TRUE) < 1e-4, "{at:?}");
    // It is started again while it does not answer.
    assert!(r.app.counters().imu_faults > 5);
}

#[test]
fn timer_ticks_without_the_imu_keep_the_telemetry_and_count_as_imu_faults() {
    let mut r = Rig::new(0);
    r.ticks(60);
    assert_eq!(r.app.mode(), Mode::Fine);
    let before = r.ground.len();
    let t_before = r.app.filter().estimate().unwrap().t_us;
    for _ in 0..4 {
        r.timer_tick();
    }
    // Below the fault limit: still Fine, the estimate coasting on the last rate.
    assert_eq!(r.app.mode(), Mode::Fine);
    assert!(r.app.filter().estimate().unwrap().t_us > t_before);
    r.timer_tick();
    assert_eq!(r.app.mode(), Mode::GyroLess);
    // Every timer tick sent its attitude packet, and each was counted.
    let attitude = r.ground[before..]
        .iter()
        .filter(|t| matches!(t, Telemetry::Attitude(_)))
        .count();
    assert_eq!(attitude, 5);
    assert_eq!(r.app.counters().imu_missing, 5);
    // In WaitImu the timer tick starts the IMU as a data-ready tick would (the
    // start-up sets up the data-ready output, so it cannot wait for an edge).
    assert_eq!(r.command(&Command::SetMode(Mode::WaitImu)), Some(0));
    r.timer_tick();
    assert_eq!(r.app.mode(), Mode::Coarse);
    assert_eq!(r.app.counters().imu_missing, 6);
}

#[test]
fn the_star_tracker_is_polled_about_once_a_solution() {
    let mut r = Rig::new(0);
    r.ticks(20 * 120);
    let polls = r.polls.get();
    let fused = r.app.filter().health().star.fused;
    // 120 solutions; the application locks onto the tracker's phase within a few.
    assert!((117..=121).contains(&fused), "{fused} fused");
    assert!(polls <= 120 + 120 / 8 + 25, "{polls} polls");
}

#[test]
fn commands_are_applied_or_refused_with_nothing_changed() {
    let mut r = Rig::new(0);
    r.ticks(60);
    // Set time, then a state vector.
    assert_eq!(
        r.command(&Command::SetTime {
            gps_s: 1.4e9,
            leap_s: 18
        }),
        Some(0)
    );
    assert_eq!(
        r.command(&Command::StateVector {
            epoch_gps_s: 1.4e9 + 3.0,
            r_m: [7.0e6, 0.0, 0.0],
            v_m_s: [0.0, 7.5e3, 0.0],
        }),
        Some(0)
    );
    r.ticks(20);
    let s = r.last_status();
    assert!(s.time_known);
    assert_eq!(s.orbit_source, OrbitSource::Uplink);
    assert_eq!(s.orbit_epoch_gps_s, 1.4e9 + 3.0);
    // Refused: a state vector inside the Earth, a corrupted frame, gate 0.
    let gates = r.app.filter().gates();
    let before = (r.app.status(), r.app.filter().estimate());
    assert_eq!(
        r.command(&Command::StateVector {
            epoch_gps_s: 1.4e9 + 4.0,
            r_m: [6.0e6, 0.0, 0.0],
            v_m_s: [0.0, 7.5e3, 0.0],
        }),
        Some(7)
    );
    let mut f = [0u8; MAX_FRAME];
    let n = r
        .signer
        .seal(&Command::GateProbability(0.9), 77, &mut f)
        .unwrap();
    f[n - 3] ^= 0x01;
    assert_eq!(r.send(&f[..n]), Some(2), "CRC");
    // The same command in the clear, without a security header and MAC.
    let n = frame_command(&Command::GateProbability(0.9), 78, &mut f).unwrap();
    assert_eq!(r.send(&f[..n]), Some(13), "no security header");
    assert_eq!(r.command(&Command::GateProbability(0.0)), Some(7));
    let after = (r.app.status(), r.app.filter().estimate());
    assert_eq!(before.0.orbit_source, after.0.orbit_source);
    assert_eq!(before.0.orbit_epoch_gps_s, after.0.orbit_epoch_gps_s);
    assert_eq!(before.1, after.1, "the filter is untouched");
    assert_eq!(r.app.filter().gates(), gates);
    // A mounting for a slot the filter has no sensor in.
    let eye = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    assert_eq!(
        r.command(&Command::VectorMounting { slot: 3, dcm: eye }),
        Some(7)
    );
    assert_eq!(r.app.filter().config().vector_sensors[3], None);
    assert_eq!(r.app.counters().commands_rejected, 5);
    // Calibration and mounting accepted: the IMU gets the calibration on the next
    // tick, the filter the mounting at once, the estimate kept.
    let m = [[1.02, 0.0, 0.0], [0.0, 0.98, 0.0], [0.0, 0.0, 1.0]];
    assert_eq!(
        r.command(&Command::MagCalibration {
            matrix: m,
            bias_t: [1e-7, 0.0, -1e-7]
        }),
        Some(0)
    );
    assert_eq!(r.mag_cal.get(), None);
    r.ticks(1);
    assert_eq!(r.mag_cal.get(), Some((m, [1e-7, 0.0, -1e-7])));
    let turned = [[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]];
    assert_eq!(
        r.command(&Command::VectorMounting {
            slot: 0,
            dcm: turned
        }),
        Some(0)
    );
    assert_eq!(
        r.app.filter().config().vector_sensors[0].map(|v| v.dcm_body_to_sensor),
        Some(turned)
    );
    assert!(r.app.filter().is_initialised());
    // The ground's gyro calibration and tracker mounting, applied at once: the
    // six-state filter then corrects every rate by the uplinked terms.
    assert!(r.app.filter().gyro_calibration().is_none());
    let terms = [0.01, -0.008, 0.0079, 5e-4, -4e-4, -3e-4, 5e-4, 4e-4, -5e-4];
    assert_eq!(r.command(&Command::GyroCalibration { terms }), Some(0));
    let cal = r.app.filter().gyro_calibration().unwrap();
    assert_eq!(cal.terms, terms);
    assert_eq!(cal.sigma, [0.0; 9]);
    let tilted = [
        [1.0, 0.0, 0.0],
        [0.0, 0.866_025_4, 0.5],
        [0.0, -0.5, 0.866_025_4],
    ];
    assert_eq!(
        r.command(&Command::TrackerMounting { dcm: tilted }),
        Some(0)
    );
    assert_eq!(r.app.filter().config().star.dcm_body_to_tracker, tilted);
    assert!(r.app.filter().is_initialised());
    // Both back as they were (this test's tracker and gyro are ideal).
    assert_eq!(r.command(&Command::TrackerMounting { dcm: eye }), Some(0));
    let none = [0.0; 9];
    assert_eq!(
        r.command(&Command::GyroCalibration { terms: none }),
        Some(0)
    );
    assert_eq!(r.app.filter().gyro_calibration().unwrap().terms, none);
    // Gate probability, set-mode and reset.
    assert_eq!(r.command(&Command::GateProbability(0.99)), Some(0));
    assert!(r.app.filter().gates().0 < gates.0);
    assert_eq!(r.command(&Command::SetMode(Mode::Coarse)), Some(0));
    r.ticks(40);
    assert_eq!(r.app.mode(), Mode::Coarse, "held out of fine");
    assert_eq!(r.command(&Command::SetMode(Mode::Fine)), Some(0));
    r.ticks(40);
    assert_eq!(r.app.mode(), Mode::Fine);
    assert_eq!(r.command(&Command::ResetFilter), Some(0));
    assert!(!r.app.filter().is_initialised());
    r.ticks(40);
    assert_eq!(r.app.counters().inits, 2);
    assert_eq!(r.app.mode(), Mode::Fine);
}

#[test]
fn the_downlink_carries_every_packet_kind_each_second() {
    let mut r = Rig::new(0);
    r.ticks(20 * 5);
    let count = |f: fn(&Telemetry) -> bool| r.ground.iter().filter(|t| f(t)).count();
    assert_eq!(count(|t| matches!(t, Telemetry::Attitude(_))), 100);
    assert_eq!(count(|t| matches!(t, Telemetry::Status(_))), 5);
    assert_eq!(count(|t| matches!(t, Telemetry::Health(_))), 5);
    assert_eq!(count(|t| matches!(t, Telemetry::Sensors(_))), 5);
    // Each APID counts its own packets (CCSDS 133.0-B), so the ground can see a gap.
    let seqs = |f: fn(&Telemetry) -> bool| -> Vec<u16> {
        r.seqs
            .iter()
            .filter(|(_, t)| f(t))
            .map(|(s, _)| *s)
            .collect()
    };
    assert_eq!(
        seqs(|t| matches!(t, Telemetry::Attitude(_))),
        (0..100).collect::<Vec<u16>>()
    );
    assert_eq!(seqs(|t| matches!(t, Telemetry::Status(_))), [0, 1, 2, 3, 4]);
    let Some(Telemetry::Sensors(s)) = r
        .ground
        .iter()
        .rev()
        .find(|t| matches!(t, Telemetry::Sensors(_)))
    else {
        unreachable!()
    };
    assert_eq!(s[0].fused, r.app.filter().health().star.fused);
    let Some(Telemetry::Health(h)) = r
        .ground
        .iter()
        .rev()
        .find(|t| matches!(t, Telemetry::Health(_)))
    else {
        unreachable!()
    };
    assert_eq!(h.mode_transitions, r.app.status().mode_transitions);
    // The status packet round-trips its own encoding, the board's boot record with it.
    r.app.set_board_info(flight::health::BoardInfo {
        reset_cause: 0b0000_0001,
        boots: 17,
        panic_line: 412,
        panic_file: 0xDEAD_BEEF,
        clock_source: 2,
        bor_level: 3,
        flags: 0b10,
        worst_tick_us: 61_234,
    });
    let st = r.app.status();
    assert_eq!(st.board.boots, 17);
    let p = st.payload();
    let mut buf = [0u8; MAX_FRAME];
    let n = link::frame_packet(
        spacepackets::PacketType::Tm,
        link::APID_APP,
        9,
        &p,
        &mut buf,
    )
    .unwrap();
    let mut d = Deframer::new();
    let mut packet = Vec::new();
    for &b in &buf[..n] {
        if let Some(p) = d.push(b) {
            packet = p.unwrap().to_vec();
        }
    }
    assert_eq!(
        parse_telemetry(&packet).unwrap(),
        (9, Telemetry::Status(st))
    );
}

/// The 06251 orbit of the SGP4 verification set with its epoch moved to 2024-05-17
/// 12:00 UTC, five hours before the rig's set time (its checksum recomputed).
const TLE: [&str; 2] = [
    "1 06251U 62025E   24138.50000000  .00008885  00000-0  12808-3 0  3986",
    "2 06251  58.0579  54.0425 0030035 139.1568 221.1854 15.56387291  6774",
];

fn tle_command(l1: &str, l2: &str) -> Command {
    let mut lines = [[0u8; 69]; 2];
    lines[0].copy_from_slice(l1.as_bytes());
    lines[1].copy_from_slice(l2.as_bytes());
    Command::Tle { lines }
}

#[test]
fn an_uplinked_tle_becomes_the_orbit_and_a_damaged_one_is_refused() {
    let mut r = Rig::new(0);
    r.ticks(5);
    assert_eq!(
        r.command(&Command::SetTime {
            gps_s: 1.4e9,
            leap_s: 18
        }),
        Some(0)
    );
    // A digit changed: the checksum fails, nothing changes.
    let bad = TLE[1].replacen("58.0579", "58.0578", 1);
    assert_eq!(r.command(&tle_command(TLE[0], &bad)), Some(7));
    r.ticks(21);
    assert_eq!(r.last_status().orbit_source, OrbitSource::None);
    assert_eq!(r.command(&tle_command(TLE[0], TLE[1])), Some(0));
    r.ticks(21);
    let s = r.last_status();
    assert_eq!(s.orbit_source, OrbitSource::Tle);
    let epoch = flight::refs::time::gps_s_from_utc((2024, 5, 17), (12, 0, 0.0), 18.0);
    assert!(
        (s.orbit_epoch_gps_s - epoch).abs() < 1e-3,
        "{}",
        s.orbit_epoch_gps_s
    );
}

#[test]
fn sequence_numbers_survive_a_reset_and_refusals_are_counted_in_status() {
    let mut r = Rig::new(0);
    r.ticks(5);
    let mut f = [0u8; MAX_FRAME];
    let n = r
        .signer
        .seal(&Command::GateProbability(0.95), 1, &mut f)
        .unwrap();
    let recorded = f[..n].to_vec();
    assert_eq!(r.send(&recorded), Some(0));
    assert_eq!(r.send(&recorded), Some(10), "replay");
    let mut forger = Signer {
        key: [0x34; 32],
        ..r.signer.clone()
    };
    let n = forger.seal(&Command::ResetFilter, 2, &mut f).unwrap();
    assert_eq!(r.send(&f[..n]), Some(9), "forged");
    r.ticks(21);
    let st = r.last_status();
    assert_eq!(st.security.counters.replay, 1);
    assert_eq!(st.security.counters.bad_mac, 1);
    assert_eq!(st.security.last_sn, [1, 0]);
    assert_eq!(st.security.operational_key, 1);
    assert_eq!(st.security.flags, 0);
    assert_eq!(st.counters.commands_rejected, 2);
    // The computer resets: a new application on the same record store. The numbers
    // reserved before the reset are refused; the ground goes on above the one the
    // status packet reports.
    r.app = FlightApp::new(config(), Security::boot(SEALED, &mut r.store)).unwrap();
    assert_eq!(r.send(&recorded), Some(10), "replay after the reset");
    assert_eq!(r.command(&Command::GateProbability(0.95)), Some(10));
    r.ticks(21);
    let reported = r.last_status().security.last_sn[0];
    assert_eq!(reported, flight::sdls::RESERVE);
    r.signer.next_sn = reported + 1;
    assert_eq!(r.command(&Command::GateProbability(0.95)), Some(0));
    // A store that lost its record: the flag comes down and the operational key is
    // gone.
    let mut empty = RamStore::new();
    r.app = FlightApp::new(config(), Security::boot(SEALED, &mut empty)).unwrap();
    r.ticks(21);
    assert_eq!(r.last_status().security.flags & 1, 1);
    assert_eq!(r.command(&Command::GateProbability(0.95)), Some(12));
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
    /// Any bytes on the command and GPS links, at any board times (backwards, equal,
    /// huge), never panic; the application keeps ticking.
    #[test]
    fn any_link_bytes_and_times_never_panic(
        steps in proptest::collection::vec(
            (
                proptest::prelude::any::<u64>(),
                proptest::collection::vec(proptest::prelude::any::<u8>(), 0..120),
                proptest::collection::vec(proptest::prelude::any::<u8>(), 0..160),
            ),
            1..40,
        )
    ) {
        let mut r = Rig::new(0);
        for (t, uplink, gps) in steps {
            let mut tm = Vec::new();
            r.app.uplink_rx(t, &uplink, &mut tm, &mut r.store);
            r.app.gps_rx(t, &gps);
            r.app.tick(t, &mut r.hw, &mut tm);
            r.ticks(1);
        }
    }
}
