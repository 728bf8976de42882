//! Monte Carlo: the same scenario over many seeds, in parallel, with consistency tests.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::run::{RunOptions, Series, Summary, run};
use crate::scenario::Scenario;
use crate::table::{self, Fixed, Sci};

/// SplitMix64: the per-run seed from the master seed and the run index, so every random
/// source of every run differs and the whole set is reproducible.
pub fn run_seed(master: u64, index: u64) -> u64 {
    let mut z = master.wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(index.wrapping_add(1)));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The two-sided 95 % band of `χ²(n)/n` (Wilson–Hilferty; within 1 % for n ≥ 30).
pub fn chi2_mean_band(n: f64) -> (f64, f64) {
    let z = 1.959_964;
    let c = 2.0 / (9.0 * n);
    (
        (1.0 - c - z * c.sqrt()).powi(3),
        (1.0 - c + z * c.sqrt()).powi(3),
    )
}

/// One consistency test.
#[derive(Debug, Clone, Serialize)]
pub struct Test {
    /// What is tested.
    pub name: String,
    /// The statistic.
    pub value: f64,
    /// Accepted interval.
    pub band: [f64; 2],
    /// Passed.
    pub pass: bool,
}

/// `montecarlo.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Aggregate {
    /// Scenario name.
    pub scenario: String,
    /// Master seed.
    pub master_seed: u64,
    /// Runs that gave a result.
    pub runs: usize,
    /// Mean per-axis RMS attitude error, deg.
    pub rms_mean_deg: [f64; 3],
    /// 95th percentile of the per-axis RMS, deg.
    pub rms_p95_deg: [f64; 3],
    /// Mean of the filter's RMS 1σ, deg.
    pub sigma_mean_deg: [f64; 3],
    /// Mean per-axis RMS bias error, °/s.
    pub bias_rms_mean_deg_s: [f64; 3],
    /// Fraction of all errors inside ±3σ, per axis.
    pub in_3sigma: [f64; 3],
    /// Average attitude NEES over runs and sample times (3 expected).
    pub nees_att_mean: f64,
    /// Fraction of sample times whose run-averaged attitude NEES is inside its band.
    pub nees_time_fraction_inside: f64,
    /// The tests.
    pub tests: Vec<Test>,
    /// All tests passed and no run failed.
    pub pass: bool,
    /// Runs that failed, with their seeds and errors (not in the statistics).
    pub failures: Vec<Failure>,
}

/// Everything a Monte Carlo produced.
#[derive(Debug, Clone)]
pub struct MonteCarlo {
    /// Per-run summaries, in run order.
    pub runs: Vec<Summary>,
    /// Per-run series, in run order.
    pub series: Vec<Series>,
    /// Aggregates and tests.
    pub aggregate: Aggregate,
    /// Run-averaged attitude NEES per sample time `(t, mean)`, and its band.
    pub nees_series: Vec<(f64, f64)>,
    /// The band of `nees_series`.
    pub nees_band: (f64, f64),
    /// The scenario flown.
    pub scenario: Scenario,
    /// Wall time, s (the shards' sum after a merge); not in `montecarlo.json`, so
    /// that a merged set's files equal one machine's.
    pub wall_s: f64,
}

/// Each run's series trimmed to the latest common start time and the shortest common
/// length, so index `k` is the same time in every run.
pub fn align(series: &[Series]) -> Vec<&[crate::run::Sample]> {
    let start = series
        .iter()
        .filter_map(|s| s.first().map(|x| x.t))
        .fold(f64::MIN, f64::max);
    let trimmed: Vec<&[crate::run::Sample]> = series
        .iter()
        .map(|s| {
            let i = s
                .iter()
                .position(|x| x.t >= start - 1e-9)
                .unwrap_or(s.len());
            &s[i..]
        })
        .collect();
    let len = trimmed.iter().map(|s| s.len()).min().unwrap_or(0);
    trimmed.into_iter().map(|s| &s[..len]).collect()
}

fn percentile(mut v: Vec<f64>, p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    let idx = ((v.len() - 1) as f64 * p).round() as usize;
    v[idx.min(v.len() - 1)]
}

/// The series sampling interval in steps: 1 Hz at the scenario's step.
pub fn sample_every(sc: &Scenario) -> usize {
    ((1.0 / sc.step_s).round() as usize).max(1)
}

/// One run of a set: its index, seed, and what it gave or why it failed.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunOutcome {
    /// Index in the set (0-based).
    pub index: u64,
    /// The run's seed ([`run_seed`] of the master seed and the index).
    pub seed: u64,
    /// The summary and series, or the error.
    pub result: Result<(Summary, Series), String>,
}

/// A failed run, as `montecarlo.json` lists it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    /// Index in the set.
    pub index: u64,
    /// Seed.
    pub seed: u64,
    /// What went wrong.
    pub error: String,
}

/// Fly runs `indices` of the set of `master_seed`, on `threads` threads (all cores
/// when `None`), sampling each run's series every `every` steps. A run that fails is
/// an outcome with its error; the others go on.
pub fn fly_runs(
    sc: &Scenario,
    indices: std::ops::Range<u64>,
    master_seed: u64,
    every: usize,
    threads: Option<usize>,
    progress: bool,
) -> Result<Vec<RunOutcome>, SimError> {
    sc.validate().map_err(SimError::Scenario)?;
    let bar = if progress {
        ProgressBar::new(indices.end - indices.start)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{msg} [{bar:40}] {pos}/{len} runs, {elapsed} elapsed, ETA {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_message(sc.name.clone());
    let fly = || -> Vec<RunOutcome> {
        indices
            .clone()
            .into_par_iter()
            .map(|i| {
                let seed = run_seed(master_seed, i);
                let opts = RunOptions {
                    seed,
                    log: false,
                    series_every: every,
                };
                // The run's own geometry when the scenario disperses it.
                let r = catch_unwind(AssertUnwindSafe(|| {
                    let sc_i = sc.dispersed(seed).map_err(SimError::Scenario)?;
                    run(&sc_i, opts)
                }));
                bar.inc(1);
                let result = match r {
                    Ok(Ok(r)) => Ok((r.summary, r.series)),
                    Ok(Err(e)) => Err(e.to_string()),
                    Err(p) => Err(format!(
                        "panicked: {}",
                        p.downcast_ref::<&str>()
                            .map(|s| (*s).to_string())
                            .or_else(|| p.downcast_ref::<String>().cloned())
                            .unwrap_or_default()
                    )),
                };
                RunOutcome {
                    index: i,
                    seed,
                    result,
                }
            })
            .collect()
    };
    let out = match threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .map_err(|e| SimError::Scenario(format!("--threads {n}: {e}")))?
            .install(fly),
        None => fly(),
    };
    bar.finish();
    Ok(out)
}

/// Run `n` seeds of `sc` on all cores, sampling each run's series every `every` steps.
pub fn monte_carlo(
    sc: &Scenario,
    n: usize,
    master_seed: u64,
    every: usize,
    progress: bool,
) -> Result<MonteCarlo, SimError> {
    monte_carlo_on(sc, n, master_seed, every, None, progress)
}

/// [`monte_carlo`] on `threads` threads (all cores when `None`).
pub fn monte_carlo_on(
    sc: &Scenario,
    n: usize,
    master_seed: u64,
    every: usize,
    threads: Option<usize>,
    progress: bool,
) -> Result<MonteCarlo, SimError> {
    let started = Instant::now();
    let outcomes = fly_runs(sc, 0..n as u64, master_seed, every, threads, progress)?;
    let mut mc = aggregate_outcomes(sc, master_seed, outcomes);
    mc.wall_s = started.elapsed().as_secs_f64();
    Ok(mc)
}

fn aggregate_outcomes(sc: &Scenario, master_seed: u64, outcomes: Vec<RunOutcome>) -> MonteCarlo {
    let mut runs = Vec::with_capacity(outcomes.len());
    let mut series = Vec::with_capacity(outcomes.len());
    let mut failures = Vec::new();
    for o in outcomes {
        match o.result {
            Ok((s, ser)) => {
                runs.push(s);
                series.push(ser);
            }
            Err(error) => failures.push(Failure {
                index: o.index,
                seed: o.seed,
                error,
            }),
        }
    }
    aggregate(sc, master_seed, runs, series, failures)
}

/// Which share of a set a process flies: `index` of `count` (`--shard I/N`, 0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, 0 ≤ index < count.
    pub index: u64,
    /// Shards in the set.
    pub count: u64,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Shard, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("shard `{s}`: expected I/N, e.g. 0/8"))?;
        let parse = |x: &str| {
            x.trim()
                .parse::<u64>()
                .map_err(|e| format!("shard `{s}`: {e}"))
        };
        let (index, count) = (parse(i)?, parse(n)?);
        if count == 0 || index >= count {
            return Err(format!("shard `{s}`: need 0 ≤ I < N"));
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// Its partial result's file name in an output folder, `shard-I-of-N.cbor`.
    pub fn file_name(&self) -> String {
        format!("shard-{}-of-{}.cbor", self.index, self.count)
    }

    /// The run indices of this shard among `runs`: a contiguous block, the blocks of
    /// all shards covering `0..runs` once.
    pub fn indices(&self, runs: u64) -> std::ops::Range<u64> {
        let at = |k: u64| (u128::from(runs) * u128::from(k) / u128::from(self.count)) as u64;
        at(self.index)..at(self.index + 1)
    }
}

/// A shard's partial result (`shard-I-of-N.cbor`): what [`merge`] needs to give the
/// same files as one machine flying every run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Partial {
    /// File format version.
    pub format: u32,
    /// The scenario flown (all shards of a set must agree).
    pub scenario: Scenario,
    /// Master seed.
    pub master_seed: u64,
    /// Runs in the whole set.
    pub runs: u64,
    /// Series sampling interval, steps.
    pub every: usize,
    /// This shard.
    pub shard: Shard,
    /// Its runs, in index order.
    pub outcomes: Vec<RunOutcome>,
    /// Wall time of the shard, s.
    pub wall_s: f64,
}

/// The current [`Partial::format`].
pub const PARTIAL_FORMAT: u32 = 1;

/// Fly one shard of a set.
pub fn run_shard(
    sc: &Scenario,
    runs: u64,
    master_seed: u64,
    shard: Shard,
    threads: Option<usize>,
    progress: bool,
) -> Result<Partial, SimError> {
    let started = Instant::now();
    let every = sample_every(sc);
    let outcomes = fly_runs(
        sc,
        shard.indices(runs),
        master_seed,
        every,
        threads,
        progress,
    )?;
    Ok(Partial {
        format: PARTIAL_FORMAT,
        scenario: sc.clone(),
        master_seed,
        runs,
        every,
        shard,
        outcomes,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

impl Partial {
    /// Its file name in an output folder.
    pub fn file_name(&self) -> String {
        self.shard.file_name()
    }

    /// Write it into `dir`; the path written.
    pub fn write(&self, dir: &std::path::Path) -> std::io::Result<std::path::PathBuf> {
        std::fs::create_dir_all(dir)?;
        let path = dir.join(self.file_name());
        let mut w = std::io::BufWriter::new(std::fs::File::create(&path)?);
        ciborium::into_writer(self, &mut w).map_err(std::io::Error::other)?;
        std::io::Write::flush(&mut w)?;
        Ok(path)
    }

    /// Read one back.
    pub fn read(path: &std::path::Path) -> Result<Partial, String> {
        let f = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let p: Partial = ciborium::from_reader(std::io::BufReader::new(f))
            .map_err(|e| format!("{}: not a Monte Carlo partial result: {e}", path.display()))?;
        if p.format != PARTIAL_FORMAT {
            return Err(format!(
                "{}: format {} (this host-sim reads {PARTIAL_FORMAT})",
                path.display(),
                p.format
            ));
        }
        Ok(p)
    }
}

/// The partial result files among `paths`: files as given, folders searched for
/// `shard-*.cbor`.
pub fn partial_files(paths: &[std::path::PathBuf]) -> Result<Vec<std::path::PathBuf>, String> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let rd = std::fs::read_dir(p).map_err(|e| format!("{}: {e}", p.display()))?;
            let mut found: Vec<_> = rd
                .filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|f| {
                    f.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("shard-") && n.ends_with(".cbor"))
                })
                .collect();
            found.sort();
            out.extend(found);
        } else {
            out.push(p.clone());
        }
    }
    if out.is_empty() {
        return Err("no shard-*.cbor files found".into());
    }
    Ok(out)
}

/// Combine the partial results of one set into the Monte Carlo one machine would
/// have made: every run present once, the same scenario, seed, size and sampling in
/// all of them; otherwise an error naming what is missing or different.
pub fn merge(parts: Vec<Partial>) -> Result<MonteCarlo, String> {
    let Some(first) = parts.first() else {
        return Err("nothing to merge".into());
    };
    let (sc, master_seed, runs, every) = (
        first.scenario.clone(),
        first.master_seed,
        first.runs,
        first.every,
    );
    let mut wall = 0.0;
    let mut slots: Vec<Option<RunOutcome>> = vec![None; runs as usize];
    for p in parts {
        let who = p.file_name();
        if p.scenario != sc || p.master_seed != master_seed || p.runs != runs || p.every != every {
            return Err(format!(
                "{who} belongs to another set (scenario, master seed, runs or sampling differ)"
            ));
        }
        wall += p.wall_s;
        for o in p.outcomes {
            let i = o.index;
            match slots.get_mut(i as usize) {
                Some(slot @ None) => *slot = Some(o),
                Some(Some(_)) => return Err(format!("run {i} is in more than one shard ({who})")),
                None => return Err(format!("{who}: run {i} is outside the set of {runs}")),
            }
        }
    }
    let missing: Vec<usize> = slots
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(i, _)| i)
        .collect();
    if let (Some(a), Some(b)) = (missing.first(), missing.last()) {
        return Err(format!(
            "{} of {runs} runs missing (indices {a}…{b}): a shard was not merged or did not finish",
            missing.len()
        ));
    }
    let outcomes = slots.into_iter().flatten().collect();
    let mut mc = aggregate_outcomes(&sc, master_seed, outcomes);
    mc.wall_s = wall;
    Ok(mc)
}

fn aggregate(
    sc: &Scenario,
    master_seed: u64,
    runs: Vec<Summary>,
    series: Vec<Series>,
    failures: Vec<Failure>,
) -> MonteCarlo {
    let n = runs.len() as f64;
    let mean3 = |f: &dyn Fn(&Summary) -> [f64; 3]| {
        let mut m = [0.0; 3];
        for s in &runs {
            let v = f(s);
            for i in 0..3 {
                m[i] += v[i] / n;
            }
        }
        m
    };
    let rms_mean = mean3(&|s| s.rms_deg);
    let sigma_mean = mean3(&|s| s.sigma_rms_deg);
    let bias_mean = mean3(&|s| s.bias_rms_deg_s);
    let in3 = mean3(&|s| s.in_3sigma);
    let p95 = [0, 1, 2].map(|i| percentile(runs.iter().map(|s| s.rms_deg[i]).collect(), 0.95));

    let NeesOverTime {
        series: nees_series,
        band,
        frac,
        mean: nees_mean,
    } = NeesOverTime::of(sc, &series, n);

    let mut tests = vec![
        // Averaging over time as well as runs only narrows the spread, so the N-run
        // band is a conservative acceptance interval for the grand mean.
        Test {
            name: "attitude NEES, mean over runs and time, in the 95 % band of N runs × 3 dof"
                .into(),
            value: nees_mean,
            band: [band.0, band.1],
            pass: nees_mean >= band.0 && nees_mean <= band.1,
        },
        // Each time's run average falls outside its 95 % band 5 % of the time when the
        // filter is consistent; 10 % allows for the correlation between sample times.
        Test {
            name: "attitude NEES, fraction of sample times inside the band".into(),
            value: frac,
            band: [0.90, 1.0],
            pass: frac >= 0.90,
        },
    ];
    for i in 0..3 {
        tests.push(Test {
            name: format!("errors inside ±3σ, axis {}", ["x", "y", "z"][i]),
            value: in3[i],
            band: [0.97, 1.0],
            pass: in3[i] >= 0.97,
        });
    }
    tests.extend(nis_tests(sc, &runs));
    let pass = tests.iter().all(|t| t.pass) && failures.is_empty();
    let aggregate = Aggregate {
        scenario: sc.name.clone(),
        master_seed,
        runs: runs.len(),
        rms_mean_deg: rms_mean,
        rms_p95_deg: p95,
        sigma_mean_deg: sigma_mean,
        bias_rms_mean_deg_s: bias_mean,
        in_3sigma: in3,
        nees_att_mean: nees_mean,
        nees_time_fraction_inside: frac,
        tests,
        pass,
        failures,
    };
    MonteCarlo {
        runs,
        series,
        aggregate,
        nees_series,
        nees_band: band,
        scenario: sc.clone(),
        wall_s: 0.0,
    }
}

/// The attitude NEES of a set of runs along time and its 95 % band.
struct NeesOverTime {
    /// (t, mean over the runs) at each common sample time from `metrics_from_s`.
    series: Vec<(f64, f64)>,
    /// The band of N runs × 3 dof.
    band: (f64, f64),
    /// Fraction of the sample times inside the band.
    frac: f64,
    /// The mean over runs and time.
    mean: f64,
}

impl NeesOverTime {
    fn of(sc: &Scenario, series: &[Series], n: f64) -> NeesOverTime {
        // Attitude NEES at each common sample time with t ≥ metrics_from_s (runs may
        // initialise at different times, so align on time, not index).
        let aligned = align(series);
        let mut nees_series = Vec::new();
        if let Some(first) = aligned.first() {
            for k in 0..first.len() {
                let t = first[k].t;
                if t < sc.metrics_from_s {
                    continue;
                }
                let m = aligned.iter().map(|s| s[k].nees_att).sum::<f64>() / n;
                nees_series.push((t, m));
            }
        }
        let (lo, hi) = chi2_mean_band(3.0 * n);
        let band = (3.0 * lo, 3.0 * hi);
        let inside = nees_series
            .iter()
            .filter(|(_, m)| *m >= band.0 && *m <= band.1)
            .count();
        let frac = if nees_series.is_empty() {
            f64::NAN
        } else {
            inside as f64 / nees_series.len() as f64
        };
        let nees_mean =
            nees_series.iter().map(|x| x.1).sum::<f64>() / nees_series.len().max(1) as f64;
        NeesOverTime {
            series: nees_series,
            band,
            frac,
            mean: nees_mean,
        }
    }
}

/// The NIS tests, one per sensor that fused anything.
fn nis_tests(sc: &Scenario, runs: &[Summary]) -> Vec<Test> {
    // NIS per sensor: the mean over runs of each run's mean NIS, against its degrees of
    // freedom (3 for the star tracker; 2 for a unit-vector sensor, whose residual has
    // no component along the prediction), within ±15 %.
    let nis = |f: &dyn Fn(&Summary) -> f64| {
        let v: Vec<f64> = runs.iter().map(f).filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            None
        } else {
            Some(v.iter().sum::<f64>() / v.len() as f64)
        }
    };
    let mut tests = Vec::new();
    for (name, dof, value) in [
        ("star", 3.0, nis(&|s| s.nis_mean.star)),
        ("sun1", 2.0, nis(&|s| s.nis_mean.sun1)),
        ("sun2", 2.0, nis(&|s| s.nis_mean.sun2)),
        ("mag", 2.0, nis(&|s| s.nis_mean.mag)),
    ] {
        if let Some(v) = value {
            // Sun sensors told their white noise with the spatial error as consider
            // states are weighted as they are, and tested both ways. Told a white σ
            // that stands for everything (2° for 0.1° of correlated error, or for
            // albedo), they are deliberately de-weighted and their NIS is expected
            // far below 2: only an upper bound applies; the same for a magnetometer
            // the filter is told more than its noise.
            let u = &sc.sun_sensors;
            let sun_deweighted = u.filter_correlated_deg == 0.0
                || u.filter_sigma_deg > u.white_deg
                || u.albedo > 0.0;
            let mag_deweighted = sc.magnetometer.filter_sigma() > sc.magnetometer.noise_t;
            let lo = if (name.starts_with("sun") && sun_deweighted)
                || (name == "mag" && mag_deweighted)
            {
                0.0
            } else {
                0.85 * dof
            };
            tests.push(Test {
                name: format!("NIS mean, {name} ({dof} dof)"),
                value: v,
                band: [lo, 1.15 * dof],
                pass: v >= lo && v <= 1.15 * dof,
            });
        }
    }
    tests
}

/// One row of `montecarlo.csv`: one run.
#[derive(serde::Serialize)]
struct RunLine<'a> {
    seed: u64,
    epoch_utc: &'a str,
    raan_deg: Fixed<6>,
    rms_x_deg: Fixed<6>,
    rms_y_deg: Fixed<6>,
    rms_z_deg: Fixed<6>,
    bias_rms_x_deg_s: Sci<6>,
    bias_rms_y_deg_s: Sci<6>,
    bias_rms_z_deg_s: Sci<6>,
    max_error_deg: Fixed<6>,
    nees_mean: Fixed<4>,
    nis_star: Fixed<4>,
    nis_sun1: Fixed<4>,
    nis_sun2: Fixed<4>,
    nis_mag: Fixed<4>,
    used_star: u32,
    gated_star: u32,
    used_sun1: u32,
    gated_sun1: u32,
    used_sun2: u32,
    gated_sun2: u32,
    used_mag: u32,
    gated_mag: u32,
}

impl<'a> From<&'a Summary> for RunLine<'a> {
    fn from(s: &'a Summary) -> Self {
        let (r, b) = (s.rms_deg, s.bias_rms_deg_s);
        RunLine {
            seed: s.seed,
            epoch_utc: &s.epoch_utc,
            raan_deg: Fixed(s.raan_deg),
            rms_x_deg: Fixed(r[0]),
            rms_y_deg: Fixed(r[1]),
            rms_z_deg: Fixed(r[2]),
            bias_rms_x_deg_s: Sci(b[0]),
            bias_rms_y_deg_s: Sci(b[1]),
            bias_rms_z_deg_s: Sci(b[2]),
            max_error_deg: Fixed(s.max_error_deg),
            nees_mean: Fixed(s.nees_mean),
            nis_star: Fixed(s.nis_mean.star),
            nis_sun1: Fixed(s.nis_mean.sun1),
            nis_sun2: Fixed(s.nis_mean.sun2),
            nis_mag: Fixed(s.nis_mean.mag),
            used_star: s.used.star,
            gated_star: s.gated.star,
            used_sun1: s.used.sun1,
            gated_sun1: s.gated.sun1,
            used_sun2: s.used.sun2,
            gated_sun2: s.gated.sun2,
            used_mag: s.used.mag,
            gated_mag: s.gated.mag,
        }
    }
}

/// Write `montecarlo.csv` and `montecarlo.json` into `dir`.
pub fn write(dir: &std::path::Path, mc: &MonteCarlo) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let lines = mc.runs.iter().map(RunLine::from);
    table::write_all(&dir.join("montecarlo.csv"), None, lines)?;
    let json = serde_json::to_string_pretty(&mc.aggregate).map_err(std::io::Error::other)?;
    std::fs::write(dir.join("montecarlo.json"), json + "\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi2_band_matches_tabulated_quantiles() {
        // χ²(300): 2.5 % and 97.5 % points 253.9 and 349.9 (standard tables).
        let (lo, hi) = chi2_mean_band(300.0);
        assert!(
            (lo * 300.0 - 253.9).abs() < 0.5 && (hi * 300.0 - 349.9).abs() < 0.5,
            "{lo} {hi}"
        );
    }

    #[test]
    fn run_seeds_differ_and_repeat() {
        assert_ne!(run_seed(1, 0), run_seed(1, 1));
        assert_ne!(run_seed(1, 0), run_seed(2, 0));
        assert_eq!(run_seed(7, 3), run_seed(7, 3));
    }
}
