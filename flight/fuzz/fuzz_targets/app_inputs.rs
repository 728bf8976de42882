//! The flight application against any input: the fuzzer's bytes are a script of ticks
//! (IMU samples and star-tracker solutions of any value, NaN and infinity included,
//! at any time step), GPS bytes, raw uplink bytes and authenticated commands of any
//! payload. Nothing may panic, and the filter's estimate, whenever there is one, stays
//! finite with a unit quaternion and a finite covariance, and the gyro-less mode's
//! telemetry finite.
#![no_main]

use ekf_core::FilterConfig;
use flight::app::{AppConfig, FlightApp, Hardware};
use flight::ports::{Absent, Fault, Imu, ImuReading, StarCamera};
use flight::refs::field::FieldModel;
use flight::refs::service::ServiceConfig;
use flight::sdls::store::{RamStore, RecordStore};
use flight::sdls::{SPI_OPERATIONAL, SealedKeys, Security, Signer};
use libfuzzer_sys::fuzz_target;
use sensor_drivers::star_tracker::{Attitude, StarResult};

/// Reads the script.
struct Script<'a>(&'a [u8]);

impl Script<'_> {
    fn u8(&mut self) -> Option<u8> {
        let (&b, rest) = self.0.split_first()?;
        self.0 = rest;
        Some(b)
    }
    fn bytes(&mut self, n: usize) -> Option<&[u8]> {
        let n = n.min(self.0.len());
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Some(a)
    }
    fn f32(&mut self) -> Option<f32> {
        let b = self.bytes(4)?;
        (b.len() == 4).then(|| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn f32s<const N: usize>(&mut self) -> Option<[f32; N]> {
        let mut out = [0.0; N];
        for x in &mut out {
            *x = self.f32()?;
        }
        Some(out)
    }
}

/// The next IMU sample, or a fault.
struct FuzzImu(Option<ImuReading>);

impl Imu for FuzzImu {
    fn start(&mut self) -> Result<(), Fault> {
        Ok(())
    }
    fn read(&mut self) -> Result<ImuReading, Fault> {
        self.0.take().ok_or(Fault::Timeout)
    }
    fn set_mag_calibration(&mut self, _: [[f32; 3]; 3], _: [f32; 3]) {}
}

/// The next star-tracker result, or a fault.
struct FuzzStar(Option<StarResult>);

impl StarCamera for FuzzStar {
    fn read(&mut self) -> Result<StarResult, Fault> {
        self.0.take().ok_or(Fault::Timeout)
    }
}

fn config() -> AppConfig {
    AppConfig {
        filter: FilterConfig::thesis_default(),
        refs: ServiceConfig {
            field: FieldModel::Wmm,
            leap_s: 18.0,
        },
        tick_hz: 20,
        sun_every: 4,
        sun_fitted: [false; 2],
        star_every: 1,
        mag_every: 1,
        mag_noise_t: 1.25e-7,
        star_lost_s: 10.0,
        housekeeping_every: 20,
        imu_fault_limit: 5,
        star_clock_offset_s: 0.0,
    }
}

fuzz_target!(|data: &[u8]| {
    let sealed = SealedKeys {
        master: [1; 32],
        recovery: [2; 32],
    };
    let mut store = RamStore::new();
    let Some(record) = Security::provisioned_record(&sealed, &[3; 32]) else {
        return;
    };
    let _ = store.save(&record);
    let mut signer = Signer {
        spi: SPI_OPERATIONAL,
        key: [3; 32],
        next_sn: 1,
    };
    let Ok(mut app) = FlightApp::<8>::new(config(), Security::boot(sealed, &mut store)) else {
        return;
    };
    let mut hw = Hardware {
        imu: FuzzImu(None),
        sun1: Absent,
        sun2: Absent,
        star: FuzzStar(None),
    };
    let mut tm = Vec::new();
    let mut s = Script(data);
    let mut now_us: u64 = 1_000_000;
    let mut seq = 0u16;
    while let Some(op) = s.u8() {
        match op % 5 {
            0 | 1 => {
                // A tick, after a step of 1 µs to ~13 s.
                let dt = u64::from(s.u8().unwrap_or(0)) * 50_000 + 1;
                now_us = now_us.saturating_add(dt);
                // A NaN first gyro word stands for a sample whose gyros the device
                // flagged (the gyro-less mode's input); the rest of it is still read.
                hw.imu.0 = s.f32s::<6>().map(|v| ImuReading {
                    gyro: if v[0].is_nan() {
                        Err(Fault::Alarm(0x1C20))
                    } else {
                        Ok([v[0], v[1], v[2]])
                    },
                    mag_t: [v[3], v[4], v[5]],
                });
                if op % 5 == 1 {
                    let q = s.f32s::<4>();
                    let epoch = s.f32().map_or(0.0, f64::from);
                    hw.star.0 = q.map(|q| StarResult {
                        sequence: u32::from(seq),
                        return_code: 0x5C,
                        epoch_s: epoch,
                        attitude: Some(Attitude {
                            q_eci_to_body: q,
                            q_eci_to_tracker: q,
                            rate_rad_s: [0.0; 3],
                        }),
                    });
                    seq = seq.wrapping_add(1);
                }
                app.tick(now_us, &mut hw, &mut tm);
                if let Some(e) = app.filter().estimate() {
                    let n: f32 = e.q_eci_to_body.iter().map(|x| x * x).sum();
                    assert!((n - 1.0).abs() < 1e-3, "|q|² = {n} at {now_us} µs: {e:?}");
                    assert!(
                        e.gyro_bias_rad_s
                            .iter()
                            .chain(&e.sigma)
                            .all(|x| x.is_finite())
                    );
                    let p = app
                        .filter()
                        .covariance()
                        .expect("an estimate has a covariance");
                    assert!(p.iter().flatten().all(|x| x.is_finite()));
                }
                // Gyro-less telemetry: every number finite, a unit quaternion when the
                // attitude is known.
                let at = app.attitude_tm(now_us);
                if at.mode == flight::link::Mode::GyroLess {
                    let fields = at.q.iter().chain(&at.rate_rad_s).chain(&at.bias_rad_s);
                    let more = at
                        .sigma
                        .iter()
                        .chain(&at.rate_sigma_rad_s)
                        .chain(&at.bdot_t_s);
                    assert!(fields.chain(more).all(|x| x.is_finite()), "{at:?}");
                    let n: f32 = at.q.iter().map(|x| x * x).sum();
                    assert!((n - 1.0).abs() < 1e-3, "{at:?}");
                }
            }
            2 => {
                let n = usize::from(s.u8().unwrap_or(0));
                if let Some(b) = s.bytes(n) {
                    app.gps_rx(now_us, b);
                }
            }
            3 => {
                let n = usize::from(s.u8().unwrap_or(0));
                if let Some(b) = s.bytes(n) {
                    app.uplink_rx(now_us, b, &mut tm, &mut store);
                }
            }
            _ => {
                // An authenticated command: any of the command APIDs, any payload.
                let code = s.u8().unwrap_or(0) % 14;
                let apid = if code < 9 { 0x180 } else { 0x190 - 9 } + u16::from(code);
                let n = usize::from(s.u8().unwrap_or(0) % 64);
                let payload = s.bytes(n).unwrap_or(&[]).to_vec();
                let mut frame = [0u8; 256];
                if let Some(k) = signer.seal_payload(apid, seq, &payload, &mut frame) {
                    app.uplink_rx(now_us, &frame[..k], &mut tm, &mut store);
                }
                signer.next_sn = signer.next_sn.wrapping_add(1);
                seq = seq.wrapping_add(1);
            }
        }
        tm.clear();
    }
});
