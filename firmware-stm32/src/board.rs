//! The board: every pin, bus, rate and priority in one place (the README's wiring
//! table is this module).
//!
//! | signal | pin | peripheral | setting |
//! |---|---|---|---|
//! | ADIS16405 SCLK / DOUT / DIN | PB13 / PB14 / PB15 | SPI2 (APB1, 42 MHz) | mode 3, 164 kHz (42 MHz / 256) |
//! | ADIS16405 CS | PB12 | GPIO out | active low |
//! | ADIS16405 DIO1 data ready | PB0 | EXTI0 | falling edge (active low), priority 2 |
//! | ADIS16405 RST | PB1 | GPIO out | held high (low resets) |
//! | NSP bus (2 × SS-411, star tracker) TX / RX | PA2 / PA3 | USART2 | 115 200 8N1, RS-485, receive interrupt priority 3 |
//! | NSP RS-485 driver enable | PA1 | GPIO out | high while sending |
//! | GPS (NovAtel OEMV-1G COM1) TX / RX | PB10 / PB11 | USART3 | 115 200 8N1 (the receiver's COM1 set to it: *uncertain* default 9 600), priority 3 |
//! | telemetry / telecommand TX / RX | PA9 / PA10 | USART1 | 115 200 8N1, receive priority 3 |
//! | board time | — | TIM2 | 32-bit free-running, 1 MHz |
//! | watchdog | — | IWDG | 500 ms |
//! | clock | 8 MHz HSE | PLL | 168 MHz SYSCLK, 42 MHz APB1 (84 MHz timers), 84 MHz APB2 |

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
/// GPS receiver baud rate (COM1 configured to it before flight).
pub const GPS_BAUD: u32 = 115_200;
/// Telemetry and telecommand baud rate.
pub const TM_BAUD: u32 = 115_200;
/// Watchdog period, ms: two and a half ticks of margin over a 20 Hz tick plus the
/// longest NSP exchange (50 ms) twice.
pub const WATCHDOG_MS: u32 = 500;
/// Tick rate (the ADIS16405's data-ready rate after decimation), Hz.
pub const TICK_HZ: u16 = 20;
/// Receive rings, bytes: the NSP bus (a 272-byte frame and then some), the GPS (one
/// 144-byte BESTXYZB log a second, plus other logs), the command link.
pub const NSP_RING: usize = 512;
/// GPS ring, bytes.
pub const GPS_RING: usize = 512;
/// Command ring, bytes.
pub const TC_RING: usize = 256;

/// A busy-wait delay counted in core cycles (`cortex_m::asm::delay`), copyable so each
/// driver has its own.
#[derive(Clone, Copy, Debug, Default)]
pub struct CycleDelay;

impl embedded_hal::delay::DelayNs for CycleDelay {
    fn delay_ns(&mut self, ns: u32) {
        // 168 cycles per µs; at least one turn.
        let cycles = (u64::from(ns) * u64::from(SYSCLK_HZ / 1_000_000)).div_ceil(1_000);
        cortex_m::asm::delay(u32::try_from(cycles).unwrap_or(u32::MAX).max(1));
    }
}

/// The drivers' deadline clock: the DWT cycle counter (enabled in `init`), extended
/// past its 25.6 s wrap on each reading.
#[derive(Clone, Copy, Debug, Default)]
pub struct CycleClock {
    last: u32,
    cycles: u64,
}

impl sensor_drivers::clock::Clock for CycleClock {
    fn now_us(&mut self) -> u64 {
        let c = cortex_m::peripheral::DWT::cycle_count();
        self.cycles += u64::from(c.wrapping_sub(self.last));
        self.last = c;
        self.cycles / u64::from(SYSCLK_HZ / 1_000_000)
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
