//! The board: every pin, bus, rate and priority in one place (firmware-stm32/README.md's wiring
//! table is this module).
//!
//! | signal | pin | peripheral | setting |
//! |---|---|---|---|
//! | ADIS16405 SCLK / DOUT / DIN | PB13 / PB14 / PB15 | SPI2 (APB1, 42 MHz) | mode 3, 164 kHz (42 MHz / 256) |
//! | ADIS16405 CS | PB12 | GPIO out | active low |
//! | ADIS16405 DIO1 data ready | PB0 | EXTI0 | falling edge (active low), priority 2 |
//! | ADIS16405 RST | PB1 | GPIO out | low at boot for [`IMU_RESET_PULSE_MS`], then high |
//! | NSP bus (2 × SS-411, star tracker) TX / RX | PA2 / PA3 | USART2 | 115 200 8N1, RS-485, receive interrupt priority 3 |
//! | NSP RS-485 driver enable | PA1 | GPIO out | high while sending |
//! | GPS (NovAtel OEMV-1G COM1) TX / RX | PB10 / PB11 | USART3 | 9 600 8N1 at boot (the receiver's factory setting), 115 200 once `flight::gps_setup` has moved the receiver, priority 3 |
//! | telemetry / telecommand TX / RX | PA9 / PA10 | USART1 | 115 200 8N1, receive priority 3 |
//! | board time | — | TIM2 | 32-bit free-running, 1 MHz |
//! | fallback tick | — | TIM3 | 20 Hz, runs the tick when data ready is silent |
//! | watchdog | — | IWDG | 1 000 ms nominal |
//! | clock | 8 MHz HSE | PLL | 168 MHz SYSCLK, 42 MHz APB1 (84 MHz timers), 84 MHz APB2; HSI fallback (`clocks`) |

use core::sync::atomic::{AtomicU32, Ordering};

/// The internal RC oscillator, Hz (the reset clock and the fallback).
pub const HSI_HZ: u32 = 16_000_000;
/// External crystal, Hz.
pub const HSE_HZ: u32 = 8_000_000;
/// Core clock, Hz.
pub const SYSCLK_HZ: u32 = 168_000_000;
/// ADIS16405 SPI clock, Hz. The 20 Hz data-ready rate needs SMPL_PRD = 81, a
/// low-power-mode setting, where the datasheet allows SCLK ≤ 300 kHz: SPI1 on the
/// 84 MHz APB2 cannot divide below 328 kHz, so the IMU is on SPI2 (42 MHz APB1), whose
/// largest prescaler, 256, gives 164 kHz. A 26-byte burst then takes 1.3 ms.
pub const IMU_SPI_HZ: u32 = 164_062;
/// NSP bus baud rate.
pub const NSP_BAUD: u32 = 115_200;
/// Telemetry and telecommand baud rate.
pub const TM_BAUD: u32 = 115_200;
/// Watchdog period, ms, nominal at the LSI's 32 kHz: 681–1 882 ms over its 17–47 kHz
/// spread (STM32F405 datasheet), so the shortest is twice the longest tick the
/// time-outs allow (firmware-stm32/README.md, "Timing budget").
pub const WATCHDOG_MS: u32 = 1_000;
/// With no data-ready edge for this long (three sample periods at 20 Hz), µs, the
/// board's timer runs the tick.
pub const FALLBACK_AFTER_US: u32 = 150_000;
/// RST held low at boot, ms (the datasheet asks for a pulse, its minimum width is not
/// given: *uncertain*, 1 ms is far above any logic threshold).
pub const IMU_RESET_PULSE_MS: u32 = 1;
/// Wait after RST before the first SPI access, ms: the ADIS16405's start-up time is
/// *uncertain* here (the Linux driver waits 170 ms after a reset); 250 ms, with the
/// watchdog fed.
pub const IMU_STARTUP_MS: u32 = 250;
/// Tick rate (the ADIS16405's data-ready rate after decimation), Hz.
pub const TICK_HZ: u16 = 20;
/// Receive rings, bytes: the NSP bus (a 272-byte frame and then some), the GPS (one
/// 144-byte BESTXYZB log a second, plus other logs), the command link.
pub const NSP_RING: usize = 512;
/// GPS ring, bytes.
pub const GPS_RING: usize = 512;
/// Command ring, bytes.
pub const TC_RING: usize = 256;

/// The core clock the cycle-counted delay and clock use, Hz: set once the clock tree
/// is up (`clocks::start`), and again if the clock security system moves the core to
/// another source; the reset clock (16 MHz HSI) until then.
static CORE_HZ: AtomicU32 = AtomicU32::new(HSI_HZ);

/// The core clock now, Hz.
pub fn core_hz() -> u32 {
    CORE_HZ.load(Ordering::Relaxed)
}

/// Record the core clock, Hz.
pub fn set_core_hz(hz: u32) {
    CORE_HZ.store(hz.max(1_000_000), Ordering::Relaxed);
}

/// A busy-wait delay counted in core cycles (`cortex_m::asm::delay`) at the core clock
/// of the moment, copyable so each driver has its own.
#[derive(Clone, Copy, Debug, Default)]
pub struct CycleDelay;

impl embedded_hal::delay::DelayNs for CycleDelay {
    fn delay_ns(&mut self, ns: u32) {
        let per_us = u64::from(core_hz() / 1_000_000);
        let cycles = (u64::from(ns) * per_us).div_ceil(1_000);
        cortex_m::asm::delay(u32::try_from(cycles).unwrap_or(u32::MAX).max(1));
    }
}

/// The drivers' deadline clock: the DWT cycle counter (enabled in `init`), extended
/// past its wrap (25.6 s at 168 MHz) on each reading, in µs at the core clock of the
/// moment; never less than the drivers' own pauses added up. A counter that stands
/// still (QEMU's netduinoplus2 has none and reads 0; a debugger can stop it by clearing
/// TRCENA) would otherwise leave a driver waiting for its deadline forever; on a
/// running counter the floor changes nothing, as each pause takes at least its time.
#[derive(Clone, Copy, Debug, Default)]
pub struct CycleClock {
    last: u32,
    us: u64,
    /// Cycles not yet a whole µs.
    rem: u64,
    /// The pauses the drivers reported, µs.
    paused_us: u64,
}

impl sensor_drivers::clock::Clock for CycleClock {
    fn now_us(&mut self) -> u64 {
        let c = cortex_m::peripheral::DWT::cycle_count();
        let per_us = u64::from(core_hz() / 1_000_000).max(1);
        let cycles = self.rem + u64::from(c.wrapping_sub(self.last));
        self.last = c;
        self.us += cycles / per_us;
        self.rem = cycles % per_us;
        self.us = self.us.max(self.paused_us);
        self.us
    }

    fn paused(&mut self, us: u32) {
        self.paused_us = self.paused_us.saturating_add(u64::from(us));
    }
}

/// Extends TIM2's 32-bit µs count (it wraps every 71.6 min) to the application's
/// 64-bit board time; read at every tick, far more often than it wraps.
#[derive(Clone, Copy, Debug, Default)]
pub struct BoardTime {
    last: u32,
    us: u64,
}

impl BoardTime {
    /// The 64-bit time of a 32-bit TIM2 reading taken after the previous one.
    pub fn extend(&mut self, count: u32) -> u64 {
        self.us += u64::from(count.wrapping_sub(self.last));
        self.last = count;
        self.us
    }
}
