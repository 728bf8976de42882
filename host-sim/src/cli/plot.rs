//! `host-sim plot`: Draw an existing run folder's figures from its truth.csv and estimate.csv,
//! without flying it again: attitude_error.png, bias_error.png, covariance.png
//! (residuals.png needs the filter's innovations, which the files do not carry:
//! `run --plots` draws it).

use super::*;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The run folder.
    pub dir: PathBuf,
}

pub fn exec(args: Args) -> Result<(), CliError> {
    let Args { dir } = args;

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
            Ok(())
        }
        Err(e) => failed(format!("plot: {e}")),
    }
}
