//! Instruction counts of the flight MEKF against a dense textbook MEKF, on the recorded
//! inputs of a `thesis-4` run, for Cortex-M4F (`thumbv7em-none-eabihf`) and Cortex-M0
//! (`thumbv6m-none-eabi`) under QEMU. `cargo xtask bench` builds, runs and tabulates it
//! into `BENCHMARKS.md`. It also counts what an authenticated telecommand costs
//! ([`command`]).
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]

pub mod bench;
pub mod command;
pub mod gyroless;
pub mod inputs;

/// Instructions of `cortex_m::asm::delay(CAL_LOOPS)`: `subs; bne` turned `n + 1` times.
pub const CAL_INSTRUCTIONS: u64 = 2 * CAL_LOOPS as u64 + 2;
/// The calibration loop's count.
pub const CAL_LOOPS: u32 = 1_000_000;
