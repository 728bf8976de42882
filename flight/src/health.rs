//! What the status packet reports of the application and the board: the application's
//! fault and event counters, and what the board knows of its own start.

/// Counters the status packet carries.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Counters {
    /// IMU read or start-up faults (all causes, including the two below).
    pub imu_faults: u32,
    /// IMU samples without new data (a missed data-ready, a device in reset).
    pub imu_stale: u32,
    /// IMU samples refused for an alarm (DIAG_STAT) or an implausible word (supply,
    /// gyro jump), and configurations found lost and written again.
    pub imu_refused: u32,
    /// Sun-sensor exchange faults (both sensors).
    pub sun_faults: u32,
    /// Sun readings the sensor marked invalid, or taken in the on-board model's shadow.
    pub sun_invalid: u32,
    /// Star-tracker exchange faults.
    pub star_faults: u32,
    /// Star results without a solution.
    pub star_invalid: u32,
    /// Ticks on which reference vectors were needed and not available.
    pub ref_unavailable: u32,
    /// BESTXYZ fixes taken.
    pub gps_fixes: u32,
    /// GPS frames refused (CRC, length, invalid solution).
    pub gps_errors: u32,
    /// Commands accepted.
    pub commands_accepted: u32,
    /// Commands refused.
    pub commands_rejected: u32,
    /// Filter (re-)initialisations.
    pub inits: u32,
    /// Telemetry frames the link did not take.
    pub tm_dropped: u32,
    /// Re-initialisations from a star tracker the filter kept gating although its
    /// solutions agreed with each other (a diverged estimate; also in `inits`).
    pub star_reinits: u32,
    /// Magnetometer readings refused before the filter: magnitude off the on-board
    /// field model's by more than [`MAG_MAGNITUDE_TOLERANCE`].
    pub mag_invalid: u32,
    /// Bytes received from the GPS receiver.
    pub gps_bytes: u32,
    /// GPS configuration attempts ([`crate::gps_setup`]).
    pub gps_config_attempts: u32,
    /// Ticks run without an IMU sample ([`FlightApp::tick_without_imu`]: no
    /// data-ready edge, the board's timer ran the tick).
    pub imu_missing: u32,
    /// Sun readings the gyro-less mode refused as false ([`crate::gyroless`]).
    pub false_sun: crate::gyroless::FalseSun,
}

/// What the board knows of its own start: set once at boot
/// ([`crate::app::FlightApp::set_board_info`]) and sent in every status packet.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct BoardInfo {
    /// Reset cause bits: 0 watchdog, 1 software, 2 power-on, 3 reset pin, 4 brown-out,
    /// 5 low power, 6 window watchdog.
    pub reset_cause: u8,
    /// Boots counted in the board's backup registers.
    pub boots: u32,
    /// Line of the last panic, 0 when none was recorded.
    pub panic_line: u32,
    /// FNV-1a hash of the last panic's file path, 0 when none.
    pub panic_file: u32,
    /// Core clock source: 0 not reported, 1 crystal through the PLL, 2 internal
    /// oscillator through the PLL (crystal did not start), 3 internal oscillator alone,
    /// 4 internal oscillator through the PLL after the crystal failed in flight (clock
    /// security system, then a reset), 5 the internal oscillator alone after it did.
    pub clock_source: u8,
    /// Brown-out reset level from the option bytes: 0 off (the factory setting), 1–3
    /// BOR levels 1–3 (about 2.2, 2.5 and 2.8 V); 0xFF not reported.
    pub bor_level: u8,
    /// Bit 0: the backup-domain enable did not read back (no boot count or panic
    /// record kept); bit 1: ticks come from the board's timer (no IMU data-ready).
    pub flags: u8,
    /// Longest tick since boot, µs (0 when not measured).
    pub worst_tick_us: u32,
}
