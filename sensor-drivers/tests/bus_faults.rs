//! What a real bus does to the drivers: reply deadlines on a monotonic clock, bad or
//! unrelated frames skipped until the deadline, a babbling bus bounded, stale star
//! results refused, and the ADIS16405's stall following its sample mode. Replies are
//! built by the tests' own encoder (`common::frame_ref`).

mod common;

use std::cell::Cell;
use std::rc::Rc;

use common::{CountingDelay, MockUart, frame_ref};
use embedded_hal_mock::eh1::delay::{CheckedDelay, Transaction as D};
use embedded_hal_mock::eh1::spi::{Mock, Transaction as T};
use sensor_drivers::Error;
use sensor_drivers::adis16405::{Adis16405, TimeBase, Timing};
use sensor_drivers::nsp::FrameError;
use sensor_drivers::ss411::{Ss411, Ss411Config};
use sensor_drivers::star_tracker::{StarTracker, StarTrackerConfig};

const HOST: u8 = 0x11;
const SS: u8 = 0x39;
const ST: u8 = 0x0E;
const ACK: u8 = 0x20;

fn ss411(replies: Vec<Vec<u8>>) -> Ss411<MockUart, CountingDelay> {
    Ss411::new(
        MockUart::new(replies, 5),
        CountingDelay::default(),
        Ss411Config::default(),
    )
}

#[test]
fn a_bad_crc_frame_is_skipped_and_the_good_reply_after_it_taken() {
    let mut bad = frame_ref(HOST, SS, ACK | 0x08, &[]);
    bad[3] ^= 0x40;
    let mut reply = bad;
    reply.extend(frame_ref(HOST, SS, ACK | 0x08, &[]));
    assert_eq!(ss411(vec![reply]).start_measurement(), Ok(()));
}

#[test]
fn replies_from_other_devices_or_to_other_commands_are_skipped() {
    let mut reply = frame_ref(HOST, 0x3A, ACK | 0x08, &[]); // another sun sensor
    reply.extend(frame_ref(HOST, SS, ACK | 0x07, &[0, 0])); // a telemetry reply
    reply.extend(frame_ref(HOST, SS, ACK | 0x08, &[]));
    assert_eq!(ss411(vec![reply]).start_measurement(), Ok(()));
}

#[test]
fn with_nothing_good_the_last_skipped_frame_is_the_error_at_the_deadline() {
    let mut reply = frame_ref(HOST, SS, ACK | 0x07, &[0, 0]);
    reply.extend(frame_ref(HOST, 0x3A, ACK | 0x08, &[]));
    let mut s = ss411(vec![reply]);
    assert_eq!(
        s.start_measurement(),
        Err(Error::WrongAddress {
            expected: SS,
            got: 0x3A
        })
    );
    // It waited for the whole 50 ms budget first.
    let (_, d) = s.release();
    assert_eq!(d.ns, 50_000_000);
    // A NACK from the device polled is its answer: no waiting.
    let mut s = ss411(vec![frame_ref(HOST, SS, 0x08, &[])]);
    assert_eq!(s.start_measurement(), Err(Error::Nack { command: 0x08 }));
    assert_eq!(s.release().1.ns, 0);
}

#[test]
fn the_deadline_is_on_the_clock_not_on_the_time_slept() {
    // A clock that moves 1 ms at every look (time passing on the bus and in other
    // tasks): the 50 ms deadline comes after ~50 looks, having slept ~10 ms.
    let t = Rc::new(Cell::new(0u64));
    let clock = {
        let t = t.clone();
        move || {
            t.set(t.get() + 1_000);
            t.get()
        }
    };
    let mut s = Ss411::with_clock(
        MockUart::new(vec![], 5),
        CountingDelay::default(),
        clock,
        Ss411Config::default(),
    );
    assert_eq!(s.start_measurement(), Err(Error::Timeout));
    assert!(
        (50_000..=52_000).contains(&t.get()),
        "clock at {} µs",
        t.get()
    );
    let slept = s.release().1.ns;
    assert!(slept < 11_000_000, "slept {slept} ns");
}

#[test]
fn a_babbling_bus_cannot_hold_an_exchange() {
    // 20 000 bytes of frames for another host arrive: the exchange stops after its
    // byte budget, having slept nothing.
    let other: Vec<u8> = (0..400)
        .flat_map(|_| frame_ref(0x12, SS, ACK | 0x08, &[0; 40]))
        .collect();
    let mut s = ss411(vec![other]);
    assert_eq!(s.start_measurement(), Err(Error::Timeout));
    assert_eq!(s.release().1.ns, 0);
    // A stream of broken frames: the frame error, at the byte budget.
    let mut broken = frame_ref(HOST, SS, ACK | 0x08, &[0; 40]);
    broken[6] ^= 0x01;
    let junk: Vec<u8> = (0..400).flat_map(|_| broken.clone()).collect();
    assert_eq!(
        ss411(vec![junk]).start_measurement(),
        Err(Error::Frame(FrameError::Crc))
    );
}

fn star_payload(seq: u32, epoch: f64) -> Vec<u8> {
    let mut d = Vec::new();
    d.extend(seq.to_le_bytes());
    d.extend(0x5Cu32.to_le_bytes());
    for c in [1.0f64, 0.0, 0.0, 0.0] {
        d.extend(c.to_le_bytes());
    }
    for c in [0.0f64; 3] {
        d.extend(c.to_le_bytes());
    }
    d.extend(epoch.to_le_bytes());
    d
}

#[test]
fn a_star_result_with_the_last_sequence_number_is_stale() {
    let r = |seq, epoch| frame_ref(HOST, ST, ACK | 0x0D, &star_payload(seq, epoch));
    let mut t = StarTracker::new(
        MockUart::new(vec![r(7, 10.0), r(7, 10.0), r(8, 11.0)], 9),
        CountingDelay::default(),
        StarTrackerConfig::default(),
    );
    assert_eq!(t.read_result().unwrap().sequence, 7);
    assert_eq!(t.read_result(), Err(Error::StaleResult { sequence: 7 }));
    let third = t.read_result().unwrap();
    assert_eq!((third.sequence, third.epoch_s), (8, 11.0));
}

#[test]
fn register_reads_send_zeros_and_stall_by_sample_mode() {
    // Verify (two reads, normal mode: 50 µs after each frame); SMPL_PRD = 0x81 (long
    // time base: low-power mode); then a DIAG_STAT read stalls 75 µs per frame.
    let frame = |tx: Vec<u8>, rx: Option<Vec<u8>>| {
        let mut v = vec![T::transaction_start()];
        v.push(match rx {
            None => T::write_vec(tx),
            Some(rx) => T::transfer(tx, rx),
        });
        v.push(T::transaction_end());
        v
    };
    let mut script = Vec::new();
    for (addr, value) in [(0x36u8, 0x0001u16), (0x56, 0x4015), (0x38, 0x0402)] {
        script.extend(frame(vec![addr, 0x00], None));
        script.extend(frame(vec![0x00, 0x00], Some(value.to_be_bytes().to_vec())));
    }
    script.extend(frame(vec![0x80 | 0x36, 0x81], None));
    script.extend(frame(vec![0x80 | 0x37, 0x00], None));
    script.extend(frame(vec![0x3C, 0x00], None));
    script.extend(frame(vec![0x00, 0x00], Some(vec![0x00, 0x00])));
    // SMPL_PRD read with the longest stall (mode not yet known), two reads in normal
    // mode, the SMPL_PRD write's two frames with the low-power stall (the mode changes
    // with its first byte), then the read.
    let mut delays: Vec<D> = vec![D::delay_us(75); 2];
    delays.extend((0..4).map(|_| D::delay_us(50)));
    delays.extend((0..4).map(|_| D::delay_us(75)));
    let mut dev = Adis16405::new(
        Mock::new(&script),
        CheckedDelay::new(&delays),
        Timing::default(),
    )
    .verify()
    .map_err(|(_, e)| e)
    .unwrap();
    assert_eq!(dev.max_sclk_hz(), 1_000_000);
    dev.set_sample_period(TimeBase::Long, 1).unwrap();
    assert_eq!(dev.stall_us(), 75);
    assert_eq!(dev.max_sclk_hz(), 300_000);
    dev.read_diag().unwrap();
    let (mut spi, mut delay) = dev.release();
    spi.done();
    delay.done();
}
