//! The clock tree at boot, with a way down for every failure: the 8 MHz crystal (HSE)
//! through the PLL to 168 MHz; if the crystal does not start, the PLL from the 16 MHz
//! internal oscillator (HSI) to the same 168 MHz; if the PLL does not lock either, the
//! HSI alone at 16 MHz. Every baud rate, the SPI clock and the timers are worked out
//! by the HAL from the clocks it ends with, so all of them stay right on any path.
//!
//! stm32f4xx-hal's `freeze` waits for HSERDY and PLLRDY without a time-out, so it is
//! called only once the flags it waits on are known to come: the crystal is started
//! here first and given 100 ms (ST's `HSE_STARTUP_TIMEOUT`); the PLL is tried first in
//! its reset configuration (HSI ÷ 16 × 192: a 1 MHz VCO input, inside the data sheet's
//! range) and given 2 ms to lock. A hang the probes cannot foresee (the PLL locking
//! on the HSI but not on a marginal crystal) is caught by the watchdog, already
//! running: before each `freeze` the step is written to a backup register, and a boot
//! that finds it there skips that step ([`crate::persist::clock_step`]).
//!
//! With the crystal running, the clock security system (CSS) is on. If the crystal
//! stops, the hardware moves the core to the HSI and stops the PLL, and raises the
//! NMI; the handler ([`on_clock_failure`]) records the failure in the backup register
//! and resets the MCU, which then boots on the HSI through the PLL at the same
//! 168 MHz (the PLL cannot be set up again for the HSI in the handler without raw
//! register writes, and a reboot costs the filter one restart). The status packet
//! reports the source.

use core::sync::atomic::{AtomicU8, Ordering};

use stm32f4xx_hal::pac;
use stm32f4xx_hal::prelude::*;
use stm32f4xx_hal::rcc::{Config, Rcc};

use crate::board;

/// Where the core clock comes from; its code is reported in the status packet.
#[derive(Clone, Copy, Debug, PartialEq, Eq, defmt::Format)]
#[repr(u8)]
pub enum ClockSource {
    /// The crystal through the PLL, 168 MHz: the intended configuration.
    HsePll = 1,
    /// The crystal did not start: the HSI through the PLL, 168 MHz.
    HsiPll = 2,
    /// Neither the crystal nor the PLL: the HSI alone, 16 MHz.
    Hsi = 3,
    /// The crystal failed in flight (CSS, then a reset): the HSI through the PLL.
    CssHsiPll = 4,
    /// The crystal failed in flight and the PLL does not lock: the HSI alone.
    CssHsi = 5,
}

/// The source now, for the status packet.
static SOURCE: AtomicU8 = AtomicU8::new(0);

/// The clock source now (0 before [`start`]).
pub fn source_code() -> u8 {
    SOURCE.load(Ordering::Relaxed)
}

const HSE_TIMEOUT_MS: u32 = 100;
const PLL_TIMEOUT_MS: u32 = 2;

/// Poll `ready` every 10 µs for `ms` ms at the core clock of the moment.
fn wait_for(ms: u32, mut ready: impl FnMut() -> bool) -> bool {
    let step = board::core_hz() / 100_000;
    for _ in 0..ms * 100 {
        if ready() {
            return true;
        }
        cortex_m::asm::delay(step);
    }
    ready()
}

/// Turn the PLL on in its reset configuration (from the HSI) and wait for lock; off
/// again either way (the HAL's `freeze` sets it up for good).
fn pll_locks(rcc: &pac::RCC) -> bool {
    rcc.cr().modify(|_, w| w.pllon().set_bit());
    let locked = wait_for(PLL_TIMEOUT_MS, || rcc.cr().read().pllrdy().bit_is_set());
    rcc.cr().modify(|_, w| w.pllon().clear_bit());
    locked
}

/// The 168 MHz configuration the flight firmware's rates are worked out for.
fn full_speed(cfg: Config) -> Config {
    cfg.sysclk(board::SYSCLK_HZ.Hz())
        .pclk1(42.MHz())
        .pclk2(84.MHz())
}

/// Bring up the clock tree (see the module's documentation); the RCC as the HAL's
/// `Rcc`, with the frequencies it set, and which way it went. The backup domain must
/// be open ([`crate::persist::open_backup_domain`]).
pub fn start(rcc: Rcc) -> (Rcc, ClockSource) {
    use crate::persist::{ClockStep, clock_step, set_clock_step};
    let last = clock_step();
    let avoid_hse = matches!(last, ClockStep::TryingHse | ClockStep::CrystalFailed);
    let avoid_pll = last == ClockStep::TryingHsiPll;
    let hse = !avoid_hse && {
        rcc.cr().modify(|_, w| w.hseon().set_bit());
        let up = wait_for(HSE_TIMEOUT_MS, || rcc.cr().read().hserdy().bit_is_set());
        if !up {
            rcc.cr().modify(|_, w| w.hseon().clear_bit());
        }
        up
    };
    let pll = !avoid_pll && pll_locks(&rcc);
    let (rcc, source) = if hse && pll {
        set_clock_step(ClockStep::TryingHse);
        let rcc = rcc.freeze(full_speed(Config::hse(board::HSE_HZ.Hz())));
        rcc.cr().modify(|_, w| w.csson().set_bit());
        (rcc, ClockSource::HsePll)
    } else if pll {
        set_clock_step(ClockStep::TryingHsiPll);
        let rcc = rcc.freeze(full_speed(Config::hsi()));
        let source = if last == ClockStep::CrystalFailed {
            ClockSource::CssHsiPll
        } else {
            ClockSource::HsiPll
        };
        (rcc, source)
    } else {
        // The reset clock: nothing to wait for.
        let source = if last == ClockStep::CrystalFailed {
            ClockSource::CssHsi
        } else {
            ClockSource::Hsi
        };
        (rcc.freeze(Config::hsi()), source)
    };
    set_clock_step(ClockStep::Done);
    board::set_core_hz(rcc.clocks.sysclk().raw());
    SOURCE.store(source as u8, Ordering::Relaxed);
    (rcc, source)
}

/// The clock security system saw the crystal stop (the NMI): the core already runs
/// on the HSI. Record it and reset; the next boot leaves the crystal alone.
pub fn on_clock_failure() -> ! {
    crate::persist::set_clock_step(crate::persist::ClockStep::CrystalFailed);
    cortex_m::peripheral::SCB::sys_reset()
}
