//! The command line as a user meets it: `validate` refusing what cannot be flown,
//! `--set` changing a key, `template` writing every key, output folders protected.

use std::process::Command;

fn host_sim(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_host-sim"))
        .args(args)
        .output()
        .expect("host-sim runs");
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    (out.status.success(), text)
}

#[test]
fn validate_refuses_what_cannot_be_flown_and_says_why() {
    let (ok, text) = host_sim(&["validate"]);
    assert!(ok, "{text}");
    for (set, says) in [
        ("epoch_utc=2026-02-31T00:00:00Z", "epoch_utc"),
        ("sun_sensors.fov_deg=95", "fov_deg"),
        ("attitude.inertia_kg_m2=[1.0, 1.0, 3.0]", "inertia"),
        ("orbit.eccentricity=0.2", "perigee"),
        ("magnetometer.rate_hz=3", "magnetometer.rate_hz"),
        ("star_tracker.rate_hz=40", "star_tracker.rate_hz"),
        ("gyro.range_deg_s=100", "gyro.range_deg_s"),
        ("gyro.bogus=1", "unknown field `bogus`"),
        ("gyro.arw_deg_sqrt_s=true", "expected f64"),
    ] {
        let (ok, text) = host_sim(&["validate", "--set", set]);
        assert!(!ok && text.contains(says), "--set {set}: {text}");
    }
    // WMM outside its window; the same date with the dipole is fine.
    let late = "epoch_utc=2031-06-01T00:00:00Z";
    let (ok, text) = host_sim(&["validate", "--set", late, "--set", "field.truth=\"wmm\""]);
    assert!(!ok && text.contains("WMM2025"), "{text}");
    assert!(host_sim(&["validate", "--set", late]).0);
    // 2028 is a leap year.
    assert!(host_sim(&["validate", "--set", "epoch_utc=2028-02-29T00:00:00Z"]).0);
}

#[test]
fn set_changes_the_run_and_the_thesis_column_goes() {
    let dir = std::env::temp_dir().join(format!("host-sim-cli-{}", std::process::id()));
    let d = dir.to_str().expect("utf-8 path");
    let (ok, text) = host_sim(&[
        "run",
        "--duration",
        "1200",
        "--set",
        "star_tracker.enabled=false",
        "--out",
        d,
    ]);
    assert!(ok, "{text}");
    let summary = std::fs::read_to_string(dir.join("summary.json")).expect("summary");
    let json: serde_json::Value = serde_json::from_str(&summary).expect("json");
    // No star tracker: nothing used from it, and not the thesis scenario any more.
    assert_eq!(json["used"]["star"], 0);
    assert!(json["thesis_rms_deg"].is_null(), "{summary}");
    // The folder now holds a run: a second one needs --force.
    let (ok, text) = host_sim(&["run", "--duration", "1200", "--out", d]);
    assert!(!ok && text.contains("--force"), "{text}");
    let (ok, text) = host_sim(&["run", "--duration", "1200", "--out", d, "--force"]);
    assert!(ok, "{text}");
    let summary = std::fs::read_to_string(dir.join("summary.json")).expect("summary");
    let json: serde_json::Value = serde_json::from_str(&summary).expect("json");
    assert!(
        json["thesis_rms_deg"].is_array(),
        "unchanged thesis-4 keeps it"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_template_has_every_key_and_flies_as_it_is() {
    let (ok, text) = host_sim(&["template", "--scenario", "thesis-3"]);
    assert!(ok, "{text}");
    for key in [
        "# duration_s",
        "# inclination_deg",
        "# rate_rad_s",
        "# inertia_kg_m2",
    ] {
        assert!(text.contains(key), "{key} missing");
    }
    // It parses back to the built-in scenario (the comments change nothing).
    let sc = host_sim::scenario::Scenario::from_toml(&text).expect("parses");
    assert_eq!(
        sc,
        host_sim::scenario::Scenario::built_in("thesis-3").expect("built-in")
    );
    // And each commented key, uncommented, is accepted.
    let uncommented: String = text
        .lines()
        .map(|l| match l.strip_prefix("# ") {
            Some(rest) => rest.split("  #").next().unwrap_or(rest).to_string(),
            None => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n");
    let sc = host_sim::scenario::Scenario::from_toml(&uncommented).expect("uncommented parses");
    assert_eq!(sc.duration_s, Some(5677.0));
    assert!(sc.attitude.inertia_kg_m2.is_some());
}
