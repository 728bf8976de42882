//! Ground tools on a run's files: the CCSDS AEM export read back against the estimate.

mod common;

use common::host_sim;

/// `export --aem` of a run: the message parses (CCSDS 504.0-B KVN, our reader), says
/// its frames and convention, and its two segments are estimate.csv and truth.csv row
/// for row — the same instants to the millisecond and quaternions to the 1e-9 both
/// print; a broken file is refused with its line.
#[test]
fn the_aem_export_reads_back_as_the_estimate() {
    let dir = std::env::temp_dir().join(format!("host-sim-aem-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().expect("path");
    let (ok, said) = host_sim(&[
        "run",
        "--scenario",
        "thesis-4",
        "--duration",
        "30",
        "--out",
        d,
    ]);
    assert!(ok, "{said}");
    let aem = dir.join("run.aem");
    let (ok, said) = host_sim(&[
        "export",
        "--aem",
        "--run",
        d,
        "--out",
        aem.to_str().expect("path"),
    ]);
    assert!(ok && said.contains("2 segments"), "{said}");
    let text = std::fs::read_to_string(&aem).expect("written");
    let parsed = host_sim::files::aem::parse(&text).expect("parses");
    assert_eq!(parsed.header[0], ("CCSDS_AEM_VERS".into(), "1.0".into()));
    for (name, (meta, rows)) in ["estimate.csv", "truth.csv"].iter().zip(&parsed.segments) {
        let get = |k: &str| meta.iter().find(|(a, _)| a == k).map(|(_, v)| v.as_str());
        assert_eq!(get("REF_FRAME_A"), Some("EME2000"));
        assert_eq!(get("REF_FRAME_B"), Some("SC_BODY_1"));
        assert_eq!(get("ATTITUDE_DIR"), Some("A2B"));
        assert_eq!(get("QUATERNION_TYPE"), Some("LAST"));
        let (epoch, want) = host_sim::files::aem::read_run_csv(&dir.join(name)).expect("csv");
        assert_eq!(rows.len(), want.len(), "{name}");
        for ((e, q), (t, qw)) in rows.iter().zip(&want) {
            let dt = (e.jd() - epoch.plus(*t).jd()) * 86_400.0;
            assert!(dt.abs() < 1e-3, "{name} t {t}: {dt} s off");
            for k in 0..4 {
                assert!((q[k] - qw[k]).abs() < 1e-9, "{name} t {t}: {q:?} vs {qw:?}");
            }
        }
    }
    // Truncated: ends inside the data block.
    let cut: String = text.lines().take(40).collect::<Vec<_>>().join("\n");
    assert!(host_sim::files::aem::parse(&cut).is_err());
    let bad = text.replacen("DATA_START\n", "DATA_START\nnot a row\n", 1);
    let e = host_sim::files::aem::parse(&bad).expect_err("refused");
    assert!(e.contains("fields"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `plot DIR` from the files alone: the three figures appear, and the samples it draws
/// are the run's own — the attitude error from truth.csv against estimate.csv equals
/// what the run scored at the same instants (to the CSVs' 9 printed digits).
#[test]
fn plot_redraws_a_run_from_its_files() {
    let dir = std::env::temp_dir().join(format!("host-sim-plot-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().expect("path");
    let (ok, said) = host_sim(&[
        "run",
        "--scenario",
        "thesis-3",
        "--duration",
        "600",
        "--seed",
        "3",
        "--out",
        d,
    ]);
    assert!(ok, "{said}");
    let (ok, said) = host_sim(&["plot", d]);
    assert!(ok, "{said}");
    for f in ["attitude_error.png", "bias_error.png", "covariance.png"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    let from_files = host_sim::files::folder::samples(&dir).expect("samples");
    let sc = host_sim::scenario::Scenario::built_in("thesis-3")
        .expect("built-in")
        .with_duration(Some(600.0));
    let r = host_sim::run::run(
        &sc,
        host_sim::run::RunOptions {
            seed: 3,
            log: true,
            series_every: 0,
        },
    )
    .expect("run");
    let flown = r.logs.expect("logs").samples;
    assert!(from_files.len() > 500, "{}", from_files.len());
    let mut matched = 0;
    for s in &from_files {
        if let Some(f) = flown.iter().find(|f| (f.t - s.t).abs() < 1e-6) {
            for k in 0..3 {
                assert!(
                    (s.err[k] - f.err[k]).abs() < 1e-7,
                    "t {}: {:?} vs {:?}",
                    s.t,
                    s.err,
                    f.err
                );
                assert!((s.sigma[k] / f.sigma[k] - 1.0).abs() < 1e-5);
            }
            matched += 1;
        }
    }
    assert_eq!(matched, from_files.len());
    let _ = std::fs::remove_dir_all(&dir);
}
