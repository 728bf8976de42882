//! What survives a reset: the RTC backup registers (the backup domain keeps them
//! through resets while VDD or VBAT is present) hold a boot count and the location of
//! the last panic, which the next boot reads, clears and reports in telemetry.
//!
//! | register | content |
//! |---|---|
//! | BKP0R | 0x5AFE_0001 when a panic record is valid |
//! | BKP1R | the panic's line |
//! | BKP2R | FNV-1a hash of the panic's file path |
//! | BKP3R | boots |
//! | BKP4R | the clock bring-up's step ([`ClockStep`]): a boot that finds a step it did not finish skips it |
//!
//! The panic handler here takes panic-probe's place: it records the location, prints
//! the message over defmt and stops on `udf` as panic-probe does, so a debugger sees
//! the same, and the watchdog resets a board that has none.

use core::cell::RefCell;

use cortex_m::interrupt::Mutex;
use stm32f4xx_hal::pac;

const MAGIC: u32 = 0x5AFE_0001;

/// Where the clock bring-up got to (`clocks`), kept in BKP4R across resets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClockStep {
    /// Nothing recorded, or the last bring-up finished.
    Done,
    /// Setting up the crystal and PLL (a reset now means it hung there).
    TryingHse,
    /// Setting up the PLL on the HSI.
    TryingHsiPll,
    /// The clock security system saw the crystal fail.
    CrystalFailed,
}

impl ClockStep {
    const fn code(self) -> u32 {
        match self {
            ClockStep::Done => 0,
            ClockStep::TryingHse => 0xC10C_0001,
            ClockStep::TryingHsiPll => 0xC10C_0002,
            ClockStep::CrystalFailed => 0xC10C_0003,
        }
    }
}

/// The step recorded by the last boot (or the NMI).
pub fn clock_step() -> ClockStep {
    let code = with_rtc(|rtc| rtc.bkpr(4).read().bkp().bits()).unwrap_or(0);
    [
        ClockStep::TryingHse,
        ClockStep::TryingHsiPll,
        ClockStep::CrystalFailed,
    ]
    .into_iter()
    .find(|s| s.code() == code)
    .unwrap_or(ClockStep::Done)
}

/// Record a step.
pub fn set_clock_step(step: ClockStep) {
    let _ = with_rtc(|rtc| rtc.bkpr(4).write(|w| w.bkp().set(step.code())));
}

fn with_rtc<R>(f: impl FnOnce(&pac::RTC) -> R) -> Option<R> {
    cortex_m::interrupt::free(|cs| {
        let cell = RTC.borrow(cs).try_borrow().ok()?;
        cell.as_ref().map(f)
    })
}

/// The RTC, for the panic handler once `boot` has run.
static RTC: Mutex<RefCell<Option<pac::RTC>>> = Mutex::new(RefCell::new(None));

/// FNV-1a, 32 bits.
fn fnv1a(s: &str) -> u32 {
    s.bytes().fold(0x811C_9DC5, |h, b| {
        (h ^ u32::from(b)).wrapping_mul(0x0100_0193)
    })
}

/// Open the backup domain for writes: the PWR clock on, then DBP. Erratum 2.1.13 of
/// the STM32F40x/41x errata sheet (ES0182): a write to a peripheral right after its
/// clock is enabled may be lost, so the enable is read back and a DSB completes it
/// before PWR is touched (as stm32f4xx-hal does before its own PWR writes). VOS is
/// written as Scale 1 with DBP, so a `modify` can never leave the regulator in Scale 2
/// (at most 144 MHz) under a 168 MHz core. Whether DBP reads back set.
pub fn open_backup_domain(rcc: &pac::RCC, pwr: &pac::PWR) -> bool {
    rcc.apb1enr().modify(|_, w| w.pwren().set_bit());
    let _ = rcc.apb1enr().read().pwren().bit_is_set();
    cortex_m::asm::dsb();
    pwr.cr().modify(|_, w| w.dbp().set_bit().vos().set_bit());
    let cr = pwr.cr().read();
    cr.dbp().bit_is_set() && cr.vos().bit_is_set()
}

/// Read and clear the panic record and count this boot (the caller has opened the
/// backup domain, [`open_backup_domain`]). Returns (boots, panic line, panic file
/// hash).
pub fn boot(rtc: pac::RTC) -> (u32, u32, u32) {
    let read = |n: usize| rtc.bkpr(n).read().bkp().bits();
    let (line, file) = if read(0) == MAGIC {
        (read(1), read(2))
    } else {
        (0, 0)
    };
    rtc.bkpr(0).write(|w| w.bkp().set(0));
    let boots = read(3).wrapping_add(1);
    rtc.bkpr(3).write(|w| w.bkp().set(boots));
    cortex_m::interrupt::free(|cs| RTC.borrow(cs).replace(Some(rtc)));
    (boots, line, file)
}

/// The flight binary's panic: its place kept in the backup registers for the next
/// boot's status packet, then a fault (the watchdog resets the chip). The binary's
/// `#[panic_handler]` calls this.
pub fn panic(info: &core::panic::PanicInfo) -> ! {
    cortex_m::interrupt::disable();
    let (line, file) = info
        .location()
        .map_or((0, 0), |l| (l.line(), fnv1a(l.file())));
    cortex_m::interrupt::free(|cs| {
        if let Ok(cell) = RTC.borrow(cs).try_borrow()
            && let Some(rtc) = cell.as_ref()
        {
            rtc.bkpr(1).write(|w| w.bkp().set(line));
            rtc.bkpr(2).write(|w| w.bkp().set(file));
            rtc.bkpr(0).write(|w| w.bkp().set(MAGIC));
        }
    });
    defmt::error!("panic: {}", defmt::Display2Format(info));
    cortex_m::asm::udf()
}
