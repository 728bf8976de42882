//! `host-sim montecarlo`: Fly a scenario over many seeds on all cores and test the filter's consistency;
//! writes montecarlo.csv (one row per run), montecarlo.json (aggregates and tests)
//! and mc_errors.png, mc_nees.png.

use super::*;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub scn: ScenarioArgs,
    /// Write into a non-empty output folder.
    #[arg(long)]
    pub force: bool,
    /// Number of runs.
    #[arg(long, default_value_t = 100)]
    pub runs: usize,
    /// Master seed; each run's seed is derived from it and the run index.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder.
    #[arg(long, default_value = "out-mc")]
    pub out: PathBuf,
    /// Override the duration, s.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Initial attitude error bound, deg (each run draws one; default: the scenario's).
    #[arg(long)]
    pub init_error_deg: Option<f64>,
    /// Skip the plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Fly only shard I of N (0-based) of the runs and write OUT/shard-I-of-N.cbor,
    /// a partial result for `merge`; e.g. `--shard 3/16` in task 3 of a 16-task
    /// job array.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<host_sim::campaigns::montecarlo::Shard>,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
}

pub fn exec(args: Args) -> Result<(), CliError> {
    let Args {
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
    } = args;

    let mut sc = match scn.load() {
        Ok(s) => s.with_duration(duration),
        Err(e) => {
            return usage_error(e);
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
            return usage_error(format!(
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
                return failed(e);
            }
        };
        let n_failed = part.outcomes.iter().filter(|o| o.result.is_err()).count();
        return match part.write(&out) {
            Ok(path) => {
                println!(
                    "shard {}/{}: runs {:?} of {runs}, {n_failed} failed, {:.1} s; wrote {}",
                    shard.index,
                    shard.count,
                    shard.indices(runs as u64),
                    part.wall_s,
                    path.display()
                );
                Ok(())
            }
            Err(e) => failed(format!("writing {}: {e}", out.display())),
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
            return failed(e);
        }
    };
    finish_mc(&out, &mc, no_plots, sc.thesis_reference())
}
