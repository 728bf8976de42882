//! Flight loop for an STM32F4 (Cortex-M4F): builds the MEKF and steps it at 20 Hz on a
//! fixed, noiseless input (orbit-rate rotation, 0.5 °/s gyro bias, 1 Hz star-tracker
//! solutions), then prints the size of the filter state, the step count, the star updates used, the final attitude
//! error and 1σ in arcseconds.
//!
//! On the target it prints over semihosting and exits, so it runs under QEMU:
//! `cargo run --release -p firmware-stm32 --target thumbv7em-none-eabihf`
//! (netduinoplus2, STM32F405). Built for the host it prints the same with `println!`.
//! Sensor drivers on real peripherals and the timer-driven loop come with the drivers.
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

    #[entry]
    fn main() -> ! {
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
