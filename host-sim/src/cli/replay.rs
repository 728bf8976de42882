//! `host-sim replay`: Run the flight filter over recorded measurements (`measurements.csv`, as `run`
//! writes it) as the flight application calls it, and write estimate.csv and
//! replay.json into the output folder; with a truth file, score the estimate as
//! `run` does. The scenario gives the flight configuration (filter figures,
//! mountings, magnetometer noise).

use super::*;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub scn: ScenarioArgs,
    /// The measurements file: `t,sensor,m1,m2,m3,m4,r1,r2,r3` (host-sim/README.md, "Your own
    /// data").
    #[arg(long, required_unless_present = "raw", conflicts_with = "raw")]
    pub measurements: Option<PathBuf>,
    /// A raw byte log instead (`run --raw-log`, host-sim/README.md, "Your own data"): the flight
    /// application and drivers run on it.
    #[arg(long)]
    pub raw: Option<PathBuf>,
    /// A truth.csv to score against [default: truth.csv beside the measurements,
    /// if there].
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "out-replay")]
    pub out: PathBuf,
    /// Write into a non-empty output folder.
    #[arg(long)]
    pub force: bool,
    /// Also draw attitude_error.png, bias_error.png, covariance.png (these need a
    /// truth file) and residuals.png, as `run --plots` does.
    #[arg(long)]
    pub plots: bool,
}

pub fn exec(args: Args) -> Result<(), CliError> {
    let Args {
        scn,
        measurements,
        raw,
        truth,
        out,
        force,
        plots,
    } = args;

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
        Ok(()) => Ok(()),
        Err(e) => failed(format!("replay: {e}")),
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
