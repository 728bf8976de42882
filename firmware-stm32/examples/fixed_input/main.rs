//! Flight loop for an STM32F4 (Cortex-M4F): builds the MEKF and steps it at 20 Hz on a
//! fixed, noiseless input (orbit-rate rotation, 0.5 °/s gyro bias, 1 Hz star-tracker
//! solutions), then prints the size of the filter state, the step count, the star updates used, the final attitude
//! error and 1σ in arcseconds.
//!
//! On the target it first measures the instructions one propagation, one star-tracker
//! update and one magnetometer update take (SysTick under QEMU's `-icount shift=0`,
//! calibrated against a known loop; see `cargo xtask qemu`).
//!
//! On the target it prints over semihosting and exits, so it runs under QEMU:
//! `cargo run --profile flight -p firmware-stm32 --target thumbv7em-none-eabihf --example fixed_input`
//! (netduinoplus2, STM32F405). Built for the host it prints the same with `println!`.
//! The flight firmware itself is `src/main.rs`; this is the timing program.
#![cfg_attr(target_os = "none", no_std, no_main)]
#![forbid(unsafe_code)]

mod flight;

const STEPS: u32 = 400;
const ARCSEC_PER_RAD: f32 = 206_264.8;

#[cfg(target_os = "none")]
mod target {
    use cortex_m_rt::entry;
    use cortex_m_semihosting::{debug, hprintln};
    use panic_halt as _;
    // The device crate supplies the interrupt vectors cortex-m-rt links.
    use stm32f4xx_hal as _;

    use cortex_m::peripheral::{SYST, syst::SystClkSource};

    /// Ticks of the 24-bit SysTick (down-counter) since `start`, counting up.
    fn elapsed(start: u32) -> u32 {
        start.wrapping_sub(SYST::get_current()) & 0x00FF_FFFF
    }

    #[entry]
    fn main() -> ! {
        if let Some(p) = cortex_m::Peripherals::take() {
            let mut syst = p.SYST;
            syst.set_clock_source(SystClkSource::Core);
            syst.set_reload(0x00FF_FFFF);
            syst.clear_current();
            syst.enable_counter();
            // Under `qemu-system-arm -icount shift=0` every instruction advances the
            // virtual clock by 1 ns and SysTick counts that clock, so ticks are
            // proportional to instructions. `asm::delay(n)` is a `subs; bne` loop of
            // n + 1 turns, exactly 2n + 2 instructions, and calibrates the ratio.
            let start = SYST::get_current();
            let a = elapsed(start);
            cortex_m::asm::delay(1_000_000);
            let cal = elapsed(start).wrapping_sub(a);
            let start = SYST::get_current();
            match super::flight::step_costs(|| elapsed(start)) {
                Ok(c) => {
                    let per = |ticks: u32| (u64::from(ticks) * 2_000_002) / u64::from(cal.max(1));
                    hprintln!(
                        "SysTick ticks for delay(1e6): {}; instructions per propagate {}, star update {}, magnetometer update {}",
                        cal,
                        per(c.propagate),
                        per(c.star_update),
                        per(c.vector_update)
                    );
                }
                Err(e) => hprintln!("timing run failed: {:?}", e),
            }
        }
        match super::flight::run_fixed_input(super::STEPS) {
            Ok(s) => {
                hprintln!(
                    "filter state {} B; steps {} star updates {} error {} arcsec sigma {} arcsec",
                    core::mem::size_of::<ekf_core::Mekf>(),
                    s.steps,
                    s.star_used,
                    s.error_rad * super::ARCSEC_PER_RAD,
                    s.sigma_rad * super::ARCSEC_PER_RAD
                );
                debug::exit(debug::EXIT_SUCCESS);
            }
            Err(e) => {
                hprintln!("filter error {:?}", e);
                debug::exit(debug::EXIT_FAILURE);
            }
        }
        loop {
            cortex_m::asm::wfi();
        }
    }
}

#[cfg(not(target_os = "none"))]
fn main() {
    let start = std::time::Instant::now();
    match flight::step_costs(|| start.elapsed().as_nanos() as u32) {
        Ok(c) => println!(
            "host ns per propagate {}, star update {}, magnetometer update {}",
            c.propagate, c.star_update, c.vector_update
        ),
        Err(e) => eprintln!("timing run failed: {e:?}"),
    }
    match flight::run_fixed_input(STEPS) {
        Ok(s) => println!(
            "filter state {} B; steps {} star updates {} error {} arcsec sigma {} arcsec",
            core::mem::size_of::<ekf_core::Mekf>(),
            s.steps,
            s.star_used,
            s.error_rad * ARCSEC_PER_RAD,
            s.sigma_rad * ARCSEC_PER_RAD
        ),
        Err(e) => {
            eprintln!("filter error {e:?}");
            std::process::exit(1);
        }
    }
}
