//! `cargo xtask qemu-flight`: the release flight image — the binary that is flashed,
//! not a variant — booted on QEMU's netduinoplus2 (STM32F405) for 30 s of board time
//! (Boot, WaitImu, then GyroLess once the IMU start-up has failed `imu_fault_limit`
//! times), its USART1 telemetry decoded with the ground's decoder (`flight::link`) and
//! its USART3 output read as the GPS receiver would.
//!
//! QEMU's STM32F405 has no crystal or PLL that ever reports ready, no IMU on SPI2 and
//! no GPS receiver, so the image must show the ways down it was built with: the clock
//! on the internal oscillator, reported; the timer tick running the application
//! without data-ready; the GPS configuration commands sent and repeated while no log
//! comes back. QEMU clocks its STM32 timers at 1 GHz whatever the RCC says, so TIM2,
//! set up for 1 MHz at the 16 MHz HSI, counts 62.5 MHz of QEMU's virtual time; run
//! with `-icount shift=0` (one instruction a virtual nanosecond) that is 16
//! instructions a board microsecond — the HSI core's own rate — and host I/O (QEMU
//! writes each USART byte to its file) takes no board time. `sleep=off` skips the idle
//! time between ticks. Every check here is on board time, as the telemetry stamps it.
//!
//! At the end QEMU's monitor saves SRAM and the vector table: the initial stack pointer
//! must be the top of SRAM (`_stack_start`), and the stack painted at reset
//! (cortex-m-rt's `paint-stack`) shows the deepest the stack went.

use crate::benchmarks_md::{BEGIN, END};
use std::io::Write as _;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use flight::link::{Deframer, Mode, Status, Telemetry, parse_telemetry};

/// Board time to fly, µs.
const BOARD_TIME_US: u64 = 30_000_000;
/// Give up after this long on the wall clock.
const WALL_LIMIT: Duration = Duration::from_secs(90);
/// SRAM: 128 KiB at 0x2000_0000.
const SRAM: (u32, u32) = (0x2000_0000, 0x2_0000);
/// The stack must keep this much unused below its deepest point, bytes.
pub const STACK_MARGIN: u32 = 16 * 1024;
/// cortex-m-rt's `STACK_PAINT_VALUE`.
const PAINT: u32 = 0xCCCC_CCCC;
/// The clock-source code for "HSI alone" (`BoardInfo::clock_source`).
const HSI_ALONE: u8 = 3;

/// What the run showed.
#[derive(Debug, Default)]
struct Seen {
    modes: Vec<(u64, Mode)>,
    statuses: Vec<(u64, Status)>,
    frames: usize,
    errors: usize,
    last_t_us: u64,
    backwards: usize,
}

fn decode(bytes: &[u8]) -> Seen {
    let mut d = Deframer::new();
    let mut s = Seen::default();
    for &b in bytes {
        let Some(r) = d.push(b) else { continue };
        let Ok(Ok((_, tm))) = r.map(parse_telemetry) else {
            s.errors += 1;
            continue;
        };
        s.frames += 1;
        match tm {
            Telemetry::Attitude(a) => {
                if a.t_us < s.last_t_us {
                    s.backwards += 1;
                }
                s.last_t_us = a.t_us;
                if s.modes.last().is_none_or(|&(_, m)| m != a.mode) {
                    s.modes.push((a.t_us, a.mode));
                }
            }
            Telemetry::Status(st) => s.statuses.push((s.last_t_us, st)),
            _ => {}
        }
    }
    s
}

fn symbol(elf: &Path, name: &str) -> Result<u32, String> {
    let nm = crate::llvm_tool("llvm-nm")?;
    let out = crate::run(Command::new(nm).arg(elf))?;
    out.lines()
        .find_map(|l| {
            let mut f = l.split_whitespace();
            let (addr, _, sym) = (f.next()?, f.next()?, f.next()?);
            (sym == name).then(|| u32::from_str_radix(addr, 16).ok())?
        })
        .ok_or_else(|| format!("{name} not in {}", elf.display()))
}

/// What a run leaves: USART1 (telemetry), USART3 (GPS commands), SRAM, and the
/// vector table's first words.
struct Captured {
    tm: Vec<u8>,
    gps: Vec<u8>,
    ram: Vec<u8>,
    vt: Vec<u8>,
}

/// Boot the image and wait for 30 s of board time.
fn fly(elf: &Path, dir: &Path) -> Result<Captured, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let [tm, gps, ram, vt] =
        ["usart1.bin", "usart3.bin", "sram.bin", "vectors.bin"].map(|f| dir.join(f));
    for f in [&tm, &gps, &ram, &vt] {
        let _ = std::fs::remove_file(f);
    }
    let mut child = Command::new("qemu-system-arm")
        .args([
            "-cpu",
            "cortex-m4",
            "-machine",
            "netduinoplus2",
            "-display",
            "none",
        ])
        .args(["-icount", "shift=0,sleep=off", "-monitor", "stdio"])
        .arg("-serial")
        .arg(format!("file:{}", tm.display()))
        .args(["-serial", "null", "-serial"])
        .arg(format!("file:{}", gps.display()))
        .arg("-kernel")
        .arg(elf)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("qemu-system-arm: {e}"))?;
    let start = Instant::now();
    let mut reported = 0;
    loop {
        std::thread::sleep(Duration::from_millis(200));
        let t = std::fs::read(&tm)
            .map(|b| decode(&b).last_t_us)
            .unwrap_or(0);
        if t / 5_000_000 > reported {
            reported = t / 5_000_000;
            eprintln!("qemu-flight: {} s of board time", reported * 5);
        }
        if t >= BOARD_TIME_US || start.elapsed() > WALL_LIMIT {
            break;
        }
        if let Ok(Some(status)) = child.try_wait() {
            return Err(format!("QEMU stopped early: {status}"));
        }
    }
    let (r0, rn) = SRAM;
    if let Some(stdin) = child.stdin.as_mut() {
        let cmds = format!(
            "stop\npmemsave {r0:#x} {rn:#x} \"{}\"\npmemsave 0x08000000 8 \"{}\"\nquit\n",
            ram.display(),
            vt.display()
        );
        stdin
            .write_all(cmds.as_bytes())
            .map_err(|e| format!("QEMU monitor: {e}"))?;
    }
    let out = child
        .wait_with_output()
        .map_err(|e| format!("qemu-system-arm: {e}"))?;
    let read = |p: &Path| std::fs::read(p).map_err(|e| format!("{}: {e}", p.display()));
    let stderr = String::from_utf8_lossy(&out.stderr);
    if stderr.contains("Lockup") || stderr.contains("fatal") {
        return Err(format!("QEMU: {stderr}"));
    }
    Ok(Captured {
        tm: read(&tm)?,
        gps: read(&gps)?,
        ram: read(&ram)?,
        vt: read(&vt)?,
    })
}

fn word(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

/// (initial SP, stack region bytes, deepest use bytes).
fn stack(elf: &Path, ram: &[u8], vt: &[u8]) -> Result<(u32, u32, u32), String> {
    let top = symbol(elf, "_stack_start")?;
    let bottom = symbol(elf, "_stack_end")?;
    let sp = word(vt, 0).ok_or("vector table not saved")?;
    let (r0, rn) = SRAM;
    if sp != top || top != r0 + rn {
        return Err(format!(
            "initial SP {sp:#010x}, _stack_start {top:#010x}: both must be the top of SRAM {:#010x}",
            r0 + rn
        ));
    }
    if bottom < r0 || bottom >= top {
        return Err(format!(
            "_stack_end {bottom:#010x} outside SRAM below the stack top"
        ));
    }
    let first = (bottom - r0) as usize;
    let deepest = (first..(top - r0) as usize)
        .step_by(4)
        .find(|&a| word(ram, a) != Some(PAINT))
        .ok_or("no stack used at all: was the stack painted?")?;
    Ok((sp, top - bottom, top - r0 - deepest as u32))
}

fn check(seen: &Seen, gps: &[u8]) -> Vec<String> {
    let mut bad = Vec::new();
    let modes: Vec<Mode> = seen.modes.iter().map(|&(_, m)| m).collect();
    // No IMU on QEMU's SPI: the start-up fails until `imu_fault_limit` failures in a
    // row send the application gyro-less (with no sensors answering, attitude unknown).
    if modes != [Mode::Boot, Mode::WaitImu, Mode::GyroLess] {
        bad.push(format!(
            "modes {modes:?}, expected Boot, WaitImu, then GyroLess (no IMU on SPI)"
        ));
    }
    if seen.backwards > 0 {
        bad.push(format!(
            "board time went back {} times (a reset)",
            seen.backwards
        ));
    }
    if seen.errors > 0 {
        bad.push(format!(
            "{} frames refused by the ground decoder",
            seen.errors
        ));
    }
    let st = &seen.statuses;
    let span_s = seen.last_t_us as f64 * 1e-6;
    if (st.len() as f64) < 0.9 * span_s {
        bad.push(format!(
            "{} status packets in {span_s:.1} s: not 1 Hz",
            st.len()
        ));
    }
    // The first seconds of GyroLess poll the absent sun sensors until they back off
    // (`SUN_BACKOFF_AFTER` failed exchanges, 5 s at 5 Hz, each with its time-outs):
    // ticks run long there; after it the tick keeps its 50 ms.
    let gyroless_from = seen
        .modes
        .iter()
        .find(|&&(_, m)| m == Mode::GyroLess)
        .map_or(u64::MAX, |&(t, _)| t);
    for w in st.windows(2) {
        let dt = (w[1].0 - w[0].0) as f64 * 1e-6;
        let backing_off = (gyroless_from..gyroless_from + 7_000_000).contains(&w[1].0);
        if (dt - 1.0).abs() > 0.06 && !backing_off {
            bad.push(format!("status packets {dt:.3} s apart at {} µs", w[1].0));
            break;
        }
    }
    let boots: Vec<u32> = st.iter().map(|(_, s)| s.board.boots).collect();
    if boots.windows(2).any(|w| w[0] != w[1]) {
        bad.push(format!("boot count changed: {boots:?}"));
    }
    if let Some((_, last)) = st.last() {
        let (b, c) = (&last.board, &last.counters);
        if b.clock_source != HSI_ALONE {
            bad.push(format!(
                "clock source {} reported, expected {HSI_ALONE} (HSI alone)",
                b.clock_source
            ));
        }
        if b.panic_line != 0 {
            bad.push(format!("a panic recorded at line {}", b.panic_line));
        }
        if b.flags & 0b10 == 0 || c.imu_missing == 0 {
            bad.push("ticks not reported as from the timer".into());
        }
        // QEMU's flash holds the image alone: no sealed keys, so every telecommand is
        // refused, and the status packet says so.
        if last.security.flags & 0b100 == 0 {
            bad.push(format!(
                "security flags {:#04x}: a board without sealed keys must report bit 2",
                last.security.flags
            ));
        }
        let expected = (span_s / 3.0).floor() as u32;
        if c.gps_config_attempts + 1 < expected {
            bad.push(format!(
                "{} GPS configuration attempts in {span_s:.0} s, expected {expected}",
                c.gps_config_attempts
            ));
        }
        let com = count(gps, flight::gps_setup::COM_COMMAND);
        let log = count(gps, flight::gps_setup::LOG_COMMAND);
        // The last status packet may be older than the last attempt.
        let a = c.gps_config_attempts as usize;
        if com != 2 * log || log < a || !gps.starts_with(flight::gps_setup::COM_COMMAND) {
            bad.push(format!(
                "USART3 carried {com} COM and {log} LOG commands for {a} attempts"
            ));
        }
    } else {
        bad.push("no status packet".into());
    }
    bad
}

fn count(hay: &[u8], needle: &[u8]) -> usize {
    hay.windows(needle.len()).filter(|w| *w == needle).count()
}

/// The section for these figures; `step` the worst stack of a filter step on
/// Cortex-M4F, from BENCHMARKS.md's counts.
fn section(sp: u32, region: u32, used: u32, worst_tick_us: u32, step: u64) -> String {
    format!(
        "{BEGIN}\n## Flight image\n\n\
         Written by `cargo xtask qemu-flight --write`: the release flight image booted on \
         QEMU's netduinoplus2 for 30 s of board time (Boot, WaitImu on the timer tick, \
         then GyroLess after 20 failed IMU start-ups: QEMU has no IMU), its stack painted \
         at reset by cortex-m-rt and read back through the QEMU monitor. The run reaches \
         the NSP drivers (no sensor answers: every exchange times out, and the longest \
         tick is the first gyro-less ones' sun-sensor polls before they back off) but not \
         the filter; a filter step needs {step} B more on Cortex-M4F (the worst stack of \
         a step, above), well inside the margin.\n\n\
         | | |\n|---|---|\n\
         | initial stack pointer | `{sp:#010x}` (top of SRAM) |\n\
         | stack region (`_stack_end`..`_stack_start`) | {region} B |\n\
         | deepest use, `idle`'s frame with the application | {used} B |\n\
         | margin `.ci/run` requires | {STACK_MARGIN} B |\n\
         | longest tick (TIM2 board time) | {worst_tick_us} µs |\n{END}"
    )
}

fn write_section(sp: u32, region: u32, used: u32, worst_tick_us: u32) -> Result<(), String> {
    let path = crate::root().join("BENCHMARKS.md");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let step = crate::benchmarks_md::committed(&text)
        .get("m4.stack_step")
        .copied()
        .ok_or("BENCHMARKS.md has no m4.stack_step")?;
    let block = &section(sp, region, used, worst_tick_us, step);
    let out = match crate::benchmarks_md::section_of(&text) {
        Some(old) => text.replacen(old, block, 1),
        None => format!("{}\n\n{block}\n", text.trim_end()),
    };
    std::fs::write(&path, out).map_err(|e| format!("{}: {e}", path.display()))?;
    println!("wrote the flight image's section of {}", path.display());
    Ok(())
}

/// Build, boot, check; a summary on stdout; with `write`, the figures into
/// BENCHMARKS.md.
pub fn qemu_flight(write: bool) -> Result<(), String> {
    let elf = crate::build_firmware()?;
    let dir = crate::root().join("target/qemu-flight");
    let Captured { tm, gps, ram, vt } = fly(&elf, &dir)?;
    let seen = decode(&tm);
    let (sp, region, used) = stack(&elf, &ram, &vt)?;
    let last = seen.statuses.last().map(|(_, s)| *s);
    println!(
        "flight image on QEMU netduinoplus2: {:.1} s of board time",
        seen.last_t_us as f64 * 1e-6
    );
    println!(
        "  frames decoded {} (refused {}), status packets {}",
        seen.frames,
        seen.errors,
        seen.statuses.len()
    );
    println!(
        "  modes: {:?}",
        seen.modes
            .iter()
            .map(|&(t, m)| format!("{m:?} at {t} µs"))
            .collect::<Vec<_>>()
    );
    if let Some(s) = last {
        println!(
            "  clock source {}, BOR level {}, boots {}, ticks without IMU {}, GPS attempts {}, longest tick {} µs, security flags {:#04x}",
            s.board.clock_source,
            s.board.bor_level,
            s.board.boots,
            s.counters.imu_missing,
            s.counters.gps_config_attempts,
            s.board.worst_tick_us,
            s.security.flags
        );
    }
    println!("  USART3: {} bytes of GPS commands", gps.len());
    println!(
        "  initial SP {sp:#010x}; stack region {region} B, deepest use {used} B (margin required {STACK_MARGIN} B)"
    );
    let mut bad = check(&seen, &gps);
    if region.saturating_sub(used) < STACK_MARGIN {
        bad.push(format!(
            "stack: {used} B used of {region} B leaves less than {STACK_MARGIN} B"
        ));
    }
    if bad.is_empty() {
        println!("qemu-flight: passed");
        if write {
            let worst = last.map_or(0, |s| s.board.worst_tick_us);
            write_section(sp, region, used, worst)?;
        }
        Ok(())
    } else {
        Err(bad.join("; "))
    }
}
