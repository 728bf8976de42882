//! The interrupt-fed ring UART on the host: the "interrupt" feeds bytes, the task reads
//! them through embedded-io; lost bytes are counted and reported once, never silent;
//! the RS-485 driver-enable line frames each request.

mod common;

use std::cell::RefCell;
use std::rc::Rc;

use common::{CountingDelay, frame_ref};
use embedded_io::{Read, ReadReady, Write};
use heapless::spsc::Queue;
use sensor_drivers::ss411::{Ss411, Ss411Config};
use sensor_drivers::uart::{RingError, RingUart, Rs485Tx, RxCounters, RxFeeder};

/// A transmitter that records what it sent and when the line was flushed.
#[derive(Debug, Default, Clone)]
struct Tx(Rc<RefCell<Vec<String>>>);

impl embedded_io::ErrorType for Tx {
    type Error = core::convert::Infallible;
}

impl Write for Tx {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        self.0.borrow_mut().push(format!("tx {}", buf.len()));
        Ok(buf.len())
    }
    fn flush(&mut self) -> Result<(), Self::Error> {
        self.0.borrow_mut().push("flush".into());
        Ok(())
    }
}

/// A driver-enable pin logging its level into the same record.
#[derive(Debug)]
struct De(Rc<RefCell<Vec<String>>>);

impl embedded_hal::digital::ErrorType for De {
    type Error = core::convert::Infallible;
}

impl embedded_hal::digital::OutputPin for De {
    fn set_low(&mut self) -> Result<(), Self::Error> {
        self.0.borrow_mut().push("de low".into());
        Ok(())
    }
    fn set_high(&mut self) -> Result<(), Self::Error> {
        self.0.borrow_mut().push("de high".into());
        Ok(())
    }
}

#[test]
fn bytes_fed_by_the_interrupt_are_read_in_order() {
    let mut q: Queue<u8, 64> = Queue::new();
    let counters = RxCounters::new();
    let (p, c) = q.split();
    let mut isr = RxFeeder::new(p, &counters);
    let mut uart = RingUart::new(c, Tx::default(), &counters);
    assert!(!uart.read_ready().unwrap());
    for b in 0..40u8 {
        isr.byte(b);
    }
    let mut buf = [0u8; 16];
    let mut got = Vec::new();
    while uart.read_ready().unwrap() {
        let n = uart.read(&mut buf).unwrap();
        got.extend_from_slice(&buf[..n]);
    }
    assert_eq!(got, (0..40).collect::<Vec<u8>>());
    assert_eq!(counters.received(), 40);
    assert_eq!(counters.lost(), 0);
}

#[test]
fn a_full_ring_and_a_usart_overrun_are_counted_and_reported_once() {
    let mut q: Queue<u8, 16> = Queue::new(); // 15 bytes of room
    let counters = RxCounters::new();
    let (p, c) = q.split();
    let mut isr = RxFeeder::new(p, &counters);
    let mut uart = RingUart::new(c, Tx::default(), &counters);
    for b in 0..20u8 {
        isr.byte(b);
    }
    assert_eq!((counters.received(), counters.dropped()), (15, 5));
    let mut buf = [0u8; 32];
    assert!(uart.read_ready().unwrap());
    assert_eq!(uart.read(&mut buf), Err(RingError::Overrun));
    // Reported once; then the bytes that did arrive.
    assert_eq!(uart.read(&mut buf), Ok(15));
    assert_eq!(&buf[..15], &(0..15).collect::<Vec<u8>>()[..]);
    isr.overrun();
    assert_eq!(counters.hw_overruns(), 1);
    assert_eq!(uart.read(&mut buf), Err(RingError::Overrun));
    assert!(!uart.read_ready().unwrap());
    assert_eq!(counters.lost(), 6);
}

#[test]
fn rs485_enable_frames_each_request() {
    let log = Rc::new(RefCell::new(Vec::new()));
    let mut tx = Rs485Tx::new(Tx(log.clone()), De(log.clone()));
    tx.write_all(&[1, 2, 3]).unwrap();
    tx.write_all(&[4]).unwrap();
    tx.flush().unwrap();
    assert_eq!(
        *log.borrow(),
        ["de low", "de high", "tx 3", "tx 1", "flush", "de low"]
    );
}

/// A transmitter whose flush makes the device answer: the reply bytes arrive through
/// the interrupt's end of the ring, as on the board; a reply marked `true` comes with a
/// USART overrun part-way.
struct Answering<'a> {
    isr: RxFeeder<'a>,
    replies: Vec<(Vec<u8>, bool)>,
}

impl embedded_io::ErrorType for Answering<'_> {
    type Error = core::convert::Infallible;
}

impl Write for Answering<'_> {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        Ok(buf.len())
    }
    fn flush(&mut self) -> Result<(), Self::Error> {
        if !self.replies.is_empty() {
            let (reply, overrun) = self.replies.remove(0);
            for (i, b) in reply.into_iter().enumerate() {
                if overrun && i == 3 {
                    // The byte at 3 is lost in the USART.
                    self.isr.overrun();
                    continue;
                }
                self.isr.byte(b);
            }
        }
        Ok(())
    }
}

#[test]
fn an_nsp_exchange_runs_over_the_ring_and_fails_when_bytes_were_lost() {
    let mut q: Queue<u8, 256> = Queue::new();
    let counters = RxCounters::new();
    let (p, c) = q.split();
    let ack = frame_ref(0x11, 0x39, 0x20 | 0x08, &[]);
    let tx = Answering {
        isr: RxFeeder::new(p, &counters),
        replies: vec![(ack.clone(), false), (ack.clone(), true), (ack, false)],
    };
    let uart = RingUart::new(c, tx, &counters);
    let mut s = Ss411::new(uart, CountingDelay::default(), Ss411Config::default());
    assert_eq!(s.start_measurement(), Ok(()));
    // A byte lost in the USART: the exchange fails with the UART's error, at once.
    assert_eq!(
        s.start_measurement(),
        Err(sensor_drivers::Error::Io(RingError::Overrun))
    );
    assert_eq!(counters.hw_overruns(), 1);
    // The next exchange drains the remains and works.
    assert_eq!(s.start_measurement(), Ok(()));
}

#[test]
fn two_drivers_share_one_bus() {
    use sensor_drivers::uart::SharedUart;
    use std::cell::RefCell as Cell2;
    // Both sun sensors on one scripted bus: each exchange finds its own reply.
    let replies = vec![
        frame_ref(0x11, 0x39, 0x20 | 0x08, &[]),
        frame_ref(0x11, 0x3A, 0x20 | 0x08, &[]),
    ];
    let bus = Cell2::new(common::MockUart::new(replies, 4));
    let cfg = |address| Ss411Config {
        address,
        ..Ss411Config::default()
    };
    let mut a = Ss411::new(SharedUart::new(&bus), CountingDelay::default(), cfg(0x39));
    let mut b = Ss411::new(SharedUart::new(&bus), CountingDelay::default(), cfg(0x3A));
    assert_eq!(a.start_measurement(), Ok(()));
    assert_eq!(b.start_measurement(), Ok(()));
    let w = bus.borrow().written.clone();
    // The two requests went out on the same wire, addressed 0x39 then 0x3A.
    assert_eq!(w.iter().filter(|&&x| x == 0xC0).count(), 4);
    // A handle that finds the bus taken gets `Busy`, not a panic.
    let held = bus.borrow_mut();
    let mut c = SharedUart::new(&bus);
    assert_eq!(
        embedded_io::Write::write(&mut c, &[1]),
        Err(sensor_drivers::uart::SharedError::Busy)
    );
    drop(held);
}
