//! The stack probe: runs only the flight filter's steps over the recording (and an
//! every-sensor step) on a freshly painted stack (cortex-m-rt `paint-stack`), records
//! in `PROBE_SP` the stack pointer of the frame that calls `propagate`/`update`, sets
//! `PROBE_DONE` and idles. `cargo xtask bench` then dumps RAM through the QEMU monitor:
//! the lowest word below `PROBE_SP` no longer holding the paint is the deepest a step
//! went, so the figure is the stack a step needs beyond its caller's frame.
#![cfg_attr(target_os = "none", no_std, no_main)]
#![forbid(unsafe_code)]

use core::sync::atomic::{AtomicU32, Ordering};

/// Stack pointer when the probe started.
#[used]
pub static PROBE_SP: AtomicU32 = AtomicU32::new(0);
/// 1 once the probe has finished; 2 if it failed.
#[used]
pub static PROBE_DONE: AtomicU32 = AtomicU32::new(0);

#[cfg(target_os = "none")]
mod target {
    use super::{Ordering, PROBE_DONE, PROBE_SP};
    use cortex_m_rt::entry;
    use panic_halt as _;

    #[entry]
    fn main() -> ! {
        let ok = ekf_bench::bench::flight_only(&mut || {
            PROBE_SP.store(cortex_m::register::msp::read(), Ordering::SeqCst);
        })
        .is_some();
        PROBE_DONE.store(if ok { 1 } else { 2 }, Ordering::SeqCst);
        loop {
            cortex_m::asm::wfi();
        }
    }
}

#[cfg(not(target_os = "none"))]
fn main() {
    let ok = ekf_bench::bench::flight_only(&mut || {}).is_some();
    PROBE_DONE.store(if ok { 1 } else { 2 }, Ordering::SeqCst);
    let _ = PROBE_SP.load(Ordering::SeqCst);
    println!("the stack probe runs on the target: cargo xtask bench");
}
