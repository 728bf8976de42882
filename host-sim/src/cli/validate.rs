//! `host-sim validate`: Check a scenario without flying it: every range, rates against the step, the
//! sun sensors' field of view, the inertia, the perigee, the field model's date
//! window, the dates themselves. Prints what it would fly, or what is wrong (exit
//! status 2).

use super::*;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub scn: ScenarioArgs,
    /// Override the duration, s.
    #[arg(long)]
    pub duration: Option<f64>,
}

pub fn exec(args: Args) -> Result<(), CliError> {
    let Args { scn, duration } = args;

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
            Ok(())
        }
        Err(e) => usage_error(format!("{}: {e}", sc.name)),
    }
}
