//! `host-sim template`: Print a built-in scenario as TOML: every parameter with its value, a starting
//! point for `run --config FILE`.

use super::*;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Built-in scenario to print.
    #[arg(long, default_value = "thesis-4")]
    pub scenario: String,
}

pub fn exec(args: Args) -> Result<(), CliError> {
    let Args { scenario } = args;
    match load(&scenario, &None).map(|s| s.template()) {
        Ok(Ok(t)) => {
            print!("{t}");
            Ok(())
        }
        Ok(Err(e)) => failed(e),
        Err(e) => usage_error(e),
    }
}
