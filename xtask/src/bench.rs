//! `cargo xtask record-inputs` and `cargo xtask bench [--check]`.

use std::collections::BTreeMap;
use std::fs;
use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::{build_lib_for_size, llvm_size, qemu_command, root, run, sizes};

/// The recording the benchmark reads.
const RECORDING: &str = "ekf-bench/data/thesis4-60s.bin";
/// Steps of the recording (60 s at 20 Hz, plus step 0).
const STEPS: usize = 1201;
/// f32 words per step record after the flags word.
const WORDS: usize = 26;
/// The paint cortex-m-rt's `paint-stack` leaves on unused stack.
const PAINT: u32 = 0xCCCC_CCCC;
/// STM32F405 SRAM (the `memory.x` of `ekf-bench`).
const RAM_START: u32 = 0x2000_0000;
const RAM_LEN: u32 = 128 * 1024;
/// A committed count may grow by this fraction before `--check` fails.
const TOLERANCE: f64 = 0.02;

const TARGETS: [(&str, &str, &str); 2] = [
    ("m4", "thumbv7em-none-eabihf", "Cortex-M4F"),
    ("m0", "thumbv6m-none-eabi", "Cortex-M0"),
];

/// Fly `thesis-4` for 60 s (seed 1) and store what the drivers decoded.
pub fn record_inputs() -> Result<(), String> {
    let out = root().join("target/bench-record");
    run(Command::new("cargo")
        .args([
            "run",
            "--quiet",
            "--release",
            "-p",
            "host-sim",
            "--",
            "run",
            "--scenario",
            "thesis-4",
            "--duration",
            "60",
            "--seed",
            "1",
            "--out",
        ])
        .arg(&out))?;
    let csv = fs::read_to_string(out.join("measurements.csv"))
        .map_err(|e| format!("measurements.csv: {e}"))?;
    let mut flags = vec![0u32; STEPS];
    let mut words = vec![[0f32; WORDS]; STEPS];
    // The first line names units and frames, the second the columns.
    for (n, line) in csv
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.starts_with('#'))
        .skip(1)
    {
        let c: Vec<&str> = line.split(',').collect();
        if c.len() != 9 {
            return Err(format!(
                "measurements.csv line {}: {} fields",
                n + 1,
                c.len()
            ));
        }
        let num = |i: usize| -> Result<f32, String> {
            c[i].parse::<f32>()
                .map_err(|e| format!("measurements.csv line {} field {}: {e}", n + 1, i + 1))
        };
        let t: f64 = c[0]
            .parse()
            .map_err(|e| format!("measurements.csv line {}: time: {e}", n + 1))?;
        let k = (t / 0.05).round() as usize;
        if k >= STEPS {
            continue;
        }
        let (bit, at, with_ref, count) = match c[1] {
            "gyro" => (1, 0, false, 3),
            "mag" => (2, 3, true, 3),
            "sun1" => (4, 9, true, 3),
            "sun2" => (8, 15, true, 3),
            "star" => (16, 21, false, 4),
            other => return Err(format!("measurements.csv line {}: sensor {other}", n + 1)),
        };
        flags[k] |= bit;
        for i in 0..count {
            words[k][at + i] = num(2 + i)?;
        }
        if with_ref {
            for i in 0..3 {
                words[k][at + 3 + i] = num(6 + i)?;
            }
        }
    }
    let mut bytes = Vec::with_capacity(8 + STEPS * 4 * (WORDS + 1));
    bytes.extend_from_slice(b"EKFB");
    bytes.extend_from_slice(&(STEPS as u32).to_le_bytes());
    for k in 0..STEPS {
        bytes.extend_from_slice(&flags[k].to_le_bytes());
        for w in words[k] {
            bytes.extend_from_slice(&w.to_le_bytes());
        }
    }
    let path = root().join(RECORDING);
    fs::write(&path, &bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    println!(
        "wrote {} ({} steps, {} B)",
        path.display(),
        STEPS,
        bytes.len()
    );
    Ok(())
}

fn missing_qemu() -> String {
    "qemu-system-arm not found: apt-get install qemu-system-arm (QEMU ≥ 7.2, for the netduinoplus2 board)".into()
}

/// Run the benchmark ELF; its `key value` lines.
fn counts(elf: &Path) -> Result<BTreeMap<String, u64>, String> {
    let mut child = qemu_command(elf)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|_| missing_qemu())?;
    let status = wait(&mut child, Duration::from_secs(600))?;
    let mut out = String::new();
    if let Some(mut s) = child.stdout.take() {
        let _ = s.read_to_string(&mut out);
    }
    if !status || !out.lines().any(|l| l == "done") {
        return Err(format!("{} did not finish:\n{out}", elf.display()));
    }
    let mut m = BTreeMap::new();
    for line in out.lines() {
        if let Some((k, v)) = line.split_once(' ')
            && let Ok(v) = v.trim().parse::<u64>()
        {
            m.insert(k.to_string(), v);
        }
    }
    Ok(m)
}

fn wait(child: &mut Child, limit: Duration) -> Result<bool, String> {
    let start = Instant::now();
    loop {
        if let Some(s) = child.try_wait().map_err(|e| e.to_string())? {
            return Ok(s.success());
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            return Err("QEMU run timed out".into());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Address of the first symbol whose name contains `name`.
fn symbol(nm: &Path, elf: &Path, name: &str) -> Result<u32, String> {
    let out = run(Command::new(nm).arg(elf))?;
    out.lines()
        .filter_map(|l| {
            let mut it = l.split_whitespace();
            let addr = it.next()?;
            let _kind = it.next()?;
            let sym = it.next()?;
            (sym.contains(name)).then(|| u32::from_str_radix(addr, 16).ok())?
        })
        .next()
        .ok_or(format!("symbol {name} not in {}", elf.display()))
}

/// Send one monitor command and read up to the next prompt.
fn monitor(s: &mut UnixStream, cmd: &str) -> Result<String, String> {
    if !cmd.is_empty() {
        s.write_all(format!("{cmd}\n").as_bytes())
            .map_err(|e| e.to_string())?;
    }
    let mut acc = Vec::new();
    let mut buf = [0u8; 512];
    let start = Instant::now();
    while !String::from_utf8_lossy(&acc).contains("(qemu) ") {
        if start.elapsed() > Duration::from_secs(20) {
            return Err(format!("QEMU monitor did not answer `{cmd}`"));
        }
        match s.read(&mut buf) {
            Ok(0) => return Err("QEMU monitor closed".into()),
            Ok(n) => acc.extend_from_slice(&buf[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
            Err(e) => return Err(e.to_string()),
        }
    }
    Ok(String::from_utf8_lossy(&acc).into_owned())
}

/// Deepest stack of the probe's steps, bytes.
fn stack_probe(elf: &Path, tag: &str) -> Result<u64, String> {
    let nm = crate::llvm_tool("llvm-nm")?;
    let sp_addr = symbol(&nm, elf, "PROBE_SP")?;
    let done_addr = symbol(&nm, elf, "PROBE_DONE")?;
    let dir = root().join("target/bench");
    fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let sock = dir.join(format!("monitor-{tag}.sock"));
    let dump = dir.join(format!("ram-{tag}.bin"));
    let _ = fs::remove_file(&sock);
    let _ = fs::remove_file(&dump);
    let mut child = qemu_command(elf)
        .arg("-monitor")
        .arg(format!("unix:{},server=on,wait=off", sock.display()))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|_| missing_qemu())?;
    let result = (|| {
        let start = Instant::now();
        let mut s = loop {
            if let Ok(s) = UnixStream::connect(&sock) {
                break s;
            }
            if start.elapsed() > Duration::from_secs(20) {
                return Err("QEMU monitor socket did not appear".to_string());
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        s.set_read_timeout(Some(Duration::from_millis(200)))
            .map_err(|e| e.to_string())?;
        monitor(&mut s, "")?;
        loop {
            let r = monitor(&mut s, &format!("xp /1wx {done_addr:#x}"))?;
            let v = r
                .lines()
                .find_map(|l| l.split(": ").nth(1))
                .and_then(|v| u32::from_str_radix(v.trim().trim_start_matches("0x"), 16).ok());
            match v {
                Some(1) => break,
                Some(2) => return Err("the stack probe's filter run failed".into()),
                _ => {}
            }
            if start.elapsed() > Duration::from_secs(300) {
                return Err("the stack probe did not finish".into());
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        monitor(
            &mut s,
            &format!(
                "pmemsave {RAM_START:#x} {RAM_LEN:#x} \"{}\"",
                dump.display()
            ),
        )?;
        let _ = s.write_all(b"quit\n");
        Ok(())
    })();
    let _ = wait(&mut child, Duration::from_secs(20));
    result?;
    let ram = fs::read(&dump).map_err(|e| format!("{}: {e}", dump.display()))?;
    let word = |addr: u32| -> u32 {
        let o = (addr - RAM_START) as usize;
        u32::from_le_bytes([ram[o], ram[o + 1], ram[o + 2], ram[o + 3]])
    };
    let sp = word(sp_addr);
    if !(RAM_START..RAM_START + RAM_LEN).contains(&sp) {
        return Err(format!("probe stack pointer {sp:#x} outside RAM"));
    }
    // The lowest word below the probe's start that lost its paint.
    let mut low = sp;
    let mut a = sp;
    while a > RAM_START + 4 {
        a -= 4;
        if word(a) != PAINT {
            low = a;
        }
        // Stop after 4 KiB of untouched paint below the lowest use.
        if low - a > 4096 {
            break;
        }
    }
    Ok(u64::from(sp - low))
}

fn ekf_core_text(target: &str) -> Result<u64, String> {
    let lib = build_lib_for_size(target, "ekf-core")?;
    Ok(sizes(&llvm_size()?, &lib)?.0)
}

fn first_line(cmd: &mut Command) -> String {
    run(cmd)
        .ok()
        .and_then(|s| s.lines().next().map(str::to_string))
        .unwrap_or_else(|| "unknown".into())
}

/// One target's instruction counts and worst step stack, from its built ELFs.
fn measure_target(tag: &str, target: &str) -> Result<BTreeMap<String, u64>, String> {
    let dir = root().join("target").join(target).join("flight");
    let mut all = BTreeMap::new();
    println!("counting instructions on {target} under QEMU …");
    for (k, v) in counts(&dir.join("ekf-bench"))? {
        if k != "calibration_ticks" {
            all.insert(format!("{tag}.{k}"), v);
        }
    }
    println!("measuring the worst stack of a step on {target} …");
    all.insert(
        format!("{tag}.stack_step"),
        stack_probe(&dir.join("stack-probe"), tag)?,
    );
    Ok(all)
}

/// Every figure: instruction counts per target (`m4.flight.step_mean`, …), stack and
/// sizes. The targets' QEMU runs go side by side: `-icount` makes every count a count
/// of instructions, whatever else the machine runs.
fn measure() -> Result<BTreeMap<String, u64>, String> {
    for (_, target, _) in TARGETS {
        run(Command::new("cargo").args([
            "build",
            "--quiet",
            "--profile",
            "flight",
            "-p",
            "ekf-bench",
            "--target",
            target,
        ]))?;
    }
    let per_target: Vec<Result<BTreeMap<String, u64>, String>> = std::thread::scope(|s| {
        let runs: Vec<_> = TARGETS
            .iter()
            .map(|(tag, target, _)| s.spawn(move || measure_target(tag, target)))
            .collect();
        runs.into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err("a QEMU run panicked".into()))
            })
            .collect()
    });
    let mut all = BTreeMap::new();
    for r in per_target {
        all.extend(r?);
    }
    for (tag, target) in [
        ("m4", "thumbv7em-none-eabihf"),
        ("m0", "thumbv6m-none-eabi"),
        ("msp430", "msp430-none-elf"),
    ] {
        all.insert(format!("{tag}.ekf_core_text"), ekf_core_text(target)?);
    }
    Ok(all)
}

pub fn bench(check: bool) -> Result<(), String> {
    let path = root().join("BENCHMARKS.md");
    let now = measure()?;
    if check {
        let text = fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let old = crate::benchmarks_md::committed(&text);
        if old.is_empty() {
            return Err("BENCHMARKS.md has no counts block".into());
        }
        let mut failed = Vec::new();
        for (k, &was) in &old {
            let counted = k.contains(".flight.")
                || k.contains(".dense.")
                || k.contains(".augmented.")
                || k.contains(".command.")
                || k.contains(".gyroless.");
            let Some(&is) = now.get(k) else {
                if counted {
                    failed.push(format!("{k}: no longer measured"));
                }
                continue;
            };
            let grew = is as f64 > was as f64 * (1.0 + TOLERANCE);
            println!(
                "{k:<36} committed {was:>9} now {is:>9} {}",
                if grew && counted { "GREW > 2 %" } else { "" }
            );
            if grew && counted {
                failed.push(format!("{k}: {was} → {is}"));
            }
        }
        if failed.is_empty() {
            println!("instruction counts within 2 % of BENCHMARKS.md");
            return Ok(());
        }
        return Err(format!(
            "instruction counts grew by more than 2 %:\n  {}",
            failed.join("\n  ")
        ));
    }
    let mut md = render(&now);
    // The flight image's section is `qemu-flight --write`'s: kept as it is.
    if let Some(block) = fs::read_to_string(&path)
        .ok()
        .and_then(|t| crate::benchmarks_md::section_of(&t).map(str::to_string))
    {
        md.push('\n');
        md.push_str(&block);
        md.push('\n');
    }
    fs::write(&path, md).map_err(|e| format!("{}: {e}", path.display()))?;
    println!("wrote {}", path.display());
    crate::readme::readme(false)
}

/// BENCHMARKS.md's telecommand-authentication section.
fn render_commands(g: &dyn Fn(&str) -> u64) -> String {
    let mut s = String::new();
    s += "\n## Telecommand authentication\n\n";
    s += "Instructions of `flight::sdls::Security::receive` on one packet sealed as the ground\n";
    s += "seals it (`ekf-bench/src/command.rs`): CRC, security header, AES-256-CMAC (RustCrypto\n";
    s += "`aes` and `cmac`, software AES on both cores), the anti-replay window, and the command's\n";
    s += "parse. Means over 62 routine commands, 16 state vectors, the 2 commands whose sequence\n";
    s += "numbers passed the reservation (the record encoded, its MAC taken and saved to a RAM\n";
    s += "store; a flash write adds the part's programming time) and 16 forgeries.\n\n";
    s += "| packet | Cortex-M4F | Cortex-M0 |\n|---|---:|---:|\n";
    for (name, key) in [
        (
            "routine command, 4-byte payload (gate probability)",
            "routine",
        ),
        ("state vector, 56-byte payload", "long"),
        ("routine command that saves the record", "with_save"),
        ("forgery (refused at the MAC)", "forged"),
    ] {
        s += &format!(
            "| {name} | {} | {} |\n",
            g(&format!("m4.command.{key}")),
            g(&format!("m0.command.{key}"))
        );
    }
    s
}

fn render_gyroless(g: &dyn Fn(&str) -> u64) -> String {
    let mut s = String::new();
    s += "\n## Gyro-less attitude\n\n";
    s += "Instructions of `flight::gyroless::GyroLess::update` on one tick's directions\n";
    s += "(`ekf-bench/src/gyroless.rs`): the false-Sun checks, QUEST, Shuster's covariance,\n";
    s += "the residual check and the rate. Means over 32 solutions of each set.\n\n";
    s += "| directions | Cortex-M4F | Cortex-M0 |\n|---|---:|---:|\n";
    for (name, key) in [
        ("a sun sensor and the magnetometer", "sun_mag"),
        (
            "both sun sensors, the magnetometer, the star tracker (two solutions: the tracker's, then the sun and field set checked against it)",
            "full",
        ),
    ] {
        s += &format!(
            "| {name} | {} | {} |\n",
            g(&format!("m4.gyroless.{key}")),
            g(&format!("m0.gyroless.{key}"))
        );
    }
    s
}

fn render(m: &BTreeMap<String, u64>) -> String {
    let g = |k: &str| m.get(k).copied().unwrap_or(0);
    let commit = first_line(Command::new("git").args(["rev-parse", "--short", "HEAD"]));
    let rustc = first_line(Command::new("rustc").arg("-V"));
    let qemu = first_line(Command::new("qemu-system-arm").arg("--version"));
    let cpu = fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let mut s = String::new();
    s += "# Benchmarks\n\n";
    s += "Written by `cargo xtask bench`; `cargo xtask bench --check` (run by `.ci/run`) fails when an\n";
    s += "instruction count grows by more than 2 % over the figures below.\n\n";
    s += &format!(
        "- commit `{commit}`, `{rustc}`, `{qemu}`\n- host CPU: {cpu} (the counts do not depend on it)\n\n"
    );
    s += "## Method\n\n";
    s += "`ekf-bench` runs the flight `Mekf` and a dense textbook MEKF (`ekf_core::baseline::DenseMekf`:\n";
    s += "body-frame error, full 6×6 `ΦPΦᵀ + Q`, all of a step's measurements stacked into one batch\n";
    s +=
        "update with one general inverse, dense Joseph form) in one binary, on the same recorded\n";
    s += "inputs: 60 s of `thesis-4` (seed 1) as the production drivers decoded them in `host-sim`\n";
    s += "(`ekf-bench/data/thesis4-60s.bin`, `cargo xtask record-inputs`). The first 30 s converge\n";
    s +=
        "the filter; the next 600 steps are timed. Magnetometer every step, sun sensor 2 at 5 Hz\n";
    s += "(sun sensor 1 is out of view in this stretch), star tracker at 1 Hz. The every-sensor\n";
    s += "step adds a sun sensor 1 reading consistent with the estimate to each star step.\n\n";
    s += "Instructions are counted exactly: QEMU 7.2 `netduinoplus2` (STM32F405) with `-icount shift=0`\n";
    s += "advances its virtual clock 1 ns per instruction; SysTick on that clock is calibrated\n";
    s += "against `cortex_m::asm::delay(1 000 000)`, exactly 2 000 002 instructions (resolution ≈ 6\n";
    s += "instructions per reading). The Cortex-M0 figures are the `thumbv6m-none-eabi` build (soft\n";
    s +=
        "float) executed on the same emulated core: the ARMv6-M instruction stream is the one an\n";
    s += "M0 executes, so its instruction count is the M0's (cycles are not modelled on either).\n";
    s += "Each per-operation figure is a mean over the timed steps on copies of the filter.\n\n";
    s += "## Instructions\n\n";
    s += "| operation | M4F flight | M4F dense | dense / flight | M0 flight | M0 dense | dense / flight |\n";
    s += "|---|---:|---:|---:|---:|---:|---:|\n";
    let rows = [
        ("propagate", "propagate"),
        ("star-tracker update", "update_star"),
        ("sun-sensor update", "update_sun"),
        ("magnetometer update", "update_mag"),
        ("**average `thesis-4` 20 Hz step**", "step_mean"),
        ("largest recorded step", "step_max"),
        ("every sensor at once (propagate + 4 updates)", "step_worst"),
        ("propagate at 0.06 °/s", "propagate_0.06dps"),
        ("propagate at 1 °/s", "propagate_1dps"),
        ("propagate at 2 °/s", "propagate_2dps"),
        ("propagate at 10 °/s", "propagate_10dps"),
    ];
    for (name, key) in rows {
        let ratio = |a: u64, b: u64| {
            if a == 0 {
                "–".to_string()
            } else {
                format!("{:.1}×", b as f64 / a as f64)
            }
        };
        let (f4, d4) = (
            g(&format!("m4.flight.{key}")),
            g(&format!("m4.dense.{key}")),
        );
        let (f0, d0) = (
            g(&format!("m0.flight.{key}")),
            g(&format!("m0.dense.{key}")),
        );
        s += &format!(
            "| {name} | {f4} | {d4} | {} | {f0} | {d0} | {} |\n",
            ratio(f4, d4),
            ratio(f0, d0)
        );
    }
    s += &format!(
        "\nWith the nine gyro scale-factor and misalignment states estimated \
         (`FilterConfig::gyro_calibration`), the average `thesis-4` step is {} instructions on \
         the Cortex-M4F and {} on the Cortex-M0.\n",
        g("m4.augmented.step_mean"),
        g("m0.augmented.step_mean")
    );
    s += "\n## Square root\n\n";
    s += "Mean instructions per call over 64 values from 1e-12 to 1e6. `ekf_core::math::sqrt` is the\n";
    s += "exponent-halving estimate plus three Newton steps and a residual correction (within 1 ulp\n";
    s += "of the correctly rounded root, `cargo test -p ekf-core --test closed_form`) on targets\n";
    s += "with an FPU, and `libm::sqrtf` (a bit-by-bit integer routine on every Arm target) on\n";
    s += "soft-float ones, where the integer loop is the cheaper of the two.\n\n";
    s += "| routine | Cortex-M4F | Cortex-M0 |\n|---|---:|---:|\n";
    s += &format!(
        "| `ekf_core::math::sqrt` (the filter's) | {} | {} |\n",
        g("m4.sqrt.math"),
        g("m0.sqrt.math")
    );
    s += &format!(
        "| `ekf_core::math::sqrt_newton` | {} | {} |\n",
        g("m4.sqrt.newton"),
        g("m0.sqrt.newton")
    );
    s += &format!(
        "| `libm::sqrtf` | {} | {} |\n",
        g("m4.sqrt.libm"),
        g("m0.sqrt.libm")
    );
    s += &render_commands(&g);
    s += &render_gyroless(&g);
    s += "\n## Memory\n\n";
    s += "| figure | value |\n|---|---:|\n";
    s += &format!(
        "| `size_of::<Mekf>()` (Cortex-M4F) | {} B |\n",
        g("m4.size_of_mekf")
    );
    s += &format!(
        "| `size_of::<Mekf>()` (Cortex-M0) | {} B |\n",
        g("m0.size_of_mekf")
    );
    s += &format!(
        "| worst stack of a step, Cortex-M4F | {} B |\n",
        g("m4.stack_step")
    );
    s += &format!(
        "| worst stack of a step, Cortex-M0 | {} B |\n",
        g("m0.stack_step")
    );
    s += &format!(
        "| `ekf-core` text, thumbv7em-none-eabihf | {} B |\n",
        g("m4.ekf_core_text")
    );
    s += &format!(
        "| `ekf-core` text, thumbv6m-none-eabi | {} B |\n",
        g("m0.ekf_core_text")
    );
    s += &format!(
        "| `ekf-core` text, msp430-none-elf | {} B |\n",
        g("msp430.ekf_core_text")
    );
    s += "\nText is the crate's own object code (`llvm-size` on the rlib of the `size` profile:\n";
    s += "the flight profile without LTO). The stack figure is from `stack-probe`: the flight\n";
    s += "filter's steps alone on a stack painted by cortex-m-rt, RAM dumped through the QEMU\n";
    s += "monitor; the deepest unpainted word below the stack pointer of the frame that calls `propagate`\n";
    s += "and `update`: the stack a step needs beyond its caller.\n\n";
    s += "## Targets\n\n";
    let targets = [
        (
            "average `thesis-4` step ≤ 3 000 instructions, Cortex-M4F",
            g("m4.flight.step_mean") <= 3000,
        ),
        (
            "average `thesis-4` step ≤ 60 000 instructions, Cortex-M0",
            g("m0.flight.step_mean") <= 60_000,
        ),
        (
            "≥ 4× fewer than the dense baseline, Cortex-M4F",
            g("m4.dense.step_mean") >= 4 * g("m4.flight.step_mean"),
        ),
        (
            "≥ 4× fewer than the dense baseline, Cortex-M0",
            g("m0.dense.step_mean") >= 4 * g("m0.flight.step_mean"),
        ),
        (
            "`ekf-core` ≤ 16 KiB text, thumbv7em",
            g("m4.ekf_core_text") <= 16384,
        ),
        (
            "`ekf-core` ≤ 16 KiB text, thumbv6m",
            g("m0.ekf_core_text") <= 16384,
        ),
        ("`Mekf` ≤ 1 KiB", g("m4.size_of_mekf") <= 1024),
    ];
    for (t, ok) in targets {
        s += &format!("- {} {t}\n", if ok { "met:" } else { "**not met:**" });
    }
    s += "\n<!-- counts (read by `cargo xtask bench --check`)\n";
    for (k, v) in m {
        s += &format!("{k} {v}\n");
    }
    s += "-->\n";
    s
}
