//! `cargo xtask <task>`: project tasks that take more than one cargo command.
//!
//! - `layers`: no import circle between the source files of any crate, and
//!   `host-sim`'s modules importing only the layers below them ([`layers`]).
//! - `readme [--check]`: the README's figures table from BENCHMARKS.md's counts
//!   ([`readme`]); `--check` fails when the README quotes anything else.
//! - `size`: flash and static RAM of `ekf-core` (and `sensor-drivers`) compiled for
//!   `thumbv7em-none-eabihf`, `thumbv6m-none-eabi` and `msp430-none-elf` (nightly,
//!   `-Z build-std=core`), measured with `llvm-size` on the library's object code
//!   (profile `size`: the flight profile without LTO), and of the linked `firmware-stm32` image.
//! - `qemu`: build `firmware-stm32`'s fixed-input timing example and run it on QEMU's
//!   netduinoplus2 (STM32F405).
//! - `qemu-flight`: boot the release flight image itself on QEMU's netduinoplus2 for
//!   30 s of board time; check its telemetry (decoded as the ground does), the GPS
//!   configuration commands on USART3, the clock fallback, the initial stack pointer
//!   and the painted stack's deepest use.
//! - `record-inputs`: fly `thesis-4` for 60 s in `host-sim` and store what the drivers
//!   decoded as `ekf-bench/data/thesis4-60s.bin`, the benchmark's recorded inputs.
//! - `bench [--check]`: build `ekf-bench` for Cortex-M4F and Cortex-M0, count
//!   instructions under QEMU, measure the worst stack of a step and the sizes, and
//!   write `BENCHMARKS.md`; with `--check`, write nothing and fail if any instruction
//!   count grew by more than 2 % over the committed `BENCHMARKS.md`.
//! - `fuzz [--runs N | --seconds S] [--target T]`: every `cargo fuzz` target from its
//!   committed corpus (nightly, `cargo install cargo-fuzz`), a table of executions.

mod bench;
mod benchmarks_md;
mod c_api;
mod fuzz;
mod layers;
mod qemu_flight;
mod readme;

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

fn main() -> ExitCode {
    let task = std::env::args().nth(1);
    let result = match task.as_deref() {
        Some("layers") => layers::layers(),
        Some("readme") => readme::readme(std::env::args().any(|a| a == "--check")),
        Some("size") => size(),
        Some("qemu") => qemu(),
        Some("qemu-flight") => qemu_flight::qemu_flight(std::env::args().any(|a| a == "--write")),
        Some("record-inputs") => bench::record_inputs(),
        Some("bench") => bench::bench(std::env::args().any(|a| a == "--check")),
        Some("c-api") => c_api::c_api(std::env::args().any(|a| a == "--write")),
        Some("fuzz") => {
            let args: Vec<String> = std::env::args().skip(2).collect();
            let only = args
                .iter()
                .position(|a| a == "--target")
                .and_then(|i| args.get(i + 1).cloned());
            fuzz::budget(&args).and_then(|b| fuzz::fuzz(b, only.as_deref()))
        }
        _ => {
            eprintln!(
                "usage: cargo xtask <layers|readme [--check]|size|qemu|qemu-flight [--write]|record-inputs|bench [--check]|c-api [--write]|fuzz [--runs N|--seconds S] [--target T]>\n  layers         no import circle in any crate; host-sim imports only lower layers (the order of src/lib.rs)\n  readme         the README's figures from BENCHMARKS.md (--check: fail if they differ)\n  size           flash/RAM of ekf-core and sensor-drivers per target, and the firmware image\n  qemu           run firmware-stm32's fixed-input example under qemu-system-arm (netduinoplus2)\n  qemu-flight    boot the release flight image on QEMU for 30 s of board time and check its telemetry, GPS commands and stack (--write: its figures into BENCHMARKS.md)\n  record-inputs  record the benchmark's thesis-4 inputs from host-sim\n  bench          instruction counts on Cortex-M4F and Cortex-M0 under QEMU -> BENCHMARKS.md\n  bench --check  fail if a count grew by more than 2 % over BENCHMARKS.md\n  c-api          the C header against cbindgen (--write: write it), the C test program, the API linked for Cortex-M4F\n  fuzz           run every cargo-fuzz target from its corpus (default 10 s each)"
            );
            return ExitCode::from(2);
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}

pub(crate) fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask sits in the workspace")
        .to_path_buf()
}

pub(crate) fn run(cmd: &mut Command) -> Result<String, String> {
    let out = cmd
        .current_dir(root())
        .output()
        .map_err(|e| format!("{cmd:?}: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "{cmd:?} failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

pub(crate) fn llvm_size() -> Result<PathBuf, String> {
    llvm_tool("llvm-size")
}

/// A tool of the `llvm-tools` component (`llvm-size`, `llvm-nm`) in the host
/// toolchain's sysroot.
pub(crate) fn llvm_tool(name: &str) -> Result<PathBuf, String> {
    let sysroot = run(Command::new("rustc").args(["--print", "sysroot"]))?;
    let host = run(Command::new("rustc").args(["--print", "host-tuple"]))?;
    let p = Path::new(sysroot.trim())
        .join("lib/rustlib")
        .join(host.trim())
        .join("bin")
        .join(name);
    if p.exists() {
        Ok(p)
    } else {
        Err(format!(
            "{} not found: add the llvm-tools component",
            p.display()
        ))
    }
}

/// (text, data, bss) summed over the objects of an archive or one ELF file.
pub(crate) fn sizes(llvm_size: &Path, file: &Path) -> Result<(u64, u64, u64), String> {
    let out = run(Command::new(llvm_size).arg("-t").arg(file))?;
    let line = out
        .lines()
        .find(|l| l.contains("(TOTALS)"))
        .or_else(|| out.lines().nth(1))
        .ok_or("no llvm-size output")?;
    let n: Vec<u64> = line
        .split_whitespace()
        .take(3)
        .map(|x| x.parse().unwrap_or(0))
        .collect();
    Ok((n[0], n[1], n[2]))
}

fn size() -> Result<(), String> {
    let ls = llvm_size()?;
    println!(
        "{:<24} {:<16} {:>10} {:>10} {:>10}",
        "target", "crate", "text [B]", "data [B]", "bss [B]"
    );
    for target in [
        "thumbv7em-none-eabihf",
        "thumbv6m-none-eabi",
        "msp430-none-elf",
    ] {
        for krate in ["ekf-core", "sensor-drivers"] {
            let lib = build_lib_for_size(target, krate)?;
            let (t, d, b) = sizes(&ls, &lib)?;
            println!("{target:<24} {krate:<16} {t:>10} {d:>10} {b:>10}");
        }
    }
    let fw = build_firmware()?;
    let (t, d, b) = sizes(&ls, &fw)?;
    println!(
        "{:<24} {:<16} {t:>10} {d:>10} {b:>10}",
        "thumbv7em-none-eabihf", "firmware (image)"
    );
    println!(
        "flash = text + data; static RAM = data + bss. Library rows are the crate's own object code."
    );
    Ok(())
}

/// Build `krate` with the `size` profile (the flight profile without LTO) for `target` (nightly
/// `-Z build-std=core` for msp430); returns the path of its rlib.
pub(crate) fn build_lib_for_size(target: &str, krate: &str) -> Result<PathBuf, String> {
    let mut cmd = Command::new("cargo");
    if target.starts_with("msp430") {
        cmd.args(["+nightly", "build", "-Z", "build-std=core"]);
    } else {
        cmd.arg("build");
    }
    cmd.args([
        "--quiet",
        "--profile",
        "size",
        "--target",
        target,
        "-p",
        krate,
    ]);
    run(&mut cmd)?;
    Ok(root()
        .join("target")
        .join(target)
        .join("size")
        .join(format!("lib{}.rlib", krate.replace('-', "_"))))
}

/// Release build of `firmware-stm32` for the flight target; returns the ELF's path.
pub(crate) fn build_firmware() -> Result<PathBuf, String> {
    build_firmware_target(None)
}

/// Release build of the fixed-input timing program (`firmware-stm32`'s example).
fn build_fixed_input() -> Result<PathBuf, String> {
    build_firmware_target(Some("fixed_input"))
}

/// Release build of the firmware binary, or of one of its examples; the ELF's path.
fn build_firmware_target(example: Option<&str>) -> Result<PathBuf, String> {
    let mut cmd = Command::new("cargo");
    cmd.args([
        "build",
        "--quiet",
        "--profile",
        "flight",
        "-p",
        "firmware-stm32",
        "--target",
        "thumbv7em-none-eabihf",
    ]);
    let dir = root().join("target/thumbv7em-none-eabihf/flight");
    match example {
        Some(e) => {
            run(cmd.args(["--example", e]))?;
            Ok(dir.join("examples").join(e))
        }
        None => {
            run(&mut cmd)?;
            Ok(dir.join("firmware-stm32"))
        }
    }
}

fn qemu() -> Result<(), String> {
    let fw = build_fixed_input()?;
    let out = run(&mut qemu_command(&fw))?;
    print!("{out}");
    Ok(())
}

/// `qemu-system-arm` on the netduinoplus2 (STM32F405) with semihosting and
/// `-icount shift=0`: one virtual nanosecond per instruction, so SysTick readings count
/// instructions (see firmware-stm32 and ekf-bench).
pub(crate) fn qemu_command(elf: &Path) -> Command {
    let mut c = Command::new("qemu-system-arm");
    c.args([
        "-cpu",
        "cortex-m4",
        "-machine",
        "netduinoplus2",
        "-nographic",
        "-icount",
        "shift=0",
        "-semihosting-config",
        "enable=on,target=native",
        "-kernel",
    ])
    .arg(elf)
    .current_dir(root());
    c
}
