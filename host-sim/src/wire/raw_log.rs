//! Raw byte logs: what crossed the board's wires, with time stamps, and the flight
//! application run again on it through the production drivers.
//!
//! `run --raw-log` writes `raw.log`, one record per line, in the order things happened:
//!
//! ```text
//! t_us,stream,tx,rx
//! 0,uplink,,<hex>          telecommand bytes received before the tick
//! 50000,gps,,<hex>         GPS receiver UART bytes (NovAtel BESTXYZB)
//! 50000,tick,,             the application's tick (IMU data-ready) at this board time
//! 50000,adis,<hex>,<hex>   one SPI transaction with the ADIS16405: MOSI, MISO
//! 50000,nsp,<hex>,<hex>    one NSP exchange on the RS-485 pair: the bytes of one
//!                          write, then every byte read until the next write
//! ```
//!
//! `t_us` is board time, µs; `adis` and `nsp` records carry the time of the tick they
//! happened in; an SPI transaction the device refused has `rx` `ERR`. A header line
//! `#! adis_mag_calibration m11 … m33 b1 b2 b3` keeps the IMU set-up's magnetometer
//! calibration (matrix row-major, bias T), part of the configuration the drivers were
//! given. [`replay`] feeds the records back: the uplink and GPS bytes to the
//! application as the firmware does, each tick to the application with the
//! production ADIS16405, SS-411 and star-tracker drivers on replay devices that answer
//! from the log — and check that the drivers send what the log says they sent.

use std::cell::RefCell;
use std::path::Path;
use std::rc::Rc;

use embedded_hal::spi::{ErrorType, Operation, SpiDevice};

/// What a record is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// A tick of the application.
    Tick,
    /// GPS receiver bytes.
    Gps,
    /// Telecommand bytes.
    Uplink,
    /// An SPI transaction with the IMU.
    Adis,
    /// An NSP exchange.
    Nsp,
}

impl Stream {
    fn name(self) -> &'static str {
        match self {
            Stream::Tick => "tick",
            Stream::Gps => "gps",
            Stream::Uplink => "uplink",
            Stream::Adis => "adis",
            Stream::Nsp => "nsp",
        }
    }
}

/// One line of a raw log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Record {
    /// Board time, µs.
    pub t_us: u64,
    /// What it is.
    pub stream: Stream,
    /// Bytes the board sent (MOSI, NSP request).
    pub tx: Vec<u8>,
    /// Bytes the board received.
    pub rx: Vec<u8>,
    /// The transaction failed (SPI only).
    pub err: bool,
    /// Line in the file it was read from (0 when recorded).
    pub line: usize,
}

/// A log being recorded, or read back.
#[derive(Debug, Default, Clone)]
pub struct RawLog {
    /// The records so far.
    pub records: Vec<Record>,
    /// Board time of the tick under way, µs.
    pub now_us: u64,
    /// The magnetometer calibration of the IMU set-up: matrix row-major, bias T.
    pub mag_calibration: Option<([[f32; 3]; 3], [f32; 3])>,
}

impl RawLog {
    /// Append a record of `stream` at the current tick time.
    pub fn push(&mut self, stream: Stream, tx: &[u8], rx: &[u8]) {
        self.records.push(Record {
            t_us: self.now_us,
            stream,
            tx: tx.to_vec(),
            rx: rx.to_vec(),
            err: false,
            line: 0,
        });
    }
}

/// A log shared between the recording devices and the loop.
pub type Tap = Rc<RefCell<RawLog>>;

/// A device with its traffic recorded when `tap` is set.
#[derive(Debug)]
pub struct Tapped<D> {
    /// The device.
    pub inner: D,
    /// Where its traffic goes, if anywhere.
    pub tap: Option<Tap>,
    /// A UART request is being written (no flush since its first byte).
    request_open: bool,
}

impl<D> Tapped<D> {
    /// `inner`, recorded into `tap` when given.
    pub fn new(inner: D, tap: Option<Tap>) -> Tapped<D> {
        Tapped {
            inner,
            tap,
            request_open: false,
        }
    }
}

impl<D: ErrorType> ErrorType for Tapped<D> {
    type Error = D::Error;
}

/// The bytes a transaction sends (MOSI), in order.
pub(crate) fn mosi(ops: &[Operation<'_, u8>]) -> Vec<u8> {
    let mut tx = Vec::new();
    for op in ops {
        match op {
            Operation::Write(w) | Operation::Transfer(_, w) => tx.extend_from_slice(w),
            Operation::TransferInPlace(b) => tx.extend_from_slice(b),
            Operation::Read(_) | Operation::DelayNs(_) => {}
        }
    }
    tx
}

/// The bytes a transaction received (MISO), in order, once it has run.
fn miso(ops: &[Operation<'_, u8>]) -> Vec<u8> {
    let mut rx = Vec::new();
    for op in ops {
        match op {
            Operation::Read(r) | Operation::Transfer(r, _) | Operation::TransferInPlace(r) => {
                rx.extend_from_slice(r);
            }
            Operation::Write(_) | Operation::DelayNs(_) => {}
        }
    }
    rx
}

impl<D: SpiDevice> SpiDevice for Tapped<D> {
    fn transaction(&mut self, ops: &mut [Operation<'_, u8>]) -> Result<(), Self::Error> {
        let Some(tap) = self.tap.clone() else {
            return self.inner.transaction(ops);
        };
        let tx = mosi(ops);
        let result = self.inner.transaction(ops);
        let rx = miso(ops);
        let mut log = tap.borrow_mut();
        log.push(Stream::Adis, &tx, &rx);
        if let Some(r) = log.records.last_mut() {
            r.err = result.is_err();
        }
        result
    }
}

impl<D: embedded_io::ErrorType> embedded_io::ErrorType for Tapped<D> {
    type Error = D::Error;
}

impl<D: embedded_io::Write> embedded_io::Write for Tapped<D> {
    /// A request reaches the bus in as many writes as the USART takes it in; they are
    /// one exchange's request until the driver's flush ends it.
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        let n = self.inner.write(buf)?;
        if let Some(tap) = &self.tap {
            let mut log = tap.borrow_mut();
            let open = self.request_open
                && log
                    .records
                    .last()
                    .is_some_and(|r| r.stream == Stream::Nsp && r.rx.is_empty());
            match log.records.last_mut() {
                Some(r) if open => r.tx.extend_from_slice(&buf[..n]),
                _ => log.push(Stream::Nsp, &buf[..n], &[]),
            }
            self.request_open = true;
        }
        Ok(n)
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        self.request_open = false;
        self.inner.flush()
    }
}

impl<D: embedded_io::Read> embedded_io::Read for Tapped<D> {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        let n = self.inner.read(buf)?;
        if let Some(tap) = &self.tap {
            let mut log = tap.borrow_mut();
            if !log.records.iter().any(|r| r.stream == Stream::Nsp) {
                // Bytes before the first request: an exchange with nothing sent.
                log.push(Stream::Nsp, &[], &[]);
            }
            if let Some(r) = log
                .records
                .iter_mut()
                .rev()
                .find(|r| r.stream == Stream::Nsp)
            {
                r.rx.extend_from_slice(&buf[..n]);
            }
        }
        Ok(n)
    }
}

impl<D: embedded_io::ReadReady> embedded_io::ReadReady for Tapped<D> {
    fn read_ready(&mut self) -> Result<bool, Self::Error> {
        self.inner.read_ready()
    }
}

pub(crate) fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn unhex(s: &str) -> Option<Vec<u8>> {
    if !s.len().is_multiple_of(2) || !s.is_ascii() {
        return None;
    }
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).ok())
        .collect()
}

/// Write `log` as `raw.log` text into `path`.
pub fn write(path: &Path, log: &RawLog) -> std::io::Result<()> {
    use std::io::Write;
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(
        w,
        "# raw.log: the board's wire traffic; t_us board time, µs; stream tick, gps, uplink (rx: bytes received), adis (one SPI transaction: tx MOSI, rx MISO, ERR if refused), nsp (one exchange: tx the request, rx every byte received until the next); bytes as hex"
    )?;
    if let Some((m, b)) = log.mag_calibration {
        let v: Vec<String> = m
            .iter()
            .flatten()
            .chain(b.iter())
            .map(f32::to_string)
            .collect();
        writeln!(w, "#! adis_mag_calibration {}", v.join(" "))?;
    }
    writeln!(w, "t_us,stream,tx,rx")?;
    for r in &log.records {
        let rx = if r.err { "ERR".to_string() } else { hex(&r.rx) };
        writeln!(w, "{},{},{},{}", r.t_us, r.stream.name(), hex(&r.tx), rx)?;
    }
    w.flush()
}

/// Read a raw log; a bad line is an error with the file, line and field.
pub fn read(path: &Path) -> Result<RawLog, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut log = RawLog::default();
    let mut header = false;
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        let at = |what: String| format!("{}:{n}: {what}", path.display());
        if let Some(rest) = line.strip_prefix("#! adis_mag_calibration") {
            let v: Result<Vec<f32>, _> = rest.split_whitespace().map(str::parse).collect();
            match v {
                Ok(v) if v.len() == 12 => {
                    let m = core::array::from_fn(|r| core::array::from_fn(|c| v[3 * r + c]));
                    log.mag_calibration = Some((m, [v[9], v[10], v[11]]));
                }
                _ => return Err(at("adis_mag_calibration needs 12 numbers".into())),
            }
            continue;
        }
        if line.starts_with('#') || line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if !header {
            if f != ["t_us", "stream", "tx", "rx"] {
                return Err(at(format!("header `{line}`, expected `t_us,stream,tx,rx`")));
            }
            header = true;
            continue;
        }
        if f.len() != 4 {
            return Err(at(format!("{} fields, expected 4", f.len())));
        }
        let t_us: u64 = f[0]
            .parse()
            .map_err(|_| at(format!("column `t_us`: `{}` is not a whole number", f[0])))?;
        let stream = match f[1] {
            "tick" => Stream::Tick,
            "gps" => Stream::Gps,
            "uplink" => Stream::Uplink,
            "adis" => Stream::Adis,
            "nsp" => Stream::Nsp,
            other => {
                return Err(at(format!(
                    "column `stream`: `{other}` is not tick, gps, uplink, adis or nsp"
                )));
            }
        };
        let bytes = |k: usize, name: &str| {
            unhex(f[k]).ok_or_else(|| at(format!("column `{name}`: `{}` is not hex bytes", f[k])))
        };
        let err = stream == Stream::Adis && f[3] == "ERR";
        let rx = if err { Vec::new() } else { bytes(3, "rx")? };
        if let Some(prev) = log.records.last()
            && t_us < prev.t_us
        {
            return Err(at(format!(
                "column `t_us`: {t_us} is before the record before it ({})",
                prev.t_us
            )));
        }
        log.records.push(Record {
            t_us,
            stream,
            tx: bytes(2, "tx")?,
            rx,
            err,
            line: n,
        });
    }
    if !header {
        return Err(format!("{}: no header line", path.display()));
    }
    Ok(log)
}
