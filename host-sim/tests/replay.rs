//! Replay: a run's measurements.csv through the flight filter again gives the run's
//! estimate bit for bit; bad input is refused with its file, line and column.

mod common;

use common::host_sim;
use host_sim::run::{RunOptions, run};
use host_sim::scenario::Scenario;

/// Fly `sc`, write its files, replay its measurements.csv: every estimate row equal
/// to the run's, as f32 bits (quaternion, bias, 1σ) and time.
fn replays_exactly(sc: &Scenario, tag: &str) {
    let r = run(
        sc,
        RunOptions {
            seed: 3,
            log: true,
            series_every: 0,
        },
    )
    .expect("run");
    let logs = r.logs.expect("logs");
    let dir = std::env::temp_dir().join(format!("host-sim-replay-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    host_sim::files::output::write_run(&dir, &r.summary, &logs).expect("written");
    let rec =
        host_sim::replay::read_measurements(&dir.join("measurements.csv"), sc).expect("read back");
    let (est, residuals, counts) = host_sim::replay::replay(sc, &rec).expect("replay");
    // The residuals `run --plots` draws, the same from the file.
    assert_eq!(residuals.len(), logs.residuals.len(), "{tag}: residuals");
    for (a, b) in residuals.iter().zip(&logs.residuals) {
        assert_eq!(
            (a.1, a.2.to_bits()),
            (b.1, b.2.to_bits()),
            "{tag}: residual at {}",
            b.0
        );
    }
    assert_eq!(est.len(), logs.est.len(), "{tag}: estimate rows");
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for (a, b) in est.iter().zip(&logs.est) {
        assert!((a.t - b.t).abs() < 1e-9, "{tag}: t {} vs {}", a.t, b.t);
        assert_eq!(bits(&a.q), bits(&b.q), "{tag}: q at t = {}", b.t);
        assert_eq!(bits(&a.bias), bits(&b.bias), "{tag}: bias at t = {}", b.t);
        assert_eq!(
            bits(&a.sigma),
            bits(&b.sigma),
            "{tag}: sigma at t = {}",
            b.t
        );
    }
    // Every row used or counted: rows = fused + gated + starts' rows + skipped.
    let used: usize = counts.fused.iter().chain(&counts.gated).sum::<usize>() + counts.propagated;
    let start_rows = counts.rows - used - counts.skipped_total();
    assert!(
        (1..=2 * counts.inits).contains(&start_rows),
        "{tag}: {counts:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_replays_bit_for_bit() {
    // thesis-4 starts from the tracker, thesis-3 from a sun and field pair;
    // `realistic` has a mounted tracker with its own clock (late, jittered solutions),
    // albedo-gated sun readings and IGRF truth.
    for name in ["thesis-4", "thesis-3", "realistic"] {
        let sc = Scenario::built_in(name)
            .expect("built-in")
            .with_duration(Some(600.0));
        replays_exactly(&sc, name);
    }
}

#[test]
fn replay_scores_against_truth_and_refuses_bad_rows() {
    let dir = std::env::temp_dir().join(format!("host-sim-replay-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let run_dir = dir.join("run");
    let out = dir.join("replay");
    let (ok, said) = host_sim(&[
        "run",
        "--scenario",
        "thesis-4",
        "--duration",
        "1200",
        "--out",
        run_dir.to_str().expect("path"),
    ]);
    assert!(ok, "{said}");
    let meas = run_dir.join("measurements.csv");
    let (ok, said) = host_sim(&[
        "replay",
        "--scenario",
        "thesis-4",
        "--measurements",
        meas.to_str().expect("path"),
        "--out",
        out.to_str().expect("path"),
        "--plots",
    ]);
    assert!(ok, "{said}");
    // Scored like `run`: the same RMS from the same rows.
    let json = |p: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).expect("written")).expect("json")
    };
    let summary = json(&run_dir.join("summary.json"));
    let replayed = json(&out.join("replay.json"));
    // The gyro samples of the ticks before the tracker's first solution started the
    // filter (every tick in the file has one; t = 0 has no rows), printed and in
    // replay.json.
    let c = &replayed["counts"];
    let before = c["ticks"].as_u64().expect("ticks") - c["propagated"].as_u64().expect("n");
    assert!(before >= 1, "{c}");
    assert_eq!(
        c["skipped"]["gyro sample before the filter started"],
        before
    );
    assert!(said.contains(&format!("rows not used: {before}")), "{said}");
    for k in 0..3 {
        let (a, b) = (
            replayed["score"]["rms_deg"][k].as_f64().expect("score"),
            summary["rms_deg"][k].as_f64().expect("rms"),
        );
        // Every 20 Hz step from 1000 s, the truth as truth.csv prints it (1e-10).
        assert!((a / b - 1.0).abs() < 1e-4, "axis {k}: {a} vs {b}");
    }
    for png in ["attitude_error", "bias_error", "covariance", "residuals"] {
        assert!(out.join(format!("{png}.png")).exists(), "{png}");
    }
    // A broken field, an unknown sensor: refused with file, line and column.
    let text = std::fs::read_to_string(&meas).expect("read");
    let lines: Vec<&str> = text.lines().collect();
    let bad_at = 50;
    let with = |k: usize, v: &str| {
        let mut f: Vec<&str> = lines[bad_at - 1].split(',').collect();
        f[k] = v;
        f.join(",")
    };
    for (broken, want) in [
        (with(2, "x"), "column `m1`: `x` is not a number"),
        (with(1, "gps"), "column `sensor`: `gps`"),
        (with(0, "NaN"), "column `t`"),
    ] {
        let mut l = lines.clone();
        l[bad_at - 1] = &broken;
        let bad = dir.join("bad.csv");
        std::fs::write(&bad, l.join("\n")).expect("write");
        let (ok, said) = host_sim(&[
            "replay",
            "--scenario",
            "thesis-4",
            "--measurements",
            bad.to_str().expect("path"),
            "--out",
            dir.join("bad-out").to_str().expect("path"),
            "--force",
        ]);
        assert!(!ok, "{said}");
        assert!(
            said.contains(&format!("bad.csv:{bad_at}:")) && said.contains(want),
            "{said}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A raw byte log (`run --raw-log`) through the flight application and the production
/// drivers again: the run's estimate bit for bit, with NSP replies lost, split, late and
/// duplicated and SPI bit errors on the way; the file reads back to the same records;
/// one changed MISO byte changes the estimate from its tick on (the replay uses the
/// bytes), and a changed request is refused with its line.
#[test]
fn a_raw_byte_log_replays_through_the_drivers_bit_for_bit() {
    use host_sim::replay::raw::replay;
    use host_sim::scenario::faults::Fault;
    use host_sim::wire::raw_log::{self as raw, Stream};
    let mut sc = Scenario::built_in("thesis-4")
        .expect("built-in")
        .with_duration(Some(400.0));
    sc.faults = vec![
        Fault::NspDrop {
            start_s: 50.0,
            duration_s: 60.0,
            probability: 0.2,
        },
        Fault::NspSplit {
            start_s: 110.0,
            duration_s: 60.0,
        },
        Fault::NspLate {
            start_s: 170.0,
            duration_s: 60.0,
            probability: 0.3,
        },
        Fault::NspDuplicate {
            start_s: 230.0,
            duration_s: 60.0,
            probability: 0.3,
        },
        Fault::SpiBitFlips {
            start_s: 290.0,
            duration_s: 60.0,
            ber: 1e-4,
        },
    ];
    let (r, log) = host_sim::run::run_recorded(
        &sc,
        RunOptions {
            seed: 4,
            log: true,
            series_every: 0,
        },
    )
    .expect("run");
    let want = r.logs.expect("logs").est;
    let bits = |e: &host_sim::run::record::EstRow| {
        e.q.iter()
            .chain(&e.bias)
            .chain(&e.sigma)
            .map(|x| x.to_bits())
            .collect::<Vec<_>>()
    };
    let dir = std::env::temp_dir().join(format!("host-sim-raw-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("raw.log");
    raw::write(&path, &log).expect("written");
    let back = raw::read(&path).expect("read back");
    assert_eq!(back.records.len(), log.records.len());
    assert_eq!(back.mag_calibration, log.mag_calibration);
    let (est, _, ticks) = replay(&sc, &back).expect("replay");
    assert_eq!(ticks, 8001);
    assert_eq!(est.len(), want.len());
    for (a, b) in est.iter().zip(&want) {
        assert!((a.t - b.t).abs() < 1e-9);
        assert_eq!(bits(a), bits(b), "t = {}", b.t);
    }
    // One MISO byte of a burst at 200 s: the gyro's x rate, low byte.
    let mut changed = back.clone();
    let k = changed
        .records
        .iter()
        .position(|r| r.stream == Stream::Adis && r.t_us >= 200_000_000 && r.rx.len() == 24)
        .expect("a burst");
    changed.records[k].rx[3] ^= 0x40;
    let (est2, _, _) = replay(&sc, &changed).expect("replay");
    let first = est2
        .iter()
        .zip(&want)
        .position(|(a, b)| bits(a) != bits(b))
        .expect("the estimate changes");
    assert!(
        (want[first].t - 200.0).abs() < 0.051,
        "first change at {}",
        want[first].t
    );
    // A request the drivers do not send: refused, with its line.
    let mut wrong = back.clone();
    let k = wrong
        .records
        .iter()
        .position(|r| r.stream == Stream::Nsp && r.t_us >= 100_000_000)
        .expect("an exchange");
    wrong.records[k].tx[1] ^= 0x01;
    let e = replay(&sc, &wrong).expect_err("refused");
    assert!(
        e.contains(&format!("line {}", wrong.records[k].line)),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
