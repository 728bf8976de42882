//! Errors shared by the drivers.

use crate::nsp::FrameError;

/// What went wrong talking to a sensor. `E` is the bus's own error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Error<E> {
    /// The SPI or UART reported an error.
    Io(E),
    /// No complete reply within the time-out budget.
    Timeout,
    /// A received NSP frame was malformed: CRC, escape, length or overflow.
    Frame(FrameError),
    /// The device answered NACK to this command.
    Nack {
        /// The command code.
        command: u8,
    },
    /// The reply came from another device.
    WrongAddress {
        /// The device polled.
        expected: u8,
        /// The reply's source address.
        got: u8,
    },
    /// The reply's MCF is not the answer to the request (other command, or a poll).
    UnexpectedReply {
        /// The MCF received.
        mcf: u8,
    },
    /// The reply's data has the wrong length for its command.
    WrongLength {
        /// Bytes expected (at least).
        expected: usize,
        /// Bytes received.
        got: usize,
    },
    /// A telemetry reply is for another channel.
    WrongChannel {
        /// Channel requested.
        expected: u8,
        /// Channel in the reply.
        got: u8,
    },
    /// The request does not fit the link's buffer.
    RequestTooLong,
    /// A measurement did not complete within its budget.
    MeasurementTimeout,
    /// The IMU's product ID is not the ADIS16405's.
    WrongProductId {
        /// The ID read.
        id: u16,
    },
    /// The IMU's self-test reported failures (DIAG_STAT bits).
    SelfTestFailed {
        /// DIAG_STAT as read.
        diag: u16,
    },
    /// A configuration value is out of the device's range.
    InvalidConfig,
    /// The star tracker returned the result it returned last (same sequence number):
    /// no new image since.
    StaleResult {
        /// The repeated sequence number.
        sequence: u32,
    },
}
