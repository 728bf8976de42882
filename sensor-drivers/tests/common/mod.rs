//! A scripted UART for the NSP drivers: each `flush()` (the end of a request) moves the
//! next scripted reply into the receive queue, which `read` hands out a few bytes at a
//! time so replies arrive split across reads.
#![allow(dead_code)]

use std::collections::VecDeque;

/// CRC-16/MCRF4XX, bit by bit, written again here from its definition (reflected
/// 0x1021 = 0x8408, init 0xFFFF, no final XOR).
pub fn crc_ref(data: &[u8]) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &b in data {
        for i in 0..8 {
            let bit = ((b >> i) & 1) as u16 ^ (crc & 1);
            crc >>= 1;
            if bit != 0 {
                crc ^= 0x8408;
            }
        }
    }
    crc
}

/// SLIP-encode a body (escapes 0xC0 → DB DC, 0xDB → DB DD) between two 0xC0.
pub fn slip_ref(body: &[u8]) -> Vec<u8> {
    let mut out = vec![0xC0];
    for &b in body {
        match b {
            0xC0 => out.extend([0xDB, 0xDC]),
            0xDB => out.extend([0xDB, 0xDD]),
            _ => out.push(b),
        }
    }
    out.push(0xC0);
    out
}

/// A whole NSP frame: `[dest][src][mcf][data][crc lo][crc hi]`, SLIP-encoded.
pub fn frame_ref(dest: u8, src: u8, mcf: u8, data: &[u8]) -> Vec<u8> {
    let mut body = vec![dest, src, mcf];
    body.extend_from_slice(data);
    let crc = crc_ref(&body);
    body.extend([(crc & 0xFF) as u8, (crc >> 8) as u8]);
    slip_ref(&body)
}

/// The UART's error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UartError;

impl embedded_io::Error for UartError {
    fn kind(&self) -> embedded_io::ErrorKind {
        embedded_io::ErrorKind::Other
    }
}

/// Scripted UART.
#[derive(Debug, Default)]
pub struct MockUart {
    /// Bytes written by the driver.
    pub written: Vec<u8>,
    /// Replies, one per flushed request.
    pub replies: VecDeque<Vec<u8>>,
    rx: VecDeque<u8>,
    /// Bytes per `read`.
    pub chunk: usize,
}

impl MockUart {
    /// With replies delivered `chunk` bytes per read.
    pub fn new(replies: Vec<Vec<u8>>, chunk: usize) -> MockUart {
        MockUart {
            written: Vec::new(),
            replies: replies.into(),
            rx: VecDeque::new(),
            chunk,
        }
    }
}

impl embedded_io::ErrorType for MockUart {
    type Error = UartError;
}

impl embedded_io::Read for MockUart {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, UartError> {
        let n = self.chunk.min(buf.len()).min(self.rx.len());
        for b in buf.iter_mut().take(n) {
            *b = self.rx.pop_front().unwrap();
        }
        Ok(n)
    }
}

impl embedded_io::ReadReady for MockUart {
    fn read_ready(&mut self) -> Result<bool, UartError> {
        Ok(!self.rx.is_empty())
    }
}

impl embedded_io::Write for MockUart {
    fn write(&mut self, buf: &[u8]) -> Result<usize, UartError> {
        self.written.extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), UartError> {
        if let Some(r) = self.replies.pop_front() {
            self.rx.extend(r);
        }
        Ok(())
    }
}

/// A delay that only counts.
#[derive(Debug, Default)]
pub struct CountingDelay {
    /// Total ns waited.
    pub ns: u64,
}

impl embedded_hal::delay::DelayNs for CountingDelay {
    fn delay_ns(&mut self, ns: u32) {
        self.ns += u64::from(ns);
    }
}
