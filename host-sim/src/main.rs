//! `host-sim`: run the closed-loop simulator. `host-sim --help` lists the commands.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use host_sim::run::{RunOptions, Summary, run};
use host_sim::scenario::{BUILT_IN, Scenario};

/// Closed-loop attitude-determination simulator: truth models, sensors on the wire,
/// the flight drivers and the flight MEKF.
#[derive(Parser, Debug)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Which scenario, and changes to it.
#[derive(clap::Args, Debug)]
struct ScenarioArgs {
    /// Built-in scenario: thesis-1 (star tracker), thesis-2 (+ sun sensors),
    /// thesis-3 (sun sensors + magnetometer), thesis-4 (all).
    #[arg(long, default_value = "thesis-4", conflicts_with = "config")]
    scenario: String,
    /// Scenario TOML file (any key of `template`; see README).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Change one key of the scenario, as TOML: `--set gyro.arw_deg_sqrt_s=0.03`,
    /// `--set star_tracker.enabled=false`, `--set 'attitude.rate_rad_s=[0, 0.01, 0]'`.
    /// Repeatable; applied in order, after the file.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

impl ScenarioArgs {
    fn load(&self) -> Result<Scenario, String> {
        let sc = load(&self.scenario, &self.config)?;
        sc.with_set(&self.set)
    }
}

/// Refuse to write into a non-empty folder unless `force`.
fn check_out(out: &std::path::Path, force: bool) -> Result<(), String> {
    let busy = std::fs::read_dir(out).is_ok_and(|mut d| d.next().is_some());
    if busy && !force {
        return Err(format!(
            "{} is not empty; pass --force to write into it, or choose another --out",
            out.display()
        ));
    }
    Ok(())
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Fly one scenario and write truth.csv, measurements.csv, estimate.csv and
    /// summary.json into the output folder.
    Run {
        #[command(flatten)]
        scn: ScenarioArgs,
        /// Write into a non-empty output folder.
        #[arg(long)]
        force: bool,
        /// Master seed of every random source.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Override the duration, s (default: one orbit, ≈ 5677 s).
        #[arg(long)]
        duration: Option<f64>,
        /// Score from this time on, s (default: the scenario's `metrics_from_s`).
        #[arg(long)]
        metrics_from: Option<f64>,
        /// Also draw attitude_error.png, bias_error.png, covariance.png, residuals.png.
        #[arg(long)]
        plots: bool,
        /// Also write raw.log: the board's wire traffic (ADIS16405 SPI transactions,
        /// NSP exchanges, GPS and telecommand bytes, ticks) for `replay --raw`.
        #[arg(long)]
        raw_log: bool,
    },
    /// Processor in the loop: fly a scenario with the release flight firmware inside
    /// QEMU (netduinoplus2, STM32F405) in lock-step; writes the same files as `run`
    /// plus instructions.csv (instructions of every flight tick).
    Pil {
        #[command(flatten)]
        scn: ScenarioArgs,
        /// Write into a non-empty output folder.
        #[arg(long)]
        force: bool,
        /// Master seed of every random source.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output folder.
        #[arg(long, default_value = "out-pil")]
        out: PathBuf,
        /// Override the duration, s.
        #[arg(long)]
        duration: Option<f64>,
        /// The `pil` firmware ELF (default: build it with cargo).
        #[arg(long)]
        firmware: Option<PathBuf>,
        /// The emulator.
        #[arg(long, default_value = "qemu-system-arm")]
        qemu: PathBuf,
        /// Score from this time on, s (default: the scenario's `metrics_from_s`).
        #[arg(long)]
        metrics_from: Option<f64>,
        /// Also fly the same scenario and seed on the host, print both, and exit with
        /// a failure if the PIL RMS error exceeds the host's by more than the margin,
        /// a tick exceeds the instruction budget, or telemetry was lost.
        #[arg(long)]
        check: bool,
        /// Also draw the plots `run --plots` draws.
        #[arg(long)]
        plots: bool,
        /// Fly a board instead of QEMU, on three serial ports, comma-separated:
        /// USART1 (telemetry and commands), USART2 (NSP bus), USART3 (simulator link),
        /// e.g. /dev/ttyUSB0,/dev/ttyUSB1,/dev/ttyUSB2. Start this, then reset the
        /// board (it says hello once, after it boots).
        #[arg(long, value_name = "TM,NSP,SIM")]
        serial: Option<String>,
    },
    /// The fault campaign: every injectable fault (and a 180° start) on thesis-4 over
    /// several seeds; prints the table and writes campaign.csv and campaign.md. Exits
    /// with a failure if any run panicked or produced a non-finite number.
    Campaign {
        /// Seeds per fault.
        #[arg(long, default_value_t = 3)]
        seeds: u64,
        /// Length of each run, s (default: one orbit).
        #[arg(long)]
        duration: Option<f64>,
        /// How long each fault lasts, s (the star outage is always 30 min).
        #[arg(long, default_value_t = 600.0)]
        fault_duration: f64,
        /// Output folder.
        #[arg(long, default_value = "out-campaign")]
        out: PathBuf,
        /// Write into a non-empty output folder.
        #[arg(long)]
        force: bool,
    },
    /// A long mission: fly a scenario for days through the whole stack and report
    /// each day (RMS and largest error, smallest eigenvalue of P, P positive definite
    /// by Cholesky at every step, quaternion norm, fault counters); writes soak.csv
    /// and soak.json.
    Soak {
        #[command(flatten)]
        scn: ScenarioArgs,
        /// Write into a non-empty output folder.
        #[arg(long)]
        force: bool,
        /// Master seed of every random source.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Days to fly.
        #[arg(long, default_value_t = 30.0)]
        days: f64,
        /// Output folder.
        #[arg(long, default_value = "out-soak")]
        out: PathBuf,
        /// Exit with a failure unless every step kept P positive definite and every
        /// number finite, ‖q̂‖ within 1e-5 of 1, no telemetry was lost and no day's
        /// largest error exceeded this many degrees.
        #[arg(long)]
        check_max_error_deg: Option<f64>,
    },
    /// Fly a scenario over many seeds on all cores and test the filter's consistency;
    /// writes montecarlo.csv (one row per run), montecarlo.json (aggregates and tests)
    /// and mc_errors.png, mc_nees.png.
    Montecarlo {
        #[command(flatten)]
        scn: ScenarioArgs,
        /// Write into a non-empty output folder.
        #[arg(long)]
        force: bool,
        /// Number of runs.
        #[arg(long, default_value_t = 100)]
        runs: usize,
        /// Master seed; each run's seed is derived from it and the run index.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output folder.
        #[arg(long, default_value = "out-mc")]
        out: PathBuf,
        /// Override the duration, s.
        #[arg(long)]
        duration: Option<f64>,
        /// Initial attitude error bound, deg (each run draws one; default: the scenario's).
        #[arg(long)]
        init_error_deg: Option<f64>,
        /// Skip the plots.
        #[arg(long)]
        no_plots: bool,
        /// Fly only shard I of N (0-based) of the runs and write OUT/shard-I-of-N.cbor,
        /// a partial result for `merge`; e.g. `--shard 3/16` in task 3 of a 16-task
        /// job array.
        #[arg(long, value_name = "I/N")]
        shard: Option<host_sim::campaigns::montecarlo::Shard>,
        /// Worker threads (default: every core).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Combine the partial results of `montecarlo --shard` into the montecarlo.csv,
    /// montecarlo.json and plots one machine flying every run would have written.
    Merge {
        /// Partial result files, or folders holding shard-*.cbor.
        #[arg(required = true)]
        paths: Vec<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "out-mc")]
        out: PathBuf,
        /// Skip the plots.
        #[arg(long)]
        no_plots: bool,
        /// Write into a non-empty output folder.
        #[arg(long)]
        force: bool,
    },
    /// Check a scenario without flying it: every range, rates against the step, the
    /// sun sensors' field of view, the inertia, the perigee, the field model's date
    /// window, the dates themselves. Prints what it would fly, or what is wrong (exit
    /// status 2).
    Validate {
        #[command(flatten)]
        scn: ScenarioArgs,
        /// Override the duration, s.
        #[arg(long)]
        duration: Option<f64>,
    },
    /// Characterise a gyro or magnetometer from a log (CSV `t, x, y, z`; `#` lines and
    /// a header line skipped): for a gyro the overlapping Allan deviation per axis
    /// (IEEE Std 952) with the angle random walk N, bias instability B and rate random
    /// walk K read off it; for a magnetometer mean, σ and a histogram. Writes
    /// characterization.json, config.toml (a fragment `run --config` takes) and, for
    /// a gyro, adev.csv and adev.png.
    Characterize {
        /// The log.
        #[arg(long)]
        input: PathBuf,
        /// What it holds.
        #[arg(long, value_parser = ["gyro", "mag"], default_value = "gyro")]
        kind: String,
        /// Unit of the three axes: rad/s or deg/s for a gyro; T, uT, nT, gauss or
        /// mgauss for a magnetometer [default: rad/s, T].
        #[arg(long)]
        units: Option<String>,
        /// Sample rate, Hz [default: from the time column's median step].
        #[arg(long)]
        rate_hz: Option<f64>,
        /// The input is an ADIS16405 burst capture (`t, 48 hex digits` per line,
        /// decoded by the flight driver) taken at this gyro range, °/s (75, 150, 300).
        #[arg(long)]
        adis_capture: Option<f64>,
        /// Output folder.
        #[arg(long, default_value = "out-characterize")]
        out: PathBuf,
        /// Write into a non-empty output folder.
        #[arg(long)]
        force: bool,
    },
    /// Export a run folder as a standard file: `--aem` writes a CCSDS Attitude
    /// Ephemeris Message (504.0-B, KVN) of estimate.csv, and of truth.csv as a second
    /// segment when it is there (EME2000 → body, quaternion scalar last).
    Export {
        /// Write a CCSDS AEM.
        #[arg(long, required = true)]
        aem: bool,
        /// The run folder (estimate.csv, truth.csv).
        #[arg(long = "run")]
        run_dir: PathBuf,
        /// The file to write [default: RUN/attitude.aem].
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Draw an existing run folder's figures from its truth.csv and estimate.csv,
    /// without flying it again: attitude_error.png, bias_error.png, covariance.png
    /// (residuals.png needs the filter's innovations, which the files do not carry:
    /// `run --plots` draws it).
    Plot {
        /// The run folder.
        dir: PathBuf,
    },
    /// Run the flight filter over recorded measurements (`measurements.csv`, as `run`
    /// writes it) as the flight application calls it, and write estimate.csv and
    /// replay.json into the output folder; with a truth file, score the estimate as
    /// `run` does. The scenario gives the flight configuration (filter figures,
    /// mountings, magnetometer noise).
    Replay {
        #[command(flatten)]
        scn: ScenarioArgs,
        /// The measurements file: `t,sensor,m1,m2,m3,m4,r1,r2,r3` (README, "Your own
        /// data").
        #[arg(long, required_unless_present = "raw", conflicts_with = "raw")]
        measurements: Option<PathBuf>,
        /// A raw byte log instead (`run --raw-log`, README "Your own data"): the flight
        /// application and drivers run on it.
        #[arg(long)]
        raw: Option<PathBuf>,
        /// A truth.csv to score against [default: truth.csv beside the measurements,
        /// if there].
        #[arg(long)]
        truth: Option<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "out-replay")]
        out: PathBuf,
        /// Write into a non-empty output folder.
        #[arg(long)]
        force: bool,
        /// Also draw attitude_error.png, bias_error.png, covariance.png (these need a
        /// truth file) and residuals.png, as `run --plots` does.
        #[arg(long)]
        plots: bool,
    },
    /// List the built-in scenarios.
    Scenarios,
    /// Print a built-in scenario as TOML: every parameter with its value, a starting
    /// point for `run --config FILE`.
    Template {
        /// Built-in scenario to print.
        #[arg(long, default_value = "thesis-4")]
        scenario: String,
    },
}

fn load(scenario: &str, config: &Option<PathBuf>) -> Result<Scenario, String> {
    match config {
        Some(path) => {
            let text =
                std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
            Scenario::from_toml(&text).map_err(|e| format!("{}: {e}", path.display()))
        }
        None => Scenario::built_in(scenario).ok_or_else(|| {
            format!(
                "unknown scenario {scenario:?}; built-in: {}",
                BUILT_IN.join(", ")
            )
        }),
    }
}

/// Report a bad argument (exit status 2).
fn usage_error(e: &str) -> ExitCode {
    eprintln!("host-sim: {e}");
    ExitCode::from(2)
}

fn print_table(s: &Summary) {
    println!(
        "scenario {} (seed {}), {:.0} s, metrics over t ≥ {:.0} s",
        s.scenario, s.seed, s.duration_s, s.metrics_from_s
    );
    match s.unscored_reason() {
        Some(why) => println!("nothing scored: {why}"),
        None => print_scores(s),
    }
    println!(
        "used/gated: star {}/{}, sun1 {}/{}, sun2 {}/{}, mag {}/{}",
        s.used.star,
        s.gated.star,
        s.used.sun1,
        s.gated.sun1,
        s.used.sun2,
        s.gated.sun2,
        s.used.mag,
        s.gated.mag
    );
    println!(
        "telemetry: {} packets decoded, {} refused, {} lost; filter running from {:.2} s, {} mode changes",
        s.telemetry_frames,
        s.telemetry_errors,
        s.telemetry_lost,
        s.initialised_at_s,
        s.mode_transitions
    );
    println!(
        "wall {:.2} s, speed factor {:.0}× real time",
        s.wall_s, s.speed_factor
    );
}

/// The per-axis error table and the consistency line.
fn print_scores(s: &Summary) {
    let axes = ["x", "y", "z"];
    println!(
        "{:<6} {:>12} {:>12} {:>12} {:>10} {:>12}",
        "axis", "RMS [deg]", "thesis [deg]", "filter 1σ", "in 3σ", "bias [°/s]"
    );
    for i in 0..3 {
        let thesis = s
            .thesis_rms_deg
            .map_or("—".to_string(), |t| format!("{:.4}", t[i]));
        println!(
            "{:<6} {:>12.4} {:>12} {:>12.4} {:>9.1}% {:>12.2e}",
            axes[i],
            s.rms_deg[i],
            thesis,
            s.sigma_rms_deg[i],
            100.0 * s.in_3sigma[i],
            s.bias_rms_deg_s[i]
        );
    }
    println!(
        "mean NEES {:.2} (6 expected), max error {:.4}°",
        s.nees_mean, s.max_error_deg
    );
}

/// Write a Monte Carlo's files and print its table.
fn finish_mc(
    out: &std::path::Path,
    mc: &host_sim::campaigns::montecarlo::MonteCarlo,
    no_plots: bool,
    thesis: Option<[f64; 3]>,
) -> ExitCode {
    if let Err(e) = host_sim::campaigns::montecarlo::write(out, mc) {
        eprintln!("host-sim: writing {}: {e}", out.display());
        return ExitCode::FAILURE;
    }
    if !no_plots && let Err(e) = host_sim::files::plots::plot_mc(out, mc) {
        eprintln!("host-sim: plots: {e}");
        return ExitCode::FAILURE;
    }
    print_aggregate(&mc.aggregate, thesis, mc.wall_s);
    println!(
        "wrote {}/montecarlo.csv, montecarlo.json{}",
        out.display(),
        if no_plots {
            ""
        } else {
            ", mc_errors.png, mc_nees.png"
        }
    );
    ExitCode::SUCCESS
}

fn print_aggregate(
    a: &host_sim::campaigns::montecarlo::Aggregate,
    thesis: Option<[f64; 3]>,
    wall_s: f64,
) {
    println!(
        "{} runs of {} (master seed {}), {:.1} runs/min",
        a.runs,
        a.scenario,
        a.master_seed,
        a.runs as f64 / wall_s.max(1e-9) * 60.0
    );
    for f in &a.failures {
        println!("run {} (seed {}) failed: {}", f.index, f.seed, f.error);
    }
    println!(
        "{:<6} {:>12} {:>12} {:>12} {:>12} {:>10}",
        "axis", "mean RMS", "95th pct", "thesis", "mean 1σ", "in 3σ"
    );
    for i in 0..3 {
        let th = thesis.map_or("—".to_string(), |t| format!("{:.4}", t[i]));
        println!(
            "{:<6} {:>12.4} {:>12.4} {:>12} {:>12.4} {:>9.2}%",
            ["x", "y", "z"][i],
            a.rms_mean_deg[i],
            a.rms_p95_deg[i],
            th,
            a.sigma_mean_deg[i],
            100.0 * a.in_3sigma[i]
        );
    }
    for t in &a.tests {
        println!(
            "[{}] {}: {:.4} (accept {:.4} – {:.4})",
            if t.pass { "pass" } else { "FAIL" },
            t.name,
            t.value,
            t.band[0],
            t.band[1]
        );
    }
}

fn pil_command(
    sc: &Scenario,
    seed: u64,
    out: &std::path::Path,
    opts: &host_sim::spacecraft::pil::PilOptions,
    check: bool,
    plots: bool,
) -> ExitCode {
    let run_opts = RunOptions {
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
            eprintln!("host-sim: {e}");
            return ExitCode::FAILURE;
        }
    };
    let logs = result.logs.unwrap_or_default();
    let stats =
        host_sim::campaigns::pil::InstructionStats::of(&result.instructions, 1.0 / sc.step_s);
    let written = host_sim::files::output::write_run(out, &result.summary, &logs).and_then(|()| {
        host_sim::campaigns::pil::write_instructions(out, &result.instructions, &stats)
    });
    if let Err(e) = written {
        eprintln!("host-sim: writing {}: {e}", out.display());
        return ExitCode::FAILURE;
    }
    if plots && let Err(e) = host_sim::files::plots::plot_run(out, &sc.name, &logs) {
        eprintln!("host-sim: plots: {e}");
        return ExitCode::FAILURE;
    }
    print_table(&result.summary);
    stats.print();
    println!(
        "wrote {}/{{truth,measurements,estimate,instructions}}.csv, summary.json and pil.json",
        out.display()
    );
    if check {
        eprintln!("host-sim: the same scenario and seed on the host …");
        let host = match run(sc, run_opts) {
            Ok(r) => r.summary,
            Err(e) => {
                eprintln!("host-sim: host run: {e}");
                return ExitCode::FAILURE;
            }
        };
        let c = host_sim::campaigns::pil::Comparison::of(&host, &result.summary, &stats);
        c.print();
        if !c.pass() {
            return ExitCode::FAILURE;
        }
    }
    ExitCode::SUCCESS
}

fn characterize(
    input: &std::path::Path,
    kind: &str,
    units: Option<&str>,
    rate_hz: Option<f64>,
    adis_capture: Option<f64>,
    out: &std::path::Path,
    force: bool,
) -> ExitCode {
    use host_sim::analysis::characterize as ch;
    let k = if kind == "mag" {
        ch::Kind::Mag
    } else {
        ch::Kind::Gyro
    };
    let unit = units.unwrap_or(if k == ch::Kind::Mag { "T" } else { "rad/s" });
    let scale = match ch::unit_scale(k, unit) {
        Ok(s) => s,
        Err(e) => return usage_error(&e),
    };
    if let Some(r) = rate_hz
        && !(r > 0.0 && r.is_finite())
    {
        return usage_error(&format!("--rate-hz must be a positive rate, got {r}"));
    }
    if let Err(e) = check_out(out, force) {
        return usage_error(&e);
    }
    let started = std::time::Instant::now();
    if adis_capture.is_some() && units.is_some() {
        return usage_error(
            "--units does not apply to an ADIS16405 capture (its words have their own)",
        );
    }
    let read = match adis_capture {
        Some(range) => ch::read_adis_capture(input, range, k).map(|(log, stale)| {
            if stale > 0 {
                println!("{stale} stale burst(s) (no ND) skipped");
            }
            log
        }),
        None => ch::read_log(input, scale),
    };
    let log = match read {
        Ok(l) => l,
        Err(e) => {
            eprintln!("host-sim: characterize: {e}");
            return ExitCode::FAILURE;
        }
    };
    let write = |name: &str, text: &str| -> Result<(), String> {
        std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
        let p = out.join(name);
        std::fs::write(&p, text).map_err(|e| format!("{}: {e}", p.display()))
    };
    let result = match k {
        ch::Kind::Gyro => {
            let tau0 = rate_hz.map_or_else(|| ch::median_step(&log.t), |r| 1.0 / r);
            let r = ch::gyro(&log, tau0);
            print!("{}", r.table());
            let json = serde_json::to_string_pretty(&r).unwrap_or_default();
            write("characterization.json", &json)
                .and_then(|_| write("adev.csv", &r.csv()))
                .and_then(|_| write("config.toml", &r.toml()))
                .and_then(|_| {
                    ch::plot(&out.join("adev.png"), &r).map_err(|e| format!("adev.png: {e}"))
                })
        }
        ch::Kind::Mag => {
            let st = ch::mag(&log);
            println!("{} samples\naxis  mean µT      σ nT", log.t.len());
            for (i, a) in st.iter().enumerate() {
                println!(
                    "{}     {:+10.4}  {:8.2}",
                    ["x", "y", "z"][i],
                    a.mean * 1e6,
                    a.std * 1e9
                );
            }
            let json = serde_json::to_string_pretty(&st).unwrap_or_default();
            write("characterization.json", &json)
                .and_then(|_| write("config.toml", &ch::mag_toml(&st)))
        }
    };
    if let Err(e) = result {
        eprintln!("host-sim: characterize: {e}");
        return ExitCode::FAILURE;
    }
    println!(
        "{:.2} s for {} samples; wrote {}",
        started.elapsed().as_secs_f64(),
        log.t.len(),
        out.display()
    );
    ExitCode::SUCCESS
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Characterize {
            input,
            kind,
            units,
            rate_hz,
            adis_capture,
            out,
            force,
        } => characterize(
            &input,
            &kind,
            units.as_deref(),
            rate_hz,
            adis_capture,
            &out,
            force,
        ),
        Command::Export {
            aem: _,
            run_dir,
            out,
        } => {
            let out = out.unwrap_or_else(|| run_dir.join("attitude.aem"));
            let now = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0.0, |d| d.as_secs_f64());
            let creation = host_sim::truth::astro::Epoch::parse("1970-01-01T00:00:00Z")
                .map(|e| e.plus(now).to_iso())
                .unwrap_or_default();
            match host_sim::files::aem::export(&run_dir, &out, &creation) {
                Ok(n) => {
                    println!(
                        "wrote {} ({n} segment{})",
                        out.display(),
                        if n > 1 { "s" } else { "" }
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("host-sim: export: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::Plot { dir } => {
            // The scenario's name from summary.json, else the folder's.
            let name = std::fs::read_to_string(dir.join("summary.json"))
                .ok()
                .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
                .and_then(|v| v["scenario"].as_str().map(str::to_string))
                .unwrap_or_else(|| {
                    dir.file_name()
                        .map_or("run".into(), |n| n.to_string_lossy().to_string())
                });
            let drawn = host_sim::files::folder::samples(&dir).and_then(|s| {
                host_sim::files::plots::plot_errors(&dir, &name, &s)
                    .map(|_| s.len())
                    .map_err(|e| e.to_string())
            });
            match drawn {
                Ok(n) => {
                    println!(
                        "drew {}/{{attitude_error,bias_error,covariance}}.png from {n} samples (1 Hz)",
                        dir.display()
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("host-sim: plot: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::Replay {
            scn,
            measurements,
            raw,
            truth,
            out,
            force,
            plots,
        } => {
            let sc = match scn.load() {
                Ok(s) => s,
                Err(e) => return usage_error(&e),
            };
            if let Err(e) = check_out(&out, force) {
                return usage_error(&e);
            }
            let input = match (measurements, raw) {
                (Some(m), _) => Input::Measurements(m),
                (None, Some(r)) => Input::Raw(r),
                (None, None) => return usage_error("give --measurements FILE or --raw FILE"),
            };
            match replay_cmd(&sc, &input, truth, &out, plots) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("host-sim: replay: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::Scenarios => {
            for name in BUILT_IN {
                let s = Scenario::built_in(name).expect("built-in");
                println!(
                    "{name}: star tracker {}, sun sensors {}, magnetometer {}",
                    s.star_tracker.enabled, s.sun_sensors.enabled, s.magnetometer.enabled
                );
            }
            ExitCode::SUCCESS
        }
        Command::Validate { scn, duration } => {
            let sc = match scn.load() {
                Ok(s) => s.with_duration(duration),
                Err(e) => return usage_error(&e),
            };
            match sc.validate() {
                Ok(()) => {
                    println!(
                        "{}: valid — {:.0} s at {} Hz from {}; star tracker {}, sun sensors {}, magnetometer {}; {} fault(s); field truth {} / on board {}",
                        sc.name,
                        host_sim::world::World::new(&sc)
                            .map_or(f64::NAN, |w| sc.duration_s.unwrap_or(w.period_s)),
                        1.0 / sc.step_s,
                        sc.epoch_utc,
                        sc.star_tracker.enabled,
                        sc.sun_sensors.enabled,
                        sc.magnetometer.enabled,
                        sc.faults.len(),
                        sc.field.truth.name(),
                        sc.field.flight.name()
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => usage_error(&format!("{}: {e}", sc.name)),
            }
        }
        Command::Template { scenario } => match load(&scenario, &None).map(|s| s.template()) {
            Ok(Ok(t)) => {
                print!("{t}");
                ExitCode::SUCCESS
            }
            Ok(Err(e)) => {
                eprintln!("host-sim: {e}");
                ExitCode::FAILURE
            }
            Err(e) => {
                eprintln!("host-sim: {e}");
                ExitCode::from(2)
            }
        },
        Command::Montecarlo {
            scn,
            force,
            runs,
            seed,
            out,
            duration,
            init_error_deg,
            no_plots,
            shard,
            threads,
        } => {
            let mut sc = match scn.load() {
                Ok(s) => s.with_duration(duration),
                Err(e) => {
                    eprintln!("host-sim: {e}");
                    return ExitCode::from(2);
                }
            };
            if let Some(e) = init_error_deg {
                sc.filter.initial_error_deg = e;
            }
            if let Err(e) = sc.validate() {
                return usage_error(&e);
            }
            if let Some(shard) = shard {
                // Shards of a set share the folder: only this shard's own file counts.
                let file = out.join(shard.file_name());
                if file.exists() && !force {
                    return usage_error(&format!(
                        "{} exists; pass --force to fly the shard again",
                        file.display()
                    ));
                }
                let part = match host_sim::campaigns::montecarlo::run_shard(
                    &sc,
                    runs as u64,
                    seed,
                    shard,
                    threads,
                    true,
                ) {
                    Ok(p) => p,
                    Err(e) => {
                        eprintln!("host-sim: {e}");
                        return ExitCode::FAILURE;
                    }
                };
                let failed = part.outcomes.iter().filter(|o| o.result.is_err()).count();
                return match part.write(&out) {
                    Ok(path) => {
                        println!(
                            "shard {}/{}: runs {:?} of {runs}, {failed} failed, {:.1} s; wrote {}",
                            shard.index,
                            shard.count,
                            shard.indices(runs as u64),
                            part.wall_s,
                            path.display()
                        );
                        ExitCode::SUCCESS
                    }
                    Err(e) => {
                        eprintln!("host-sim: writing {}: {e}", out.display());
                        ExitCode::FAILURE
                    }
                };
            }
            if let Err(e) = check_out(&out, force) {
                return usage_error(&e);
            }
            let every = host_sim::campaigns::montecarlo::sample_every(&sc);
            let mc = match host_sim::campaigns::montecarlo::monte_carlo_on(
                &sc, runs, seed, every, threads, true,
            ) {
                Ok(m) => m,
                Err(e) => {
                    eprintln!("host-sim: {e}");
                    return ExitCode::FAILURE;
                }
            };
            finish_mc(&out, &mc, no_plots, sc.thesis_reference())
        }
        Command::Merge {
            paths,
            out,
            no_plots,
            force,
        } => {
            if let Err(e) = check_out(&out, force) {
                return usage_error(&e);
            }
            let parts = host_sim::campaigns::montecarlo::partial_files(&paths).and_then(|files| {
                files
                    .iter()
                    .map(|f| host_sim::campaigns::montecarlo::Partial::read(f))
                    .collect::<Result<Vec<_>, _>>()
            });
            let mc = match parts.and_then(host_sim::campaigns::montecarlo::merge) {
                Ok(m) => m,
                Err(e) => {
                    eprintln!("host-sim: merge: {e}");
                    return ExitCode::FAILURE;
                }
            };
            let thesis = mc.scenario.thesis_reference();
            finish_mc(&out, &mc, no_plots, thesis)
        }
        Command::Campaign {
            seeds,
            duration,
            fault_duration,
            out,
            force,
        } => {
            if let Err(e) = check_out(&out, force) {
                return usage_error(&e);
            }
            let sc = match load("thesis-4", &None) {
                Ok(s) => s.with_duration(duration),
                Err(e) => return usage_error(&e),
            };
            let cases = host_sim::campaigns::fault_campaign::cases(fault_duration);
            eprintln!(
                "host-sim: fault campaign, {} cases × {seeds} seeds …",
                cases.len()
            );
            let rows = match host_sim::campaigns::fault_campaign::campaign(&sc, &cases, seeds, true)
            {
                Ok(r) => r,
                Err(e) => {
                    eprintln!("host-sim: {e}");
                    return ExitCode::FAILURE;
                }
            };
            print!("{}", host_sim::campaigns::fault_campaign::markdown(&rows));
            if let Err(e) = host_sim::campaigns::fault_campaign::write(&out, &rows) {
                eprintln!("host-sim: writing {}: {e}", out.display());
                return ExitCode::FAILURE;
            }
            println!("wrote {}/campaign.csv and campaign.md", out.display());
            if rows.iter().any(|r| r.panics > 0 || r.nan > 0) {
                eprintln!("host-sim: a run panicked or produced a non-finite number");
                return ExitCode::FAILURE;
            }
            ExitCode::SUCCESS
        }
        Command::Soak {
            scn,
            force,
            seed,
            days,
            out,
            check_max_error_deg,
        } => {
            let sc = match scn.load() {
                Ok(s) => s,
                Err(e) => return usage_error(&e),
            };
            if let Err(e) = check_out(&out, force) {
                return usage_error(&e);
            }
            if !(days > 0.0 && days.is_finite()) {
                return usage_error("--days must be a positive number of days");
            }
            eprintln!(
                "host-sim: soak, {} for {days} days (seed {seed}) at {:.0} Hz …",
                sc.name,
                1.0 / sc.step_s
            );
            let r = match host_sim::campaigns::soak::soak(&sc, seed, days, true) {
                Ok(r) => r,
                Err(e) => {
                    eprintln!("host-sim: {e}");
                    return ExitCode::FAILURE;
                }
            };
            if let Err(e) = r.write(&out) {
                eprintln!("host-sim: writing {}: {e}", out.display());
                return ExitCode::FAILURE;
            }
            print_table(&r.summary);
            let worst = r.days.iter().map(|d| d.max_error_deg).fold(0.0, f64::max);
            let min_eig = r
                .days
                .iter()
                .map(|d| d.min_eig_p)
                .fold(f64::INFINITY, f64::min);
            let qdev = r.days.iter().map(|d| d.max_q_norm_dev).fold(0.0, f64::max);
            let not_pd: u64 = r.days.iter().map(|d| d.not_positive_definite).sum();
            println!(
                "{} days: worst daily max error {worst:.4}°, smallest eigenvalue of P {min_eig:.3e}, P not positive definite at {not_pd} steps, max |‖q‖ − 1| {qdev:.2e}",
                r.days.len()
            );
            println!("wrote {}/soak.csv and soak.json", out.display());
            if let Some(m) = check_max_error_deg
                && !r.sound(m)
            {
                eprintln!("host-sim: soak check failed (see soak.csv)");
                return ExitCode::FAILURE;
            }
            ExitCode::SUCCESS
        }
        Command::Pil {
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
        } => {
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
        Command::Run {
            scn,
            force,
            seed,
            out,
            duration,
            metrics_from,
            plots,
            raw_log,
        } => {
            let sc = match scn.load() {
                Ok(s) => s.with_duration(duration).with_metrics_from(metrics_from),
                Err(e) => return usage_error(&e),
            };
            if let Err(e) = check_out(&out, force) {
                return usage_error(&e);
            }
            eprintln!("host-sim: flying {} (seed {seed}) …", sc.name);
            let opts = RunOptions {
                seed,
                log: true,
                series_every: 0,
            };
            let flown = if raw_log {
                host_sim::run::run_recorded(&sc, opts).map(|(r, l)| (r, Some(l)))
            } else {
                run(&sc, opts).map(|r| (r, None))
            };
            let (result, raw) = match flown {
                Ok(r) => r,
                Err(e) => {
                    eprintln!("host-sim: {e}");
                    return ExitCode::FAILURE;
                }
            };
            let logs = result.logs.unwrap_or_default();
            if let Err(e) = host_sim::files::output::write_run(&out, &result.summary, &logs) {
                eprintln!("host-sim: writing {}: {e}", out.display());
                return ExitCode::FAILURE;
            }
            if let Some(raw) = raw
                && let Err(e) = host_sim::wire::raw_log::write(&out.join("raw.log"), &raw)
            {
                eprintln!("host-sim: writing {}/raw.log: {e}", out.display());
                return ExitCode::FAILURE;
            }
            if plots && let Err(e) = host_sim::files::plots::plot_run(&out, &sc.name, &logs) {
                eprintln!("host-sim: plots: {e}");
                return ExitCode::FAILURE;
            }
            print_table(&result.summary);
            println!(
                "wrote {}/{{truth,measurements,estimate}}.csv and summary.json{}",
                out.display(),
                if plots {
                    ", attitude_error.png, bias_error.png, covariance.png, residuals.png"
                } else {
                    ""
                }
            );
            ExitCode::SUCCESS
        }
    }
}

/// What `replay` reads.
enum Input {
    Measurements(PathBuf),
    Raw(PathBuf),
}

/// `replay`: read, replay, write, score, draw.
fn replay_cmd(
    sc: &Scenario,
    input: &Input,
    truth: Option<PathBuf>,
    out: &std::path::Path,
    plots: bool,
) -> Result<(), String> {
    use host_sim::replay;
    let (measurements, est, residuals, counts) = match input {
        Input::Measurements(m) => {
            let rec = replay::read_measurements(m, sc)?;
            let (est, residuals, counts) = replay::replay(sc, &rec)?;
            (m, est, residuals, Some(counts))
        }
        Input::Raw(r) => {
            let log = host_sim::wire::raw_log::read(r)?;
            let (est, residuals, ticks) = host_sim::replay::raw::replay(sc, &log)?;
            println!(
                "replayed {}: {} records, {ticks} ticks through the flight application and drivers",
                r.display(),
                log.records.len()
            );
            (r, est, residuals, None)
        }
    };
    let measurements = measurements.as_path();
    if sc.filter.initial_error_deg > 0.0 {
        eprintln!(
            "host-sim: replay: note: the scenario starts its filter {}° off on purpose; the file does not record the drawn start, so a replay of its run starts where the tracker says",
            sc.filter.initial_error_deg
        );
    }
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    host_sim::files::output::write_estimate(out, &sc.epoch_utc, &est)
        .map_err(|e| format!("{}: {e}", out.display()))?;
    let truth = truth.or_else(|| {
        let p = measurements.with_file_name("truth.csv");
        p.exists().then_some(p)
    });
    // Scored on every estimate row, as `run` scores every step; drawn at 1 Hz.
    let est_path = out.join("estimate.csv");
    let samples = match &truth {
        Some(t) => Some(host_sim::files::folder::samples_from(t, &est_path, false)?),
        None => None,
    };
    let score = samples
        .as_ref()
        .and_then(|s| replay::score(s, sc.metrics_from_s));
    if let Some(counts) = &counts {
        println!(
            "replayed {}: {} rows, {} ticks, {} propagations, {} start(s), {} estimates",
            measurements.display(),
            counts.rows,
            counts.ticks,
            counts.propagated,
            counts.inits,
            est.len()
        );
        println!("sensor   fused   gated");
        for (k, name) in ["star", "sun1", "sun2", "mag"].iter().enumerate() {
            println!("{name:<6} {:>7} {:>7}", counts.fused[k], counts.gated[k]);
        }
        println!("rows not used: {}", counts.skipped_total());
        for (why, n) in &counts.skipped {
            println!("  {n:>7}  {why}");
        }
    }
    if let Some(s) = &score {
        println!(
            "against {}: RMS error {:.4} / {:.4} / {:.4} deg, filter 1σ {:.4} / {:.4} / {:.4} deg, inside 3σ {:.1} / {:.1} / {:.1} %, diagonal NEES {:.2} (3 expected), {} samples from {} s",
            truth
                .as_ref()
                .map_or(String::new(), |t| t.display().to_string()),
            s.rms_deg[0],
            s.rms_deg[1],
            s.rms_deg[2],
            s.sigma_rms_deg[0],
            s.sigma_rms_deg[1],
            s.sigma_rms_deg[2],
            100.0 * s.in_3sigma[0],
            100.0 * s.in_3sigma[1],
            100.0 * s.in_3sigma[2],
            s.nees_diag_mean,
            s.samples,
            sc.metrics_from_s
        );
    }
    let summary = replay::ReplaySummary {
        scenario: sc.name.clone(),
        measurements: measurements.display().to_string(),
        counts,
        estimates: est.len(),
        score,
        truth: truth.as_ref().map(|t| t.display().to_string()),
    };
    let json = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?;
    std::fs::write(out.join("replay.json"), json + "\n")
        .map_err(|e| format!("{}: {e}", out.display()))?;
    if plots {
        let t = truth
            .as_ref()
            .ok_or("--plots needs a truth file (--truth)")?;
        let s = host_sim::files::folder::samples_from(t, &est_path, true)?;
        host_sim::files::plots::plot_errors(out, &sc.name, &s).map_err(|e| e.to_string())?;
        host_sim::files::plots::plot_residuals(out, &sc.name, &residuals)
            .map_err(|e| e.to_string())?;
    }
    println!("wrote {}/estimate.csv, replay.json", out.display());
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
