//! A closed-loop run with the flight firmware under QEMU, its instruction figures, and
//! its comparison with the host build of the same scenario and seed.

use std::path::Path;

use crate::error::SimError;
use crate::scenario::Scenario;
use crate::spacecraft::onboard;
use crate::spacecraft::pil::{Pil, PilOptions};

/// Fly `sc` with the firmware under QEMU: the same loop, files and summary as
/// [`crate::run::run`], plus each tick's instruction count.
pub fn run(
    sc: &Scenario,
    opts: crate::run::record::RunOptions,
    pil: &PilOptions,
) -> Result<crate::run::record::RunResult, SimError> {
    let crate::run::Start { truth, devices } = crate::run::Start::new(sc, opts.seed)?;
    let setup = onboard::adis_setup(sc, &truth.inst.mag_sf, &truth.inst.mag_bias);
    let mut board = match &pil.serial {
        Some(ports) => Pil::start_serial(sc, devices, setup, pil, ports)?,
        None => Pil::start(sc, devices, setup, pil)?,
    };
    crate::run::fly(sc, opts, truth, &mut board, None)
}

/// Core clock the instruction budget assumes, Hz (the flight board's STM32F405).
pub const CORE_HZ: f64 = 168e6;

/// Per-tick instruction figures of a PIL run.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct InstructionStats {
    /// Ticks counted.
    pub ticks: usize,
    /// Mean instructions per tick.
    pub mean: f64,
    /// 99th percentile (nearest rank).
    pub p99: u32,
    /// Largest.
    pub max: u32,
    /// Instructions in one tick period at [`CORE_HZ`] if one instruction took one
    /// cycle (QEMU models neither flash wait states nor FPU latencies).
    pub budget: f64,
    /// `max / budget`.
    pub max_share: f64,
}

impl InstructionStats {
    /// The figures of `counts`, for ticks at `tick_hz`.
    pub fn of(counts: &[u32], tick_hz: f64) -> InstructionStats {
        let mut v = counts.to_vec();
        v.sort_unstable();
        let n = v.len();
        let budget = CORE_HZ / tick_hz;
        let max = v.last().copied().unwrap_or(0);
        InstructionStats {
            ticks: n,
            mean: if n > 0 {
                v.iter().map(|&x| f64::from(x)).sum::<f64>() / n as f64
            } else {
                f64::NAN
            },
            p99: if n > 0 {
                v[((0.99 * n as f64).ceil() as usize).clamp(1, n) - 1]
            } else {
                0
            },
            max,
            budget,
            max_share: f64::from(max) / budget,
        }
    }

    /// Print the figures.
    pub fn print(&self) {
        println!(
            "instructions per tick ({} ticks): mean {:.0}, 99th pct {}, max {} = {:.2} % of a {:.0}-cycle tick at 168 MHz (1 instruction = 1 cycle assumed)",
            self.ticks,
            self.mean,
            self.p99,
            self.max,
            100.0 * self.max_share,
            self.budget
        );
    }
}

/// Write `instructions.csv` (tick, instructions) and `pil.json` (the figures).
pub fn write_instructions(
    dir: &Path,
    counts: &[u32],
    stats: &InstructionStats,
) -> std::io::Result<()> {
    #[derive(serde::Serialize)]
    struct TickLine {
        tick: usize,
        instructions: u32,
    }
    let lines = counts
        .iter()
        .enumerate()
        .map(|(tick, &instructions)| TickLine { tick, instructions });
    crate::table::write_all(&dir.join("instructions.csv"), None, lines)?;
    let json = serde_json::to_string_pretty(stats).map_err(std::io::Error::other)?;
    std::fs::write(dir.join("pil.json"), json + "\n")
}

/// Host run against PIL run of the same scenario and seed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Comparison {
    /// Per-axis RMS error on the host, deg.
    pub host_rms_deg: [f64; 3],
    /// Per-axis RMS error under QEMU, deg.
    pub pil_rms_deg: [f64; 3],
    /// Max error on the host and under QEMU, deg.
    pub max_error_deg: [f64; 2],
    /// Telemetry packets lost under QEMU.
    pub pil_lost: u64,
    /// Largest tick's share of the instruction budget.
    pub max_share: f64,
}

/// How far the PIL RMS error may exceed the host's, relative (see host-sim/README.md,
/// "Processor in the loop").
pub const RMS_MARGIN: f64 = 1e-3;

impl Comparison {
    /// Compare two summaries and the PIL run's instruction figures.
    pub fn of(
        host: &crate::run::record::Summary,
        pil: &crate::run::record::Summary,
        stats: &InstructionStats,
    ) -> Comparison {
        Comparison {
            host_rms_deg: host.rms_deg,
            pil_rms_deg: pil.rms_deg,
            max_error_deg: [host.max_error_deg, pil.max_error_deg],
            pil_lost: pil.telemetry_lost,
            max_share: stats.max_share,
        }
    }

    /// Every axis's PIL RMS within [`RMS_MARGIN`] of the host's (a NaN fails).
    pub fn rms_within_margin(&self) -> bool {
        (0..3).all(|i| self.pil_rms_deg[i] <= self.host_rms_deg[i] * (1.0 + RMS_MARGIN))
    }

    /// RMS within the margin, no tick over the budget, no telemetry lost.
    pub fn pass(&self) -> bool {
        self.rms_within_margin() && self.max_share <= 1.0 && self.pil_lost == 0
    }

    /// Print the comparison and the verdict.
    pub fn print(&self) {
        println!(
            "{:<6} {:>14} {:>14} {:>12}",
            "axis", "host RMS [°]", "PIL RMS [°]", "PIL − host"
        );
        for i in 0..3 {
            println!(
                "{:<6} {:>14.6} {:>14.6} {:>12.2e}",
                ["x", "y", "z"][i],
                self.host_rms_deg[i],
                self.pil_rms_deg[i],
                self.pil_rms_deg[i] - self.host_rms_deg[i]
            );
        }
        println!(
            "max error: host {:.6}°, PIL {:.6}°",
            self.max_error_deg[0], self.max_error_deg[1]
        );
        let verdict = |ok: bool| if ok { "pass" } else { "FAIL" };
        println!(
            "[{}] PIL RMS within {} of the host's on every axis",
            verdict(self.rms_within_margin()),
            RMS_MARGIN
        );
        println!(
            "[{}] largest tick {:.2} % of the instruction budget",
            verdict(self.max_share <= 1.0),
            100.0 * self.max_share
        );
        println!(
            "[{}] {} telemetry packets lost",
            verdict(self.pil_lost == 0),
            self.pil_lost
        );
    }
}
