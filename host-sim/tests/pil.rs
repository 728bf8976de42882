//! Processor in the loop: the release firmware's `pil` build flies a short thesis-4
//! under QEMU and must agree with the host build of the same application on the same
//! scenario and seed (see the host-sim/README.md, "Processor in the loop"). Skipped, with the
//! reason printed, when `qemu-system-arm` is not installed.

use std::path::Path;

use host_sim::campaigns::pil::{Comparison, InstructionStats};
use host_sim::run::{RunOptions, run};
use host_sim::scenario::Scenario;
use host_sim::spacecraft::pil::{self, PilOptions};

#[test]
fn firmware_under_qemu_flies_as_the_host_build_does() {
    if !pil::qemu_available(Path::new("qemu-system-arm")) {
        eprintln!(
            "skipped: qemu-system-arm is not installed ({})",
            pil::INSTALL_QEMU
        );
        return;
    }
    let sc = Scenario::built_in("thesis-4")
        .expect("built-in")
        .with_duration(Some(60.0))
        .with_metrics_from(Some(20.0));
    let opts = RunOptions {
        seed: 1,
        log: true,
        series_every: 0,
    };
    let board = host_sim::campaigns::pil::run(&sc, opts, &PilOptions::default()).expect("PIL run");
    let host = run(&sc, opts).expect("host run");

    // The acceptance checks: RMS within the margin, every tick inside the instruction
    // budget, no telemetry lost.
    let stats = InstructionStats::of(&board.instructions, 1.0 / sc.step_s);
    let c = Comparison::of(&host.summary, &board.summary, &stats);
    c.print();
    assert!(c.pass(), "{c:?}");

    // Stronger: the same code gives the same numbers. Every estimate sent down and
    // every measurement the drivers decoded is identical, bit for bit.
    let (hl, bl) = (host.logs.expect("logs"), board.logs.expect("logs"));
    assert_eq!(hl.est.len(), bl.est.len());
    for (h, b) in hl.est.iter().zip(&bl.est) {
        assert_eq!(h.t, b.t);
        assert_eq!(h.q.map(f32::to_bits), b.q.map(f32::to_bits), "t = {}", h.t);
        assert_eq!(h.sigma.map(f32::to_bits), b.sigma.map(f32::to_bits));
    }
    assert_eq!(hl.meas.len(), bl.meas.len());
    for (h, b) in hl.meas.iter().zip(&bl.meas) {
        assert_eq!((h.t, h.sensor, h.m, h.r), (b.t, b.sensor, b.m, b.r));
    }
    assert_eq!(host.summary.nees_mean, board.summary.nees_mean);
    assert_eq!(
        host.summary.telemetry_frames,
        board.summary.telemetry_frames
    );

    // One count per tick, each a real flight tick: at least a propagation's worth
    // (thousands of instructions, BENCHMARKS.md), far inside the 8.4 M budget.
    let ticks = (60.0 / sc.step_s).round() as usize + 1;
    assert_eq!(board.instructions.len(), ticks);
    assert!(
        board.instructions.iter().skip(1).all(|&n| n > 2_000),
        "{stats:?}"
    );
    assert!(stats.max_share < 0.2, "{stats:?}");
}

/// The serial transport of `pil --serial` (a dev board on USB-serial adapters), tested
/// on pseudo-terminals: QEMU's three USARTs as `/dev/pts/N`, opened and set raw by the
/// simulator as it would a board's, the board held stopped until they are open (a
/// board says hello once, after it boots). The flight must be the host build's, bit
/// for bit, as over QEMU's sockets.
#[test]
fn the_board_link_runs_over_serial_ports() {
    use std::io::{BufRead, BufReader, Write};
    use std::process::{Command, Stdio};
    if !pil::qemu_available(Path::new("qemu-system-arm")) {
        eprintln!(
            "skipped: qemu-system-arm is not installed ({})",
            pil::INSTALL_QEMU
        );
        return;
    }
    let firmware = pil::build_firmware().expect("pil firmware");
    let mut qemu = Command::new("qemu-system-arm")
        .args(["-M", pil::MACHINE, "-cpu", "cortex-m4", "-display", "none"])
        .args([
            "-icount",
            "shift=0",
            "-semihosting-config",
            "enable=on,target=native",
        ])
        .args(["-S", "-monitor", "stdio"])
        .args([
            "-serial", "pty", "-serial", "pty", "-serial", "pty", "-kernel",
        ])
        .arg(&firmware)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("qemu starts");
    // "char device redirected to /dev/pts/N (label serialK)", on either stream.
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    for pipe in [
        qemu.stdout
            .take()
            .map(|p| Box::new(p) as Box<dyn std::io::Read + Send>),
        qemu.stderr
            .take()
            .map(|p| Box::new(p) as Box<dyn std::io::Read + Send>),
    ]
    .into_iter()
    .flatten()
    {
        let tx = tx.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
    }
    let mut ptys = [None, None, None];
    let until = std::time::Instant::now() + std::time::Duration::from_secs(20);
    while ptys.iter().any(Option::is_none) && std::time::Instant::now() < until {
        let Ok(line) = rx.recv_timeout(std::time::Duration::from_secs(1)) else {
            continue;
        };
        let (Some(a), Some(k)) = (line.find("/dev/pts/"), line.find("(label serial")) else {
            continue;
        };
        let path = line[a..]
            .split_whitespace()
            .next()
            .unwrap_or_default()
            .to_string();
        let i = line[k + 13..].chars().next().and_then(|c| c.to_digit(10));
        if let Some(slot) = i.and_then(|i| ptys.get_mut(i as usize)) {
            *slot = Some(std::path::PathBuf::from(path));
        }
    }
    let ports = ptys.map(|p| p.expect("QEMU named its three pseudo-terminals"));
    // Let the board run once the simulator has had time to open its ports (QEMU looks
    // for a connected terminal once a second).
    let mut monitor = qemu.stdin.take().expect("monitor");
    let go = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_secs(3));
        let _ = monitor.write_all(b"cont\n");
        monitor
    });
    let sc = Scenario::built_in("thesis-4")
        .expect("built-in")
        .with_duration(Some(20.0))
        .with_metrics_from(Some(5.0));
    let opts = RunOptions {
        seed: 1,
        log: true,
        series_every: 0,
    };
    let serial = PilOptions {
        serial: Some(ports),
        ..PilOptions::default()
    };
    let board = host_sim::campaigns::pil::run(&sc, opts, &serial);
    let mut monitor = go.join().expect("monitor thread");
    let _ = monitor.write_all(b"quit\n");
    let _ = qemu.wait();
    let board = board.expect("PIL over serial ports");
    let host = run(&sc, opts).expect("host run");
    let (hl, bl) = (host.logs.expect("logs"), board.logs.expect("logs"));
    assert!(hl.est.len() > 300, "{} estimates", hl.est.len());
    assert_eq!(hl.est.len(), bl.est.len());
    for (h, b) in hl.est.iter().zip(&bl.est) {
        assert_eq!(h.t, b.t);
        assert_eq!(h.q.map(f32::to_bits), b.q.map(f32::to_bits), "t = {}", h.t);
    }
    assert_eq!(
        host.summary.telemetry_frames,
        board.summary.telemetry_frames
    );
}
