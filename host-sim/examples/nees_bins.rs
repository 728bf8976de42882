//! Where a scenario's run-averaged attitude NEES leaves its 95 % band: 100 runs
//! (master seed 1), the fraction of 1 Hz times inside, then per 250 s bin the mean
//! and how many times fall below and above the band.
//!
//! `cargo run --release -p host-sim --example nees_bins -- thesis-3 [key=value …]`
//! (the keys as `--set` takes them, e.g. `sun_sensors.spatial_rms_deg=0`).

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(name) = args.first() else {
        eprintln!("usage: nees_bins SCENARIO [key=value …]");
        return ExitCode::FAILURE;
    };
    let sc = match host_sim::scenario::Scenario::built_in(name)
        .ok_or_else(|| format!("no built-in scenario {name}"))
        .and_then(|s| s.with_set(&args[1..]))
    {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    let mc = match host_sim::campaigns::montecarlo::monte_carlo(&sc, 100, 1, 20, false) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    let (lo, hi) = mc.nees_band;
    println!(
        "band {lo:.2}..{hi:.2}: fraction inside {:.3}, mean {:.3}",
        mc.aggregate.nees_time_fraction_inside, mc.aggregate.nees_att_mean
    );
    println!("from_s  mean  below above");
    for chunk in mc.nees_series.chunks(250) {
        let m = chunk.iter().map(|x| x.1).sum::<f64>() / chunk.len() as f64;
        let below = chunk.iter().filter(|x| x.1 < lo).count();
        let above = chunk.iter().filter(|x| x.1 > hi).count();
        println!("{:6.0} {:5.2} {:5} {:5}", chunk[0].0, m, below, above);
    }
    ExitCode::SUCCESS
}
