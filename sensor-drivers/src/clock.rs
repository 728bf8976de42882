//! Clocks for the drivers' deadlines.

/// A monotonic microsecond clock.
pub trait Clock {
    /// Microseconds since an arbitrary start; never goes backwards.
    fn now_us(&mut self) -> u64;
    /// Told after each pause a driver takes, µs (a clock that counts only those pauses
    /// uses it; a hardware timer ignores it).
    fn paused(&mut self, _us: u32) {}
}

/// A clock that counts only the drivers' own pauses: a deadline then bounds the time
/// spent waiting between polls of the receiver, not the time the bus itself takes.
/// For buses whose reads return at once (the simulator, test doubles); a board gives a
/// hardware timer instead ([`Clock`] for a closure `FnMut() -> u64`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PauseClock {
    t_us: u64,
}

impl Clock for PauseClock {
    fn now_us(&mut self) -> u64 {
        self.t_us
    }

    fn paused(&mut self, us: u32) {
        self.t_us = self.t_us.saturating_add(u64::from(us));
    }
}

impl<F: FnMut() -> u64> Clock for F {
    fn now_us(&mut self) -> u64 {
        self()
    }
}
