//! USART3 as the application's GPS port: paced writes (never `Ok(0)` upwards) and a
//! baud rate the GPS bring-up can change (`flight::gps_setup`). A baud change rebuilds
//! the USART: the receive half is taken from the receive interrupt's resource under
//! its lock, joined with the transmit half, released, and set up again at the new
//! rate with its receive interrupt on.

use flight::gps_setup::GpsPort;
use sensor_drivers::paced_tx::{PacedTx, TxConfig, TxError, WholeWrite};
use stm32f4xx_hal::pac::USART3;
use stm32f4xx_hal::prelude::*;
use stm32f4xx_hal::rcc::Rcc;
use stm32f4xx_hal::serial::{self, Rx, Serial, Tx};

use crate::board::{CycleClock, CycleDelay};

type Paced = PacedTx<Tx<USART3>, CycleDelay, CycleClock>;

/// Why a GPS write failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GpsPortError {
    /// A baud change failed part way: the USART is gone until the next reset.
    Lost,
    /// The transmitter's error or time-out.
    Tx(TxError<serial::Error>),
}

impl embedded_io::Error for GpsPortError {
    fn kind(&self) -> embedded_io::ErrorKind {
        match self {
            GpsPortError::Lost => embedded_io::ErrorKind::NotConnected,
            GpsPortError::Tx(e) => embedded_io::Error::kind(e),
        }
    }
}

/// The transmit half and what a rebuild needs; the receive half stays with the
/// interrupt, reached through `rx` (an RTIC lock).
pub struct BoardGps<'a, M> {
    tx: Option<Paced>,
    rx: M,
    rcc: &'a mut Rcc,
    baud: u32,
}

impl<M> core::fmt::Debug for BoardGps<'_, M> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("BoardGps")
            .field("baud", &self.baud)
            .field("up", &self.tx.is_some())
            .finish()
    }
}

/// The 8N1 configuration at `baud`.
pub fn uart_config(baud: u32) -> serial::config::Config {
    serial::config::Config::default().baudrate(baud.bps())
}

fn paced(tx: Tx<USART3>, baud: u32) -> Paced {
    PacedTx::new(
        tx,
        CycleDelay,
        CycleClock::default(),
        TxConfig::for_baud(baud),
    )
}

impl<'a, M> BoardGps<'a, M>
where
    M: rtic::Mutex<T = Option<Rx<USART3>>>,
{
    /// The port on `tx` at `baud`, its receive half behind `rx`.
    pub fn new(tx: Tx<USART3>, rx: M, rcc: &'a mut Rcc, baud: u32) -> Self {
        BoardGps {
            tx: Some(paced(tx, baud)),
            rx,
            rcc,
            baud,
        }
    }

    fn rebuild(&mut self, baud: u32) -> bool {
        let Some(tx) = self.tx.take() else {
            return false;
        };
        let rcc = &mut *self.rcc;
        let rebuilt = self.rx.lock(|slot| {
            let rx = slot.take()?;
            let (usart, (Some(tp), Some(rp))) = rx.join(tx.into_inner()).release() else {
                return None;
            };
            let (t, mut r) = Serial::new(usart, (tp, rp), uart_config(baud), rcc)
                .ok()?
                .split();
            r.listen();
            *slot = Some(r);
            Some(t)
        });
        match rebuilt {
            Some(t) => {
                self.tx = Some(paced(t, baud));
                self.baud = baud;
                true
            }
            None => false,
        }
    }
}

impl<M> embedded_io::ErrorType for BoardGps<'_, M> {
    type Error = GpsPortError;
}

impl<M> embedded_io::Write for BoardGps<'_, M> {
    fn write(&mut self, buf: &[u8]) -> Result<usize, GpsPortError> {
        let tx = self.tx.as_mut().ok_or(GpsPortError::Lost)?;
        tx.write(buf).map_err(GpsPortError::Tx)
    }

    fn flush(&mut self) -> Result<(), GpsPortError> {
        let tx = self.tx.as_mut().ok_or(GpsPortError::Lost)?;
        tx.flush().map_err(GpsPortError::Tx)
    }
}

impl<M> WholeWrite for BoardGps<'_, M> {}

impl<M> GpsPort for BoardGps<'_, M>
where
    M: rtic::Mutex<T = Option<Rx<USART3>>>,
{
    fn set_baud(&mut self, baud: u32) -> bool {
        baud == self.baud || self.rebuild(baud)
    }
}
