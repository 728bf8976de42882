//! Bringing a NovAtel OEMV-1G from its factory state to the flight configuration.
//!
//! A receiver fresh from the factory listens on COM1 at 9 600 baud 8N1 and schedules
//! no logs (OEMV Family Firmware Reference Manual, `COM` and `LOG`); one that has been
//! configured before and kept its settings may already be at the flight baud. An
//! attempt covers both: at the factory baud, `COM COM1 115200 N 8 1 N OFF ON` moves
//! COM1 to the flight baud; the board's UART follows; at the flight baud the same
//! `COM` command again (harmless to a receiver already there) and
//! `LOG COM1 BESTXYZB ONTIME 1` schedule the 1 Hz position and velocity log. The
//! commands are NovAtel ASCII, ended by CR LF. The receiver's ASCII replies (`<OK`)
//! are not relied on — their exact text is uncertain; a valid BESTXYZB log is the proof
//! that the receiver is configured. When none arrives within [`LOG_WAIT_US`] of an
//! attempt, or the logs stop for that long, the next attempt starts.
//!
//! `SAVECONFIG` is not sent: whether a flight receiver may keep its settings across
//! power cycles is a mission choice, and the bring-up does not depend on it.

use sensor_drivers::paced_tx::WholeWrite;

/// The receiver's COM1 from the factory, baud.
pub const FACTORY_BAUD: u32 = 9_600;
/// The flight baud.
pub const FLIGHT_BAUD: u32 = 115_200;
/// How long an attempt waits for its first valid log, and how long logs may stop
/// before the receiver is configured again, µs (three log periods).
pub const LOG_WAIT_US: u64 = 3_000_000;

/// COM1 to the flight baud, 8N1, no handshake, echo off, break detection on.
pub const COM_COMMAND: &[u8] = b"COM COM1 115200 N 8 1 N OFF ON\r\n";
/// The binary BESTXYZ log, once a second on the time grid.
pub const LOG_COMMAND: &[u8] = b"LOG COM1 BESTXYZB ONTIME 1\r\n";

/// The board's UART to the receiver: a transmitter that never returns `Ok(0)`, whose
/// baud rate can be changed.
pub trait GpsPort: WholeWrite {
    /// Set the UART to `baud` (8N1); whether it took.
    fn set_baud(&mut self, baud: u32) -> bool;
}

/// Where the bring-up is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum GpsLinkState {
    /// Nothing sent yet.
    Start,
    /// An attempt was made; waiting for a valid log until the time given, µs.
    Waiting {
        /// Board time the attempt gives up, µs.
        until_us: u64,
    },
    /// Valid logs arrive.
    Logging,
}

/// The bring-up state machine ([`GpsSetup::service`] once a tick).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GpsSetup {
    state: GpsLinkState,
    attempts: u32,
    fixes_seen: u32,
    last_fix_us: u64,
    write_failures: u32,
}

impl Default for GpsSetup {
    fn default() -> Self {
        GpsSetup::new()
    }
}

impl GpsSetup {
    /// Nothing sent yet.
    #[must_use]
    pub const fn new() -> GpsSetup {
        GpsSetup {
            state: GpsLinkState::Start,
            attempts: 0,
            fixes_seen: 0,
            last_fix_us: 0,
            write_failures: 0,
        }
    }

    /// Configuration attempts so far.
    #[must_use]
    pub fn attempts(&self) -> u32 {
        self.attempts
    }

    /// Commands the port did not take whole (time-out or UART error).
    #[must_use]
    pub fn write_failures(&self) -> u32 {
        self.write_failures
    }

    /// Where the bring-up is.
    #[must_use]
    pub fn state(&self) -> GpsLinkState {
        self.state
    }

    /// Once a tick at board time `now_us`, with the count of valid logs taken so far:
    /// configure the receiver when there is no log to show it is.
    pub fn service<P: GpsPort>(&mut self, now_us: u64, valid_logs: u32, port: &mut P) {
        if valid_logs != self.fixes_seen {
            self.fixes_seen = valid_logs;
            self.last_fix_us = now_us;
            self.state = GpsLinkState::Logging;
            return;
        }
        let due = match self.state {
            GpsLinkState::Start => true,
            GpsLinkState::Waiting { until_us } => now_us >= until_us,
            GpsLinkState::Logging => now_us.saturating_sub(self.last_fix_us) >= LOG_WAIT_US,
        };
        if due {
            self.attempt(port);
            self.state = GpsLinkState::Waiting {
                until_us: now_us.saturating_add(LOG_WAIT_US),
            };
        }
    }

    fn attempt<P: GpsPort>(&mut self, port: &mut P) {
        self.attempts = self.attempts.wrapping_add(1);
        let steps: [(u32, &[u8]); 3] = [
            (FACTORY_BAUD, COM_COMMAND),
            (FLIGHT_BAUD, COM_COMMAND),
            (FLIGHT_BAUD, LOG_COMMAND),
        ];
        for (baud, command) in steps {
            let sent = port.set_baud(baud) && port.write_all(command).is_ok();
            // The last byte must be on the wire before the baud changes under it.
            if !sent || port.flush().is_err() {
                self.write_failures = self.write_failures.wrapping_add(1);
            }
        }
    }
}
