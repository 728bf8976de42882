//! `host-sim`: run the closed-loop simulator. `host-sim --help` lists the commands;
//! each lives in its own file under `cli/`.

mod cli;

use clap::Parser;

fn main() -> std::process::ExitCode {
    cli::main(cli::Cli::parse())
}
