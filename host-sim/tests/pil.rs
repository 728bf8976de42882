//! Processor in the loop: the release firmware's `pil` build flies a short thesis-4
//! under QEMU and must agree with the host build of the same application on the same
//! scenario and seed (see the README, "Processor in the loop"). Skipped, with the
//! reason printed, when `qemu-system-arm` is not installed.

use std::path::Path;

use host_sim::pil::{self, Comparison, InstructionStats, PilOptions};
use host_sim::run::{RunOptions, run};
use host_sim::scenario::Scenario;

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
    let board = pil::run(&sc, opts, &PilOptions::default()).expect("PIL run");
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
