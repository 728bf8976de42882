//! `host-sim export`: Export a run folder as a standard file: `--aem` writes a CCSDS Attitude
//! Ephemeris Message (504.0-B, KVN) of estimate.csv, and of truth.csv as a second
//! segment when it is there (EME2000 → body, quaternion scalar last).

use super::*;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Write a CCSDS AEM.
    #[arg(long, required = true)]
    pub aem: bool,
    /// The run folder (estimate.csv, truth.csv).
    #[arg(long = "run")]
    pub run_dir: PathBuf,
    /// The file to write [default: RUN/attitude.aem].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn exec(args: Args) -> Result<(), CliError> {
    let Args {
        aem: _,
        run_dir,
        out,
    } = args;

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
            Ok(())
        }
        Err(e) => failed(format!("export: {e}")),
    }
}
