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
//!
//! The panic handler here takes panic-probe's place: it records the location, prints
//! the message over defmt and stops on `udf` as panic-probe does, so a debugger sees
//! the same, and the watchdog resets a board that has none.

use core::cell::RefCell;

use cortex_m::interrupt::Mutex;
use stm32f4xx_hal::pac;

const MAGIC: u32 = 0x5AFE_0001;

/// The RTC, for the panic handler once `boot` has run.
static RTC: Mutex<RefCell<Option<pac::RTC>>> = Mutex::new(RefCell::new(None));

/// FNV-1a, 32 bits.
fn fnv1a(s: &str) -> u32 {
    s.bytes().fold(0x811C_9DC5, |h, b| {
        (h ^ u32::from(b)).wrapping_mul(0x0100_0193)
    })
}

/// Read and clear the panic record and count this boot (the caller has enabled the
/// PWR clock and backup-domain writes). Returns (boots, panic line, panic file hash).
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

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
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
