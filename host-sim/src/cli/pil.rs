//! `host-sim pil`: Processor in the loop: fly a scenario with the release flight firmware inside
//! QEMU (netduinoplus2, STM32F405) in lock-step; writes the same files as `run`
//! plus instructions.csv (instructions of every flight tick).

use super::*;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub scn: ScenarioArgs,
    /// Write into a non-empty output folder.
    #[arg(long)]
    pub force: bool,
    /// Master seed of every random source.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder.
    #[arg(long, default_value = "out-pil")]
    pub out: PathBuf,
    /// Override the duration, s.
    #[arg(long)]
    pub duration: Option<f64>,
    /// The `pil` firmware ELF (default: build it with cargo).
    #[arg(long)]
    pub firmware: Option<PathBuf>,
    /// The emulator.
    #[arg(long, default_value = "qemu-system-arm")]
    pub qemu: PathBuf,
    /// Score from this time on, s (default: the scenario's `metrics_from_s`).
    #[arg(long)]
    pub metrics_from: Option<f64>,
    /// Also fly the same scenario and seed on the host, print both, and exit with
    /// a failure if the PIL RMS error exceeds the host's by more than the margin,
    /// a tick exceeds the instruction budget, or telemetry was lost.
    #[arg(long)]
    pub check: bool,
    /// Also draw the plots `run --plots` draws.
    #[arg(long)]
    pub plots: bool,
    /// Fly a board instead of QEMU, on three serial ports, comma-separated:
    /// USART1 (telemetry and commands), USART2 (NSP bus), USART3 (simulator link),
    /// e.g. /dev/ttyUSB0,/dev/ttyUSB1,/dev/ttyUSB2. Start this, then reset the
    /// board (it says hello once, after it boots).
    #[arg(long, value_name = "TM,NSP,SIM")]
    pub serial: Option<String>,
}

pub fn exec(args: Args) -> Result<(), CliError> {
    let Args {
        scn,
        force,
        seed,
        out,
        duration,
        firmware,
        qemu,
        metrics_from,
        check,
        plots,
        serial,
    } = args;

    let serial = match serial.as_deref().map(serial_ports).transpose() {
        Ok(p) => p,
        Err(e) => return usage_error(&e),
    };
    let sc = match scn.load() {
        Ok(s) => s.with_duration(duration).with_metrics_from(metrics_from),
        Err(e) => return usage_error(&e),
    };
    if let Err(e) = check_out(&out, force) {
        return usage_error(&e);
    }
    let opts = host_sim::spacecraft::pil::PilOptions {
        firmware,
        qemu,
        progress: true,
        serial,
    };
    pil_command(&sc, seed, &out, &opts, check, plots)
}

fn pil_command(
    sc: &Scenario,
    seed: u64,
    out: &std::path::Path,
    opts: &host_sim::spacecraft::pil::PilOptions,
    check: bool,
    plots: bool,
) -> Result<(), CliError> {
    let run_opts = host_sim::run::RunOptions {
        seed,
        log: true,
        series_every: 0,
    };
    eprintln!(
        "host-sim: flying {} (seed {seed}) with the firmware under QEMU …",
        sc.name
    );
    let result = match host_sim::campaigns::pil::run(sc, run_opts, opts) {
        Ok(r) => r,
        Err(e) => {
            return failed(e);
        }
    };
    let logs = result.logs.unwrap_or_default();
    let stats =
        host_sim::campaigns::pil::InstructionStats::of(&result.instructions, 1.0 / sc.step_s);
    let written = host_sim::files::output::write_run(out, &result.summary, &logs).and_then(|()| {
        host_sim::campaigns::pil::write_instructions(out, &result.instructions, &stats)
    });
    if let Err(e) = written {
        return failed(format!("writing {}: {e}", out.display()));
    }
    if plots && let Err(e) = host_sim::files::plots::plot_run(out, &sc.name, &logs) {
        return failed(format!("plots: {e}"));
    }
    print_table(&result.summary);
    stats.print();
    println!(
        "wrote {}/{{truth,measurements,estimate,instructions}}.csv, summary.json and pil.json",
        out.display()
    );
    if check {
        eprintln!("host-sim: the same scenario and seed on the host …");
        let host = match host_sim::run::run(sc, run_opts) {
            Ok(r) => r.summary,
            Err(e) => {
                return failed(format!("host run: {e}"));
            }
        };
        let c = host_sim::campaigns::pil::Comparison::of(&host, &result.summary, &stats);
        c.print();
        if !c.pass() {
            return failed("the PIL run did not pass its check against the host run (above)");
        }
    }
    Ok(())
}

/// `--serial TM,NSP,SIM`: three device paths.
fn serial_ports(text: &str) -> Result<[PathBuf; 3], String> {
    let ports: Vec<PathBuf> = text.split(',').map(|p| PathBuf::from(p.trim())).collect();
    <[PathBuf; 3]>::try_from(ports).map_err(|p| {
        format!(
            "--serial takes three ports, USART1,USART2,USART3 (telemetry, NSP bus, simulator link); got {}",
            p.len()
        )
    })
}
