//! `host-sim merge`: Combine the partial results of `montecarlo --shard` into the montecarlo.csv,
//! montecarlo.json and plots one machine flying every run would have written.

use super::*;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Partial result files, or folders holding shard-*.cbor.
    #[arg(required = true)]
    pub paths: Vec<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "out-mc")]
    pub out: PathBuf,
    /// Skip the plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Write into a non-empty output folder.
    #[arg(long)]
    pub force: bool,
}

pub fn exec(args: Args) -> Result<(), CliError> {
    let Args {
        paths,
        out,
        no_plots,
        force,
    } = args;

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
            return failed(format!("merge: {e}"));
        }
    };
    let thesis = mc.scenario.thesis_reference();
    finish_mc(&out, &mc, no_plots, thesis)
}
