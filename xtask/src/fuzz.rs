//! `cargo xtask fuzz`: every `cargo fuzz` target of the workspace, two at a time, each
//! from its committed corpus, for a number of executions or seconds; prints a
//! table of executions, seconds and rate, and fails on the first crash (libFuzzer
//! leaves the input in the crate's `fuzz/artifacts/<target>/`).

use std::process::Command;

/// The crates with a `fuzz/` folder and their targets.
pub const TARGETS: [(&str, &[&str]); 3] = [
    (
        "sensor-drivers",
        &[
            "nsp_stream",
            "ss411_payload",
            "star_tracker_payload",
            "adis_burst",
            "novatel_stream",
        ],
    ),
    ("ekf-core", &["filter_api"]),
    (
        "flight",
        &[
            "link_stream",
            "pil_link",
            "app_inputs",
            "imu_port",
            "sdls_receive",
        ],
    ),
];

/// How long each target runs.
#[derive(Clone, Copy, Debug)]
pub enum Budget {
    /// Executions (libFuzzer `-runs`).
    Runs(u64),
    /// Seconds (libFuzzer `-max_total_time`).
    Seconds(u64),
}

/// Parse `--runs N` or `--seconds S` (default: 10 s each).
pub fn budget(args: &[String]) -> Result<Budget, String> {
    let value = |flag: &str| -> Result<Option<u64>, String> {
        match args.iter().position(|a| a == flag) {
            None => Ok(None),
            Some(i) => args
                .get(i + 1)
                .and_then(|v| v.replace('_', "").parse().ok())
                .map(Some)
                .ok_or_else(|| format!("{flag} wants a whole number")),
        }
    };
    Ok(match (value("--runs")?, value("--seconds")?) {
        (Some(r), None) => Budget::Runs(r),
        (None, Some(s)) => Budget::Seconds(s),
        (None, None) => Budget::Seconds(10),
        (Some(_), Some(_)) => return Err("give --runs or --seconds, not both".into()),
    })
}

/// `cargo +nightly fuzz <verb> -O` in `krate` with the shared target directory.
fn cargo_fuzz(krate: &str, verb: &str) -> Command {
    let mut c = Command::new("cargo");
    c.current_dir(crate::root().join(krate))
        .args(["+nightly", "fuzz", verb, "-O"])
        // One target directory for the three fuzz workspaces: the flight crate's
        // targets reuse the ekf-core and sensor-drivers builds.
        .arg("--target-dir")
        .arg(crate::root().join("target/fuzz"));
    c
}

/// Run one target for `flag`; its table row.
fn run_one(krate: &str, t: &str, flag: &str) -> Result<String, String> {
    let corpus = crate::root().join(krate).join("fuzz/corpus").join(t);
    std::fs::create_dir_all(&corpus).map_err(|e| format!("{}: {e}", corpus.display()))?;
    let started = std::time::Instant::now();
    let out = cargo_fuzz(krate, "run")
        .arg(t)
        .arg(&corpus)
        .args(["--", flag, "-print_final_stats=1"])
        .output()
        .map_err(|e| format!("cargo fuzz run {t}: {e}"))?;
    let err = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        let tail: Vec<&str> = err.lines().rev().take(40).collect();
        return Err(format!(
            "{krate}/{t} failed (input saved under {krate}/fuzz/artifacts/{t}/):\n{}",
            tail.into_iter().rev().collect::<Vec<_>>().join("\n")
        ));
    }
    // libFuzzer's final statistics: "stat::number_of_executed_units: N".
    let runs = err
        .lines()
        .find_map(|l| l.strip_prefix("stat::number_of_executed_units:"))
        .and_then(|v| v.trim().parse::<u64>().ok())
        .unwrap_or(0);
    let secs = started.elapsed().as_secs_f64();
    Ok(format!(
        "{:<16} {:<22} {:>14} {:>8.0} {:>12.0}",
        krate,
        t,
        runs,
        secs,
        runs as f64 / secs.max(1e-9)
    ))
}

/// Run every target with `budget`: each crate's targets built in one go, then two
/// targets at a time (libFuzzer runs on one core).
pub fn fuzz(budget: Budget, only: Option<&str>) -> Result<(), String> {
    let have = Command::new("cargo")
        .args(["+nightly", "fuzz", "--version"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !have {
        return Err(
            "cargo-fuzz on the nightly toolchain is needed: cargo install cargo-fuzz \
             (and rustup toolchain install nightly)"
                .into(),
        );
    }
    let flag = match budget {
        Budget::Runs(n) => format!("-runs={n}"),
        Budget::Seconds(s) => format!("-max_total_time={s}"),
    };
    let jobs: Vec<(&str, &str)> = TARGETS
        .iter()
        .flat_map(|(k, ts)| ts.iter().map(move |t| (*k, *t)))
        .filter(|(_, t)| only.is_none_or(|o| o == *t))
        .collect();
    for (krate, _) in TARGETS {
        if jobs.iter().any(|(k, _)| *k == krate) {
            let out = cargo_fuzz(krate, "build")
                .output()
                .map_err(|e| format!("cargo fuzz build in {krate}: {e}"))?;
            if !out.status.success() {
                return Err(format!(
                    "cargo fuzz build in {krate} failed:\n{}",
                    String::from_utf8_lossy(&out.stderr)
                ));
            }
        }
    }
    println!(
        "{:<16} {:<22} {:>14} {:>8} {:>12}",
        "crate", "target", "executions", "s", "exec/s"
    );
    let queue = std::sync::Mutex::new(jobs.into_iter());
    let next = || queue.lock().ok().and_then(|mut q| q.next());
    std::thread::scope(|s| {
        let workers: Vec<_> = (0..2)
            .map(|_| {
                s.spawn(|| -> Result<(), String> {
                    while let Some((krate, t)) = next() {
                        println!("{}", run_one(krate, t, &flag)?);
                    }
                    Ok(())
                })
            })
            .collect();
        workers.into_iter().try_for_each(|w| {
            w.join()
                .unwrap_or_else(|_| Err("a fuzz run panicked".into()))
        })
    })
}
