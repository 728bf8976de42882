//! `host-sim soak`: A long mission: fly a scenario for days through the whole stack and report
//! each day (RMS and largest error, smallest eigenvalue of P, P positive definite
//! by Cholesky at every step, quaternion norm, fault counters); writes soak.csv
//! and soak.json.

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
    /// Days to fly.
    #[arg(long, default_value_t = 30.0)]
    pub days: f64,
    /// Output folder.
    #[arg(long, default_value = "out-soak")]
    pub out: PathBuf,
    /// Exit with a failure unless every step kept P positive definite and every
    /// number finite, ‖q̂‖ within 1e-5 of 1, no telemetry was lost and no day's
    /// largest error exceeded this many degrees.
    #[arg(long)]
    pub check_max_error_deg: Option<f64>,
}

pub fn exec(args: Args) -> Result<(), CliError> {
    let Args {
        scn,
        force,
        seed,
        days,
        out,
        check_max_error_deg,
    } = args;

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
            return failed(e);
        }
    };
    if let Err(e) = r.write(&out) {
        return failed(format!("writing {}: {e}", out.display()));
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
        return failed("soak check failed (see soak.csv)");
    }
    Ok(())
}
