//! Runs the benchmark and prints one `key value` line per figure, in instructions, then
//! exits. On the target (QEMU netduinoplus2 with `-icount shift=0`, where one instruction
//! advances the virtual clock by 1 ns) the clock is SysTick on the core clock, calibrated
//! against `cortex_m::asm::delay`, whose instruction count is known exactly. Built for
//! the host it prints nanoseconds instead.
#![cfg_attr(target_os = "none", no_std, no_main)]
#![forbid(unsafe_code)]

use ekf_bench::bench::Figures;

fn report(
    unit: &dyn Fn(u64) -> u64,
    print: &mut dyn FnMut(&str, &str, u64),
    f: &Figures,
    name: &str,
) {
    print(name, "propagate", unit(f.propagate.mean()));
    print(name, "update_star", unit(f.star.mean()));
    print(name, "update_sun", unit(f.sun.mean()));
    print(name, "update_mag", unit(f.mag.mean()));
    print(name, "step_mean", unit(f.step.mean()));
    print(name, "step_max", unit(u64::from(f.step.max)));
    print(name, "step_worst", unit(f.worst.mean()));
    for (i, r) in f.rates.iter().enumerate() {
        let key = [
            "propagate_0.06dps",
            "propagate_1dps",
            "propagate_2dps",
            "propagate_10dps",
        ][i];
        print(name, key, unit(r.mean()));
    }
    print(name, "steps_timed", u64::from(f.step.n));
}

fn report_commands(
    unit: &dyn Fn(u64) -> u64,
    print: &mut dyn FnMut(&str, &str, u64),
    c: &ekf_bench::command::CommandFigures,
) {
    print("command", "routine", unit(c.routine.mean()));
    print("command", "long", unit(c.long.mean()));
    print("command", "with_save", unit(c.with_save.mean()));
    print("command", "forged", unit(c.forged.mean()));
}

fn report_gyroless(
    unit: &dyn Fn(u64) -> u64,
    print: &mut dyn FnMut(&str, &str, u64),
    g: &ekf_bench::gyroless::GyroLessFigures,
) {
    print("gyroless", "sun_mag", unit(g.sun_mag.mean()));
    print("gyroless", "full", unit(g.full.mean()));
}

#[cfg(target_os = "none")]
mod target {
    use cortex_m::peripheral::{SYST, syst::SystClkSource};
    use cortex_m_rt::entry;
    use cortex_m_semihosting::{debug, hprintln};
    use ekf_bench::bench::{self, Clock};
    use panic_halt as _;

    /// SysTick (24-bit down-counter) as an up-counting tick.
    fn ticks() -> u32 {
        0x00FF_FFFF - SYST::get_current()
    }

    #[entry]
    fn main() -> ! {
        let Some(p) = cortex_m::Peripherals::take() else {
            debug::exit(debug::EXIT_FAILURE);
            loop {
                cortex_m::asm::wfi();
            }
        };
        let mut syst = p.SYST;
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(0x00FF_FFFF);
        syst.clear_current();
        syst.enable_counter();
        let a = ticks();
        cortex_m::asm::delay(ekf_bench::CAL_LOOPS);
        let cal = u64::from(ticks().wrapping_sub(a) & 0x00FF_FFFF).max(1);
        let unit = move |t: u64| (t * ekf_bench::CAL_INSTRUCTIONS + cal / 2) / cal;
        let mut clock = Clock::new(ticks, 0x00FF_FFFF);
        let mut print = |name: &str, key: &str, v: u64| hprintln!("{}.{} {}", name, key, v);
        hprintln!("calibration_ticks {}", cal);
        hprintln!("size_of_mekf {}", core::mem::size_of::<ekf_core::Mekf>());
        let (s_math, s_newton, s_libm) = bench::sqrt_costs(&mut clock);
        hprintln!("sqrt.math {}", unit(s_math));
        hprintln!("sqrt.newton {}", unit(s_newton));
        hprintln!("sqrt.libm {}", unit(s_libm));
        match bench::run(&mut clock) {
            Some((fl, de)) => {
                super::report(&unit, &mut print, &fl, "flight");
                super::report(&unit, &mut print, &de, "dense");
                if let Some(a) = bench::augmented_steps(&mut clock) {
                    print("augmented", "step_mean", unit(a.mean()));
                }
                if let Some(c) = ekf_bench::command::command_costs(&mut clock) {
                    super::report_commands(&unit, &mut print, &c);
                }
                if let Some(g) = ekf_bench::gyroless::gyroless_costs(&mut clock) {
                    super::report_gyroless(&unit, &mut print, &g);
                }
                hprintln!("done");
                debug::exit(debug::EXIT_SUCCESS);
            }
            None => {
                hprintln!("benchmark failed: recording missing or refused");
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
    use ekf_bench::bench::{self, Clock};
    let start = std::time::Instant::now();
    let mut clock = Clock::new(|| start.elapsed().as_nanos() as u32, u32::MAX);
    let unit = |t: u64| t;
    let mut print = |name: &str, key: &str, v: u64| println!("{name}.{key}_ns {v}");
    println!("size_of_mekf {}", core::mem::size_of::<ekf_core::Mekf>());
    match bench::run(&mut clock) {
        Some((fl, de)) => {
            report(&unit, &mut print, &fl, "flight");
            report(&unit, &mut print, &de, "dense");
            if let Some(a) = bench::augmented_steps(&mut clock) {
                print("augmented", "step_mean", a.mean());
            }
            if let Some(c) = ekf_bench::command::command_costs(&mut clock) {
                report_commands(&unit, &mut print, &c);
            }
            if let Some(g) = ekf_bench::gyroless::gyroless_costs(&mut clock) {
                report_gyroless(&unit, &mut print, &g);
            }
        }
        None => {
            eprintln!("benchmark failed: recording missing or refused");
            std::process::exit(1);
        }
    }
}
