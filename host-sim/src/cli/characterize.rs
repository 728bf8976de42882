//! `host-sim characterize`: Characterise a gyro or magnetometer from a log (CSV `t, x, y, z`; `#` lines and
//! a header line skipped): for a gyro the overlapping Allan deviation per axis
//! (IEEE Std 952) with the angle random walk N, bias instability B and rate random
//! walk K read off it; for a magnetometer mean, σ and a histogram. Writes
//! characterization.json, config.toml (a fragment `run --config` takes) and, for
//! a gyro, adev.csv and adev.png.

use super::*;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The log.
    #[arg(long)]
    pub input: PathBuf,
    /// What it holds.
    #[arg(long, value_parser = ["gyro", "mag"], default_value = "gyro")]
    pub kind: String,
    /// Unit of the three axes: rad/s or deg/s for a gyro; T, uT, nT, gauss or
    /// mgauss for a magnetometer [default: rad/s, T].
    #[arg(long)]
    pub units: Option<String>,
    /// Sample rate, Hz [default: from the time column's median step].
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// The input is an ADIS16405 burst capture (`t, 48 hex digits` per line,
    /// decoded by the flight driver) taken at this gyro range, °/s (75, 150, 300).
    #[arg(long)]
    pub adis_capture: Option<f64>,
    /// Output folder.
    #[arg(long, default_value = "out-characterize")]
    pub out: PathBuf,
    /// Write into a non-empty output folder.
    #[arg(long)]
    pub force: bool,
}

pub fn exec(args: Args) -> Result<(), CliError> {
    let Args {
        input,
        kind,
        units,
        rate_hz,
        adis_capture,
        out,
        force,
    } = args;
    characterize(
        &input,
        &kind,
        units.as_deref(),
        rate_hz,
        adis_capture,
        &out,
        force,
    )
}

fn characterize(
    input: &std::path::Path,
    kind: &str,
    units: Option<&str>,
    rate_hz: Option<f64>,
    adis_capture: Option<f64>,
    out: &std::path::Path,
    force: bool,
) -> Result<(), CliError> {
    use host_sim::analysis::characterize as ch;
    let k = if kind == "mag" {
        ch::Kind::Mag
    } else {
        ch::Kind::Gyro
    };
    let unit = units.unwrap_or(if k == ch::Kind::Mag { "T" } else { "rad/s" });
    let scale = match ch::unit_scale(k, unit) {
        Ok(s) => s,
        Err(e) => return usage_error(&e),
    };
    if let Some(r) = rate_hz
        && !(r > 0.0 && r.is_finite())
    {
        return usage_error(format!("--rate-hz must be a positive rate, got {r}"));
    }
    if let Err(e) = check_out(out, force) {
        return usage_error(&e);
    }
    let started = std::time::Instant::now();
    if adis_capture.is_some() && units.is_some() {
        return usage_error(
            "--units does not apply to an ADIS16405 capture (its words have their own)",
        );
    }
    let read = match adis_capture {
        Some(range) => ch::read_adis_capture(input, range, k).map(|(log, stale)| {
            if stale > 0 {
                println!("{stale} stale burst(s) (no ND) skipped");
            }
            log
        }),
        None => ch::read_log(input, scale),
    };
    let log = match read {
        Ok(l) => l,
        Err(e) => {
            return failed(format!("characterize: {e}"));
        }
    };
    let write = |name: &str, text: &str| -> Result<(), String> {
        std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
        let p = out.join(name);
        std::fs::write(&p, text).map_err(|e| format!("{}: {e}", p.display()))
    };
    let result = match k {
        ch::Kind::Gyro => {
            let tau0 = rate_hz.map_or_else(|| ch::median_step(&log.t), |r| 1.0 / r);
            let r = ch::gyro(&log, tau0);
            print!("{}", r.table());
            let json = serde_json::to_string_pretty(&r).unwrap_or_default();
            write("characterization.json", &json)
                .and_then(|_| write("adev.csv", &r.csv()))
                .and_then(|_| write("config.toml", &r.toml()))
                .and_then(|_| {
                    ch::plot(&out.join("adev.png"), &r).map_err(|e| format!("adev.png: {e}"))
                })
        }
        ch::Kind::Mag => {
            let st = ch::mag(&log);
            println!("{} samples\naxis  mean µT      σ nT", log.t.len());
            for (i, a) in st.iter().enumerate() {
                println!(
                    "{}     {:+10.4}  {:8.2}",
                    ["x", "y", "z"][i],
                    a.mean * 1e6,
                    a.std * 1e9
                );
            }
            let json = serde_json::to_string_pretty(&st).unwrap_or_default();
            write("characterization.json", &json)
                .and_then(|_| write("config.toml", &ch::mag_toml(&st)))
        }
    };
    if let Err(e) = result {
        return failed(format!("characterize: {e}"));
    }
    println!(
        "{:.2} s for {} samples; wrote {}",
        started.elapsed().as_secs_f64(),
        log.t.len(),
        out.display()
    );
    Ok(())
}
