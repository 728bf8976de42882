//! The transmit path against a transmitter that behaves as an STM32 USART under
//! stm32f4xx-hal 0.23: one byte in the shift register and one in the data register,
//! each byte 10 bit times at the baud, and `write` returning how many bytes found the
//! data register empty — `Ok(0)` while it is full. Frames must arrive whole and in
//! order, nothing may panic, and a transmitter that stops is a typed time-out.

mod common;

use std::cell::{Cell, RefCell};
use std::rc::Rc;

use common::frame_ref;
use embedded_io::{ErrorKind, Read, ReadReady, Write};
use sensor_drivers::Error;
use sensor_drivers::clock::Clock;
use sensor_drivers::nsp::{Command, Link, LinkConfig};
use sensor_drivers::paced_tx::{PacedTx, TxConfig, TxError};

/// Virtual time in ns, shared by the transmitter, the delay and the clock.
#[derive(Clone, Debug, Default)]
struct Time(Rc<Cell<u64>>);

impl embedded_hal::delay::DelayNs for Time {
    fn delay_ns(&mut self, ns: u32) {
        self.0.set(self.0.get() + u64::from(ns));
    }
}

impl Clock for Time {
    fn now_us(&mut self) -> u64 {
        self.0.get() / 1_000
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Broken;

impl embedded_io::Error for Broken {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Other
    }
}

/// The USART double. `fail_at`: the byte index whose write reports an error once;
/// `stop_at`: from this byte on the transmitter takes nothing (a clock stopped).
#[derive(Debug)]
struct Usart {
    time: Time,
    byte_ns: u64,
    /// When the shift register finishes the last byte accepted.
    busy_until: u64,
    sent: Rc<RefCell<Vec<(u64, u8)>>>,
    fail_at: Option<usize>,
    stop_at: Option<usize>,
    zero_returns: usize,
    /// Replies the far end sends after each complete request frame.
    replies: Vec<Vec<u8>>,
    rx: Vec<u8>,
}

impl Usart {
    fn new(time: &Time, baud: u64) -> Usart {
        Usart {
            time: time.clone(),
            byte_ns: 10 * 1_000_000_000 / baud,
            busy_until: 0,
            sent: Rc::default(),
            fail_at: None,
            stop_at: None,
            zero_returns: 0,
            replies: Vec::new(),
            rx: Vec::new(),
        }
    }

    /// The data register is empty: at most one byte left in the shift register.
    fn txe(&self) -> bool {
        self.busy_until <= self.time.0.get() + self.byte_ns
    }
}

impl embedded_io::ErrorType for Usart {
    type Error = Broken;
}

impl Write for Usart {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Broken> {
        let mut taken = 0;
        for &b in buf {
            let index = self.sent.borrow().len();
            if self.fail_at == Some(index) {
                self.fail_at = None;
                return Err(Broken);
            }
            if self.stop_at.is_some_and(|s| index >= s) || !self.txe() {
                break;
            }
            let now = self.time.0.get();
            self.busy_until = self.busy_until.max(now) + self.byte_ns;
            self.sent.borrow_mut().push((self.busy_until, b));
            taken += 1;
            if b == 0xC0 && index > 0 && !self.replies.is_empty() {
                let r = self.replies.remove(0);
                self.rx.extend(r);
            }
        }
        if taken == 0 {
            self.zero_returns += 1;
        }
        Ok(taken)
    }

    /// Waits for transmission complete, as the HAL's blocking flush does.
    fn flush(&mut self) -> Result<(), Broken> {
        let now = self.time.0.get();
        self.time.0.set(now.max(self.busy_until));
        Ok(())
    }
}

impl Read for Usart {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Broken> {
        let n = buf.len().min(self.rx.len());
        buf[..n].copy_from_slice(&self.rx[..n]);
        self.rx.drain(..n);
        Ok(n)
    }
}

impl ReadReady for Usart {
    fn read_ready(&mut self) -> Result<bool, Broken> {
        Ok(!self.rx.is_empty())
    }
}

fn paced(time: &Time, uart: Usart) -> PacedTx<Usart, Time, Time> {
    PacedTx::new(
        uart,
        time.clone(),
        time.clone(),
        TxConfig::for_baud(115_200),
    )
}

#[test]
fn the_double_is_as_strict_as_the_hal() {
    // Two bytes (shift register and data register), then nothing until a byte time
    // has passed.
    let time = Time::default();
    let mut u = Usart::new(&time, 115_200);
    assert_eq!(u.write(&[1, 2, 3, 4]), Ok(2));
    assert_eq!(u.write(&[3, 4]), Ok(0));
    time.0.set(u.byte_ns);
    assert_eq!(u.write(&[3, 4]), Ok(1));
}

#[test]
fn a_frame_goes_out_whole_in_order_at_the_baud() {
    let time = Time::default();
    let uart = Usart::new(&time, 115_200);
    let sent = uart.sent.clone();
    let byte_ns = uart.byte_ns;
    let mut tx = paced(&time, uart);
    let frame: Vec<u8> = (0..300u32).map(|i| (i * 7 % 251) as u8).collect();
    tx.write_all(&frame)
        .expect("no time-out on a working transmitter");
    tx.flush().unwrap();
    let got: Vec<u8> = sent.borrow().iter().map(|&(_, b)| b).collect();
    assert_eq!(got, frame);
    assert!(
        tx.inner_mut().zero_returns > 100,
        "the double did push back"
    );
    // The line was busy for 300 byte times; the pacing added at most a poll per byte.
    let elapsed = time.0.get();
    let poll_ns = u64::from(TxConfig::for_baud(115_200).poll_us) * 1_000;
    assert!(elapsed >= 300 * byte_ns, "{elapsed} ns");
    assert!(elapsed <= 300 * (byte_ns + poll_ns), "{elapsed} ns");
    // Bytes leave the shift register one byte time apart, never closer.
    for w in sent.borrow().windows(2) {
        assert!(w[1].0 - w[0].0 >= byte_ns);
    }
    assert_eq!(tx.timeouts(), 0);
}

#[test]
fn a_transmitter_that_stops_is_a_typed_time_out_not_a_panic() {
    let time = Time::default();
    let mut uart = Usart::new(&time, 115_200);
    uart.stop_at = Some(10);
    let sent = uart.sent.clone();
    let mut tx = paced(&time, uart);
    let r = tx.write_all(&[0x55; 64]);
    assert_eq!(r, Err(TxError::Timeout));
    assert_eq!(sent.borrow().len(), 10);
    assert_eq!(tx.timeouts(), 1);
    // It waited its stall time-out past the last byte, and not much more.
    let cfg = TxConfig::for_baud(115_200);
    let waited_us = time.0.get() / 1_000;
    assert!(waited_us >= u64::from(cfg.stall_timeout_us));
    assert!(waited_us <= u64::from(cfg.stall_timeout_us) + 10 * 87 + 2 * u64::from(cfg.poll_us));
    assert_eq!(
        embedded_io::Error::kind(&TxError::<Broken>::Timeout),
        ErrorKind::TimedOut
    );
}

#[test]
fn a_transmitter_error_is_passed_up_with_the_bytes_before_it_sent() {
    let time = Time::default();
    let mut uart = Usart::new(&time, 115_200);
    uart.fail_at = Some(5);
    let sent = uart.sent.clone();
    let mut tx = paced(&time, uart);
    assert_eq!(tx.write_all(&[9; 20]), Err(TxError::Tx(Broken)));
    assert_eq!(sent.borrow().len(), 5);
    // The next frame goes out whole.
    tx.write_all(&[1, 2, 3]).unwrap();
    assert_eq!(sent.borrow().len(), 8);
}

#[test]
fn an_nsp_exchange_over_the_strict_transmitter_completes() {
    // The link's own write loop rides out Ok(0) with or without the adapter.
    let reply = frame_ref(0x11, 0x39, 0x20, &[0xAB, 0xCD]);
    for with_adapter in [false, true] {
        let time = Time::default();
        let mut uart = Usart::new(&time, 115_200);
        uart.replies.push(reply.clone());
        let sent = uart.sent.clone();
        if with_adapter {
            let mut link = Link::with_clock(
                paced(&time, uart),
                time.clone(),
                time.clone(),
                LinkConfig::default(),
            );
            let r = link.transact(0x39, Command::Ping, &[1, 2, 3, 4, 5, 6, 7, 8]);
            assert_eq!(r.as_deref(), Ok(&[0xAB, 0xCD][..]));
        } else {
            let mut link =
                Link::with_clock(uart, time.clone(), time.clone(), LinkConfig::default());
            let r = link.transact(0x39, Command::Ping, &[1, 2, 3, 4, 5, 6, 7, 8]);
            assert_eq!(r.as_deref(), Ok(&[0xAB, 0xCD][..]));
        }
        // The whole request went out, in order, before the reply came.
        let frame: Vec<u8> = sent.borrow().iter().map(|&(_, b)| b).collect();
        assert_eq!(
            frame,
            frame_ref(0x39, 0x11, 0x80, &[1, 2, 3, 4, 5, 6, 7, 8])
        );
    }
}

#[test]
fn an_nsp_request_into_a_dead_transmitter_times_out() {
    let time = Time::default();
    let mut uart = Usart::new(&time, 115_200);
    uart.stop_at = Some(3);
    let mut link = Link::with_clock(uart, time.clone(), time.clone(), LinkConfig::default());
    assert_eq!(link.transact(0x39, Command::Ping, &[]), Err(Error::Timeout));
    let mut uart = Usart::new(&time, 115_200);
    uart.stop_at = Some(3);
    let mut link = Link::with_clock(
        paced(&time, uart),
        time.clone(),
        time.clone(),
        LinkConfig::default(),
    );
    assert_eq!(
        link.transact(0x39, Command::Ping, &[]),
        Err(Error::Io(TxError::Timeout))
    );
}
