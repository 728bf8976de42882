//! The tables the commands print: a run's errors against the truth and the thesis,
//! a Monte Carlo's aggregate.

use host_sim::run::Summary;

use super::*;

pub(super) fn print_table(s: &Summary) {
    println!(
        "scenario {} (seed {}), {:.0} s, metrics over t ≥ {:.0} s",
        s.scenario, s.seed, s.duration_s, s.metrics_from_s
    );
    match s.unscored_reason() {
        Some(why) => println!("nothing scored: {why}"),
        None => print_scores(s),
    }
    println!(
        "used/gated: star {}/{}, sun1 {}/{}, sun2 {}/{}, mag {}/{}",
        s.used.star,
        s.gated.star,
        s.used.sun1,
        s.gated.sun1,
        s.used.sun2,
        s.gated.sun2,
        s.used.mag,
        s.gated.mag
    );
    println!(
        "telemetry: {} packets decoded, {} refused, {} lost; filter running from {:.2} s, {} mode changes ({} while scored)",
        s.telemetry_frames,
        s.telemetry_errors,
        s.telemetry_lost,
        s.initialised_at_s,
        s.mode_transitions,
        s.mode_transitions_scored
    );
    print_verdicts(s);
    println!(
        "wall {:.2} s, speed factor {:.0}× real time",
        s.wall_s, s.speed_factor
    );
}

/// One line for the telecommands' verdicts, and one per refused command.
fn print_verdicts(s: &Summary) {
    let v = &s.telecommand_verdicts;
    if v.is_empty() {
        return;
    }
    let refused: Vec<_> = v.iter().filter(|x| x.code != 0).collect();
    println!(
        "telecommands: {} {}, {} accepted, {} refused",
        v.len(),
        if v.len() == 1 { "verdict" } else { "verdicts" },
        v.len() - refused.len(),
        refused.len()
    );
    for r in refused {
        println!(
            "  APID {:#05x} sequence {} refused, code {} (flight/README.md, verdict codes)",
            r.apid, r.seq, r.code
        );
    }
}

/// The per-axis error table and the consistency line.
fn print_scores(s: &Summary) {
    let axes = ["x", "y", "z"];
    println!(
        "{:<6} {:>12} {:>12} {:>12} {:>10} {:>12}",
        "axis", "RMS [deg]", "thesis [deg]", "filter 1σ", "in 3σ", "bias [°/s]"
    );
    for i in 0..3 {
        let thesis = s
            .thesis_rms_deg
            .map_or("—".to_string(), |t| format!("{:.4}", t[i]));
        println!(
            "{:<6} {:>12.4} {:>12} {:>12.4} {:>9.1}% {:>12.2e}",
            axes[i],
            s.rms_deg[i],
            thesis,
            s.sigma_rms_deg[i],
            100.0 * s.in_3sigma[i],
            s.bias_rms_deg_s[i]
        );
    }
    println!(
        "mean NEES {:.2} (6 expected), max error {:.4}°",
        s.nees_mean, s.max_error_deg
    );
}

/// Write a Monte Carlo's files and print its table.
pub(super) fn finish_mc(
    out: &std::path::Path,
    mc: &host_sim::campaigns::montecarlo::MonteCarlo,
    no_plots: bool,
    thesis: Option<[f64; 3]>,
) -> Result<(), CliError> {
    if let Err(e) = host_sim::campaigns::montecarlo::write(out, mc) {
        return failed(format!("writing {}: {e}", out.display()));
    }
    if !no_plots && let Err(e) = host_sim::files::plots::plot_mc(out, mc) {
        return failed(format!("plots: {e}"));
    }
    print_aggregate(&mc.aggregate, thesis, mc.wall_s);
    println!(
        "wrote {}/montecarlo.csv, montecarlo.json{}",
        out.display(),
        if no_plots {
            ""
        } else {
            ", mc_errors.png, mc_nees.png"
        }
    );
    Ok(())
}

fn print_aggregate(
    a: &host_sim::campaigns::montecarlo::Aggregate,
    thesis: Option<[f64; 3]>,
    wall_s: f64,
) {
    println!(
        "{} runs of {} (master seed {}), {:.1} runs/min",
        a.runs,
        a.scenario,
        a.master_seed,
        a.runs as f64 / wall_s.max(1e-9) * 60.0
    );
    for f in &a.failures {
        println!("run {} (seed {}) failed: {}", f.index, f.seed, f.error);
    }
    println!(
        "{:<6} {:>12} {:>12} {:>12} {:>12} {:>10}",
        "axis", "mean RMS", "95th pct", "thesis", "mean 1σ", "in 3σ"
    );
    for i in 0..3 {
        let th = thesis.map_or("—".to_string(), |t| format!("{:.4}", t[i]));
        println!(
            "{:<6} {:>12.4} {:>12.4} {:>12} {:>12.4} {:>9.2}%",
            ["x", "y", "z"][i],
            a.rms_mean_deg[i],
            a.rms_p95_deg[i],
            th,
            a.sigma_mean_deg[i],
            100.0 * a.in_3sigma[i]
        );
    }
    for t in &a.tests {
        println!(
            "[{}] {}: {:.4} (accept {:.4} – {:.4})",
            if t.pass { "pass" } else { "FAIL" },
            t.name,
            t.value,
            t.band[0],
            t.band[1]
        );
    }
}
