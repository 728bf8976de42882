//! The fault campaign: every fault of [`crate::scenario::faults`] (and a 180° start) flown on
//! `thesis-4` over several seeds, each run scored for its worst RMS and largest
//! error, the measurements gated, the frames and readings the application refused,
//! its filter re-initialisations, the time the error took to come back inside 3σ once
//! the fault ended, and any panic or non-finite number.

use std::panic::{AssertUnwindSafe, catch_unwind};

use serde::Serialize;

use crate::error::SimError;
use crate::run::record::RunOptions;
use crate::run::{Observer, StepView, run_observed};
use crate::scenario::Scenario;
use crate::scenario::faults::{Attack, Fault};
use crate::table::{self, Fixed};

/// One campaign entry: a name and the scenario changes it makes.
#[derive(Debug, Clone)]
pub struct Case {
    /// Name in the table.
    pub name: String,
    /// The faults.
    pub faults: Vec<Fault>,
    /// Initial attitude error bound, deg (0: the scenario's).
    pub initial_error_deg: f64,
    /// When the fault ends, s (recovery is timed from here).
    pub ends_s: f64,
    /// Initial body rate, °/s (absent: the scenario's).
    pub rate_deg_s: Option<[f64; 3]>,
    /// Other changes to the scenario (the ground's traffic for the uplink attacks).
    pub tweak: Option<fn(&mut Scenario)>,
}

/// The error counts as recovered once it has stayed inside 3σ on every axis for this
/// long, s.
pub const RECOVERED_AFTER_S: f64 = 10.0;

/// Where the campaign's faults start, s (after the filter has converged; the star
/// tracker's outage then spans the eclipse).
pub const FAULT_START_S: f64 = 2000.0;

/// Where the sun-sensor faults start, s: sun sensor 1 has the Sun in view from about
/// 3900 s of the `thesis-4` orbit (sensor 2 only before 1760 s).
pub const SUN_FAULT_START_S: f64 = 4000.0;

/// The tumble's initial body rate, °/s.
pub const TUMBLE_RATE_DEG_S: [f64; 3] = [30.0, -20.0, 25.0];
/// The tumble case's name.
pub const TUMBLE: &str = "tumble 30 °/s";
/// The tumble with the gyro clipping for a minute.
pub const TUMBLE_CLIPPED: &str = "tumble 30 °/s, gyro clips at 20 °/s for 60 s";

/// The campaign's cases; `d` is the fault duration used where a fault has no natural
/// one (s).
pub fn cases(d: f64) -> Vec<Case> {
    let none = Case {
        name: "none".into(),
        faults: vec![],
        initial_error_deg: 0.0,
        ends_s: 0.0,
        rate_deg_s: None,
        tweak: None,
    };
    [
        vec![none],
        star_tracker_cases(d),
        sun_and_magnetometer_cases(d),
        gyro_and_bus_cases(d),
        environment_cases(d),
        uplink_attack_cases(d),
    ]
    .concat()
}

/// The ground's pass the attacker records: 100 routine commands from 1000 s, 1 s
/// apart (more than the spacecraft's 64-number replay window).
fn ground_pass(sc: &mut Scenario) {
    sc.ground.pass = Some(crate::scenario::CommandPass {
        start_s: 1000.0,
        commands: 100,
        every_s: 1.0,
    });
}

/// The pass, then the operational key rotated at 1200 s.
fn ground_pass_and_rotation(sc: &mut Scenario) {
    ground_pass(sc);
    sc.ground.rotate_key_at_s = Some(1200.0);
}

/// The name of an attack's row.
pub fn attack_case_name(a: Attack) -> String {
    format!("uplink attack: {}", a.name().replace('_', " "))
}

/// Every kind of uplink attack, one frame a second for `d` s from
/// [`FAULT_START_S`], after the ground's pass.
fn uplink_attack_cases(d: f64) -> Vec<Case> {
    Attack::ALL
        .iter()
        .map(|&attack| {
            let mut c = w(
                &attack_case_name(attack),
                Fault::UplinkAttack {
                    start_s: FAULT_START_S,
                    duration_s: d,
                    attack,
                    every_s: 1.0,
                },
            );
            c.tweak = Some(if attack == Attack::RetiredKey {
                ground_pass_and_rotation
            } else {
                ground_pass
            });
            c
        })
        .collect()
}

/// A case of one fault, recovered from at the fault's end.
fn w(name: &str, f: Fault) -> Case {
    Case {
        name: name.into(),
        ends_s: f.window().0 + f.window().1,
        faults: vec![f],
        initial_error_deg: 0.0,
        rate_deg_s: None,
        tweak: None,
    }
}

/// The star tracker's faults.
fn star_tracker_cases(d: f64) -> Vec<Case> {
    let a = FAULT_START_S;
    vec![
        w(
            "star outage 30 min",
            Fault::StarOutage {
                start_s: a,
                duration_s: 1800.0,
            },
        ),
        w(
            "star invalid",
            Fault::StarInvalid {
                start_s: a,
                duration_s: d,
            },
        ),
        w(
            "star stuck",
            Fault::StarStuck {
                start_s: a,
                duration_s: d,
            },
        ),
        w(
            "star outlier 1°",
            Fault::StarOutlier {
                start_s: a,
                duration_s: d,
                angle_deg: 1.0,
            },
        ),
        w(
            "star outlier 10°",
            Fault::StarOutlier {
                start_s: a,
                duration_s: d,
                angle_deg: 10.0,
            },
        ),
        w(
            "star outlier 180°",
            Fault::StarOutlier {
                start_s: a,
                duration_s: d,
                angle_deg: 180.0,
            },
        ),
        w(
            "star time tag +0.5 s",
            Fault::StarTimeOffset {
                start_s: a,
                duration_s: d,
                offset_s: 0.5,
            },
        ),
    ]
}

/// The sun sensors' and the magnetometer's faults.
fn sun_and_magnetometer_cases(d: f64) -> Vec<Case> {
    let a = FAULT_START_S;
    vec![
        // Sun sensor 1 sees the Sun from about 3900 s of the thesis-4 orbit on.
        w(
            "sun sensor 1 dead",
            Fault::SunDead {
                start_s: SUN_FAULT_START_S,
                duration_s: d,
                sensor: 0,
            },
        ),
        w(
            "sun sensor 1 blind",
            Fault::SunBlind {
                start_s: SUN_FAULT_START_S,
                duration_s: d,
                sensor: 0,
            },
        ),
        w(
            "torquer 10 µT",
            Fault::MagTorquer {
                start_s: a,
                duration_s: d,
                offset_t: [6e-6, -6e-6, 5e-6],
                on_s: 2.0,
                period_s: 10.0,
            },
        ),
        w(
            "mag spikes 20 µT",
            Fault::MagSpike {
                start_s: a,
                duration_s: d,
                magnitude_t: 2e-5,
                every_s: 7.0,
            },
        ),
        w(
            "mag axis z stuck",
            Fault::MagStuckAxis {
                start_s: a,
                duration_s: d,
                axis: 2,
            },
        ),
    ]
}

/// The gyro's, the NSP bus's and the IMU's faults.
fn gyro_and_bus_cases(d: f64) -> Vec<Case> {
    let a = FAULT_START_S;
    vec![
        w(
            "gyro bias step 0.1°/s",
            Fault::GyroBiasStep {
                start_s: a,
                duration_s: 0.0,
                step_deg_s: [0.1, -0.1, 0.05],
            },
        ),
        // The filter stops and the application flies gyro-less (its attitude is
        // scored by tests/gyroless.rs); the row times the filter's return.
        w(
            "gyros failed",
            Fault::GyroFailed {
                start_s: a,
                duration_s: d,
            },
        ),
        w(
            "NSP bit errors 1e-4",
            Fault::UartBitFlips {
                start_s: a,
                duration_s: d,
                ber: 1e-4,
            },
        ),
        w(
            "NSP replies lost 20 %",
            Fault::NspDrop {
                start_s: a,
                duration_s: d,
                probability: 0.2,
            },
        ),
        w(
            "NSP replies duplicated 20 %",
            Fault::NspDuplicate {
                start_s: a,
                duration_s: d,
                probability: 0.2,
            },
        ),
        w(
            "NSP replies split",
            Fault::NspSplit {
                start_s: a,
                duration_s: d,
            },
        ),
        w(
            "NSP replies late 20 %",
            Fault::NspLate {
                start_s: a,
                duration_s: d,
                probability: 0.2,
            },
        ),
        w(
            "NSP wrong address 20 %",
            Fault::NspWrongAddress {
                start_s: a,
                duration_s: d,
                probability: 0.2,
            },
        ),
        w(
            "IMU reset, 0.2 s silent",
            Fault::ImuReset {
                start_s: a,
                duration_s: 0.2,
            },
        ),
        w(
            "IMU samples missed 10 %",
            Fault::ImuMissedReady {
                start_s: a,
                duration_s: d,
                probability: 0.1,
            },
        ),
        w(
            "IMU jitter 1 ms",
            Fault::ImuJitter {
                start_s: a,
                duration_s: d,
                sigma_s: 1e-3,
            },
        ),
        w(
            "SPI bit errors 1e-4",
            Fault::SpiBitFlips {
                start_s: a,
                duration_s: d,
                ber: 1e-4,
            },
        ),
    ]
}

/// Albedo, the tracker's exclusion zones, a tumble, and a start 180° off.
fn environment_cases(d: f64) -> Vec<Case> {
    let a = FAULT_START_S;
    vec![
        w(
            "sun sensor 1 albedo 0.3",
            Fault::SunAlbedo {
                start_s: SUN_FAULT_START_S,
                duration_s: d,
                sensor: 0,
                ratio: 0.3,
            },
        ),
        // For the whole run: recovery is timed from the start of scoring.
        Case {
            name: "star exclusion Sun 30°, limb 20°".into(),
            faults: vec![Fault::StarExclusion {
                start_s: 0.0,
                duration_s: 1e9,
                sun_deg: 30.0,
                earth_limb_deg: 20.0,
            }],
            initial_error_deg: 0.0,
            ends_s: 0.0,
            rate_deg_s: None,
            tweak: None,
        },
        Case {
            name: TUMBLE.into(),
            faults: vec![],
            initial_error_deg: 0.0,
            ends_s: 0.0,
            rate_deg_s: Some(TUMBLE_RATE_DEG_S),
            tweak: None,
        },
        Case {
            name: TUMBLE_CLIPPED.into(),
            faults: vec![Fault::GyroSaturation {
                start_s: a,
                duration_s: 60.0,
                limit_deg_s: 20.0,
            }],
            initial_error_deg: 0.0,
            ends_s: a + 60.0,
            rate_deg_s: Some(TUMBLE_RATE_DEG_S),
            tweak: None,
        },
        Case {
            name: "start 180° off".into(),
            faults: vec![],
            initial_error_deg: 180.0,
            ends_s: 0.0,
            rate_deg_s: None,
            tweak: None,
        },
    ]
}

/// One row of the campaign table.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// The case.
    pub fault: String,
    /// Runs flown.
    pub runs: usize,
    /// Worst per-axis RMS error over the runs, deg (scored from 1000 s).
    pub worst_rms_deg: f64,
    /// Largest error over the runs, deg.
    pub worst_max_error_deg: f64,
    /// Measurements gated (all sensors, all runs).
    pub gated: u64,
    /// Frames and readings the application refused (`Summary::rejected`, all runs).
    pub rejected: u64,
    /// Filter re-initialisations after the first (all runs).
    pub reinits: u64,
    /// Longest time from the fault's end until the error stays inside 3σ for
    /// [`RECOVERED_AFTER_S`], s
    /// (NaN: never within the run).
    pub recovery_s: f64,
    /// Runs that panicked.
    pub panics: usize,
    /// Scored steps with a non-finite error, quaternion or covariance.
    pub nan: u64,
    /// Frames an uplink attacker sent (all runs).
    pub attack_frames: u64,
    /// Of them, the ones the spacecraft accepted (all runs).
    pub attacks_accepted: u64,
}

impl Row {
    /// One run's figures into the row.
    fn add(&mut self, s: &crate::run::record::Summary, w: &Watch) {
        self.worst_rms_deg = s.rms_deg.iter().fold(self.worst_rms_deg, |a, &b| a.max(b));
        self.worst_max_error_deg = self.worst_max_error_deg.max(s.max_error_deg);
        self.gated += u64::from(s.gated.star + s.gated.sun1 + s.gated.sun2 + s.gated.mag);
        self.rejected += s.rejected;
        self.reinits += u64::from(s.filter_inits.saturating_sub(1));
        self.nan += w.nan;
        if let Some(a) = &s.uplink_attack {
            self.attack_frames += a.frames.iter().map(|(_, n)| n).sum::<u64>();
            self.attacks_accepted += a.accepted;
        }
        let rec = w.recovered_at.map_or(f64::NAN, |t| (t - w.ends_s).max(0.0));
        self.recovery_s = if self.recovery_s.is_nan() || rec.is_nan() {
            f64::NAN
        } else {
            self.recovery_s.max(rec)
        };
    }
}

/// Watches one run: non-finite steps and the recovery after `ends_s`.
struct Watch {
    ends_s: f64,
    nan: u64,
    inside_since: Option<f64>,
    recovered_at: Option<f64>,
}

impl Observer for Watch {
    fn step(&mut self, v: &StepView<'_>) {
        let finite = v.err.iter().all(|x| x.is_finite())
            && v.q.iter().all(|x| x.is_finite())
            && v.p.iter().flatten().all(|x| x.is_finite());
        if !finite {
            self.nan += 1;
            self.inside_since = None;
            return;
        }
        if v.t < self.ends_s || self.recovered_at.is_some() {
            return;
        }
        let inside = (0..3).all(|i| v.err[i].abs() <= 3.0 * f64::from(v.p[i][i]).sqrt());
        match (inside, self.inside_since) {
            (true, None) => self.inside_since = Some(v.t),
            (true, Some(s)) if v.t - s >= RECOVERED_AFTER_S => self.recovered_at = Some(s),
            (false, _) => self.inside_since = None,
            _ => {}
        }
    }
}

/// Fly every case over `seeds` seeds of `base` (its duration as set); `progress`
/// prints each case as it ends.
pub fn campaign(
    base: &Scenario,
    cases: &[Case],
    seeds: u64,
    progress: bool,
) -> Result<Vec<Row>, SimError> {
    let mut rows = Vec::new();
    for case in cases {
        let mut sc = base.clone();
        sc.faults = case.faults.clone();
        if case.initial_error_deg > 0.0 {
            sc.filter.initial_error_deg = case.initial_error_deg;
        }
        if let Some(r) = case.rate_deg_s {
            sc.attitude.rate_rad_s = Some(r.map(f64::to_radians));
        }
        if let Some(t) = case.tweak {
            t(&mut sc);
        }
        sc.validate().map_err(SimError::Scenario)?;
        let mut row = Row {
            fault: case.name.clone(),
            runs: 0,
            worst_rms_deg: 0.0,
            worst_max_error_deg: 0.0,
            gated: 0,
            rejected: 0,
            reinits: 0,
            recovery_s: 0.0,
            panics: 0,
            nan: 0,
            attack_frames: 0,
            attacks_accepted: 0,
        };
        for seed in 1..=seeds {
            let mut w = Watch {
                ends_s: case.ends_s.max(sc.metrics_from_s),
                nan: 0,
                inside_since: None,
                recovered_at: None,
            };
            let opts = RunOptions {
                seed,
                log: false,
                series_every: 0,
            };
            let r = catch_unwind(AssertUnwindSafe(|| run_observed(&sc, opts, Some(&mut w))));
            row.runs += 1;
            let Ok(r) = r else {
                row.panics += 1;
                continue;
            };
            row.add(&r?.summary, &w);
        }
        if progress {
            eprintln!(
                "host-sim: campaign: {} ({} runs): worst RMS {:.4}°, max {:.3}°",
                row.fault, row.runs, row.worst_rms_deg, row.worst_max_error_deg
            );
        }
        rows.push(row);
    }
    Ok(rows)
}

/// The table as Markdown.
pub fn markdown(rows: &[Row]) -> String {
    let mut s = String::from(
        "| fault | runs | worst RMS [°] | worst max error [°] | gated | rejected | re-inits | recovery [s] | panics | NaN | attack frames | accepted |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        s += &format!(
            "| {} | {} | {:.4} | {:.3} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.fault,
            r.runs,
            r.worst_rms_deg,
            r.worst_max_error_deg,
            r.gated,
            r.rejected,
            r.reinits,
            if r.recovery_s.is_nan() {
                "—".to_string()
            } else {
                format!("{:.0}", r.recovery_s)
            },
            r.panics,
            r.nan,
            r.attack_frames,
            r.attacks_accepted
        );
    }
    s
}

/// One row of `campaign.csv`.
#[derive(serde::Serialize)]
struct CampaignLine<'a> {
    fault: &'a str,
    runs: usize,
    worst_rms_deg: Fixed<6>,
    worst_max_error_deg: Fixed<6>,
    gated: u64,
    rejected: u64,
    reinits: u64,
    recovery_s: Fixed<1>,
    panics: usize,
    nan: u64,
    attack_frames: u64,
    attacks_accepted: u64,
}

/// Write `campaign.csv` and `campaign.md` into `dir`.
pub fn write(dir: &std::path::Path, rows: &[Row]) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let lines = rows.iter().map(|r| CampaignLine {
        fault: &r.fault,
        runs: r.runs,
        worst_rms_deg: Fixed(r.worst_rms_deg),
        worst_max_error_deg: Fixed(r.worst_max_error_deg),
        gated: r.gated,
        rejected: r.rejected,
        reinits: r.reinits,
        recovery_s: Fixed(r.recovery_s),
        panics: r.panics,
        nan: r.nan,
        attack_frames: r.attack_frames,
        attacks_accepted: r.attacks_accepted,
    });
    table::write_all(&dir.join("campaign.csv"), None, lines)?;
    std::fs::write(dir.join("campaign.md"), markdown(rows))
}
