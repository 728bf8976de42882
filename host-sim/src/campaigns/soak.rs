//! The long mission: a scenario flown for days at its own rate through the whole stack
//! (wire-level devices, the production drivers, the flight application, telemetry to
//! the ground), summarised per day: RMS and largest attitude error, the smallest
//! eigenvalue of the filter's covariance, whether that covariance stayed positive
//! definite (a Cholesky factorisation every step, not a look at its diagonal), how far
//! the attitude quaternion's norm strayed from 1, and the application's fault
//! counters.

use nalgebra::{Matrix6, SymmetricEigen};
use serde::Serialize;

use crate::error::SimError;
use crate::run::record::{RunOptions, Summary};
use crate::run::{Observer, StepView, run_observed};
use crate::scenario::Scenario;
use crate::table::{self, Fixed, Sci};

/// Seconds in a day.
pub const DAY_S: f64 = 86_400.0;

/// One day of a soak.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct Day {
    /// Day number, from 0.
    pub day: u32,
    /// Steps scored.
    pub steps: u64,
    /// RMS attitude error per body axis, deg.
    pub rms_deg: [f64; 3],
    /// Largest attitude error, deg.
    pub max_error_deg: f64,
    /// Smallest eigenvalue of P seen (sampled once a second), rad² or (rad/s)².
    pub min_eig_p: f64,
    /// Steps at which P had no Cholesky factor (not positive definite).
    pub not_positive_definite: u64,
    /// Steps with a NaN or infinity in the error, the quaternion or P.
    pub non_finite: u64,
    /// Largest |‖q̂‖ − 1|.
    pub max_q_norm_dev: f64,
    /// At the day's end: the application's counters (IMU, sun-sensor and star-tracker
    /// faults, filter (re-)initialisations, GPS errors) and telemetry packets lost.
    pub imu_faults: u32,
    /// Sun-sensor faults.
    pub sun_faults: u32,
    /// Star-tracker faults.
    pub star_faults: u32,
    /// Filter (re-)initialisations.
    pub inits: u32,
    /// GPS logs refused.
    pub gps_errors: u32,
    /// Telemetry packets lost so far.
    pub telemetry_lost: u64,
}

/// One row of `soak.csv`: one day.
#[derive(serde::Serialize)]
struct DayLine {
    day: u32,
    steps: u64,
    rms_x_deg: Fixed<6>,
    rms_y_deg: Fixed<6>,
    rms_z_deg: Fixed<6>,
    max_error_deg: Fixed<6>,
    min_eig_p: Sci<6>,
    not_positive_definite: u64,
    non_finite: u64,
    max_q_norm_dev: Sci<3>,
    imu_faults: u32,
    sun_faults: u32,
    star_faults: u32,
    inits: u32,
    gps_errors: u32,
    telemetry_lost: u64,
}

/// A soak's days and its whole-run summary.
#[derive(Debug, Clone, Serialize)]
pub struct SoakResult {
    /// One entry per day.
    pub days: Vec<Day>,
    /// The run's summary (as `run` writes it).
    pub summary: Summary,
}

#[derive(Default)]
struct Acc {
    day: Day,
    err2: [f64; 3],
}

/// Per-day statistics of the scored steps.
struct Soak {
    acc: Option<Acc>,
    days: Vec<Day>,
    progress: bool,
    total_days: u32,
    day_s: f64,
}

impl Soak {
    fn close(&mut self) {
        if let Some(mut a) = self.acc.take() {
            let n = a.day.steps.max(1) as f64;
            a.day.rms_deg = a.err2.map(|e| (e / n).sqrt().to_degrees());
            if self.progress {
                eprintln!(
                    "host-sim: soak day {}/{}: RMS {:.4} / {:.4} / {:.4}°, max {:.4}°, min eig(P) {:.3e}, not PD {}, non-finite {}",
                    a.day.day + 1,
                    self.total_days,
                    a.day.rms_deg[0],
                    a.day.rms_deg[1],
                    a.day.rms_deg[2],
                    a.day.max_error_deg,
                    a.day.min_eig_p,
                    a.day.not_positive_definite,
                    a.day.non_finite
                );
            }
            self.days.push(a.day);
        }
    }
}

impl Observer for Soak {
    fn step(&mut self, v: &StepView<'_>) {
        // The last step (t = the whole duration) belongs to the last day.
        let day = ((v.t / self.day_s).floor() as u32).min(self.total_days.saturating_sub(1));
        if self.acc.as_ref().is_some_and(|a| a.day.day != day) {
            self.close();
        }
        let a = self.acc.get_or_insert_with(|| Acc {
            day: Day {
                day,
                min_eig_p: f64::INFINITY,
                ..Day::default()
            },
            err2: [0.0; 3],
        });
        let d = &mut a.day;
        d.steps += 1;
        let finite = v.err.iter().all(|x| x.is_finite())
            && v.q.iter().all(|x| x.is_finite())
            && v.p.iter().flatten().all(|x| x.is_finite());
        if !finite {
            d.non_finite += 1;
            return;
        }
        for i in 0..3 {
            a.err2[i] += v.err[i] * v.err[i];
        }
        d.max_error_deg = d.max_error_deg.max(v.err.norm().to_degrees());
        let qn =
            v.q.iter()
                .map(|&x| f64::from(x).powi(2))
                .sum::<f64>()
                .sqrt();
        d.max_q_norm_dev = d.max_q_norm_dev.max((qn - 1.0).abs());
        let p = Matrix6::<f64>::from_fn(|i, j| f64::from(v.p[i][j]));
        if p.cholesky().is_none() {
            d.not_positive_definite += 1;
        }
        // Once a second: the eigenvalues (a 6×6 symmetric decomposition).
        let whole = (v.t - v.t.round()).abs() < 1e-6;
        if whole {
            let e = SymmetricEigen::new(p).eigenvalues.min();
            d.min_eig_p = d.min_eig_p.min(e);
        }
        if let Some(s) = v.ground.status {
            let c = s.counters;
            d.imu_faults = c.imu_faults;
            d.sun_faults = c.sun_faults;
            d.star_faults = c.star_faults;
            d.inits = c.inits;
            d.gps_errors = c.gps_errors;
        }
        d.telemetry_lost = v.ground.lost;
    }
}

/// Fly `sc` for `days` days with seed `seed`; `progress` prints each day as it ends.
pub fn soak(sc: &Scenario, seed: u64, days: f64, progress: bool) -> Result<SoakResult, SimError> {
    soak_periods(sc, seed, days, DAY_S, progress)
}

/// [`soak`] with "days" of `day_s` seconds (a short check of the bookkeeping).
pub fn soak_periods(
    sc: &Scenario,
    seed: u64,
    days: f64,
    day_s: f64,
    progress: bool,
) -> Result<SoakResult, SimError> {
    let sc = sc.clone().with_duration(Some(days * day_s));
    let mut obs = Soak {
        acc: None,
        days: Vec::new(),
        progress,
        total_days: days.ceil() as u32,
        day_s,
    };
    let r = run_observed(
        &sc,
        RunOptions {
            seed,
            log: false,
            series_every: 0,
        },
        Some(&mut obs),
    )?;
    obs.close();
    Ok(SoakResult {
        days: obs.days,
        summary: r.summary,
    })
}

impl SoakResult {
    /// Whether the soak is sound: P positive definite and every number finite at
    /// every step, the quaternion's norm within 10⁻⁵ of 1, no telemetry lost, and no
    /// day's largest error over `max_error_deg`.
    #[must_use]
    pub fn sound(&self, max_error_deg: f64) -> bool {
        !self.days.is_empty()
            && self.days.iter().all(|d| {
                d.not_positive_definite == 0
                    && d.non_finite == 0
                    && d.max_q_norm_dev < 1e-5
                    && d.max_error_deg <= max_error_deg
                    && d.min_eig_p > 0.0
            })
            && self.summary.telemetry_lost == 0
    }

    /// Write `soak.csv` (a row per day) and `soak.json` (the days and the summary).
    pub fn write(&self, dir: &std::path::Path) -> std::io::Result<()> {
        std::fs::create_dir_all(dir)?;
        let lines = self.days.iter().map(|d| DayLine {
            day: d.day,
            steps: d.steps,
            rms_x_deg: Fixed(d.rms_deg[0]),
            rms_y_deg: Fixed(d.rms_deg[1]),
            rms_z_deg: Fixed(d.rms_deg[2]),
            max_error_deg: Fixed(d.max_error_deg),
            min_eig_p: Sci(d.min_eig_p),
            not_positive_definite: d.not_positive_definite,
            non_finite: d.non_finite,
            max_q_norm_dev: Sci(d.max_q_norm_dev),
            imu_faults: d.imu_faults,
            sun_faults: d.sun_faults,
            star_faults: d.star_faults,
            inits: d.inits,
            gps_errors: d.gps_errors,
            telemetry_lost: d.telemetry_lost,
        });
        table::write_all(&dir.join("soak.csv"), None, lines)?;
        let json = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(dir.join("soak.json"), json + "\n")
    }
}
