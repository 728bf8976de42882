//! `replay`: a whole recording through a new filter in one call, as the flight
//! application offers it (and as `host-sim replay` replays a measurements file).
//!
//! The ticks are the distinct times of the gyro samples, the sun and magnetometer
//! measurements and the star solutions' arrival ticks. Per tick, while the filter runs
//! (initialised, no re-initialisation requested), the tick's gyro sample propagates it
//! and the tick's set is fused: its sun rows, then its magnetometer rows, then its star
//! rows, each in array order — the order the application offers them. Until it runs, a
//! star solution starts it (zero bias), else the set's first two vector rows do (TRIAD).
//! After every tick with an estimate, one estimate row.

use ekf_core::{Measurement, Mekf, VectorMeasurement};

use crate::arrays::{
    EstimateColumns, GyroRows, ReportColumns, STARTED, StarRows, UNUSED, VectorRows,
};
use crate::errors::{filter_error, input_error};
use crate::filter::History;

/// What a replay gives back.
#[derive(Debug, Default)]
pub(crate) struct Replayed {
    pub estimates: EstimateColumns,
    pub reports: ReportColumns,
    /// Gyro samples the filter refused, and those before it started.
    pub gyro_refused: usize,
    pub gyro_before_start: usize,
}

fn check_sorted(name: &str, t: &[u64]) -> Result<(), String> {
    match t.windows(2).position(|w| w[1] < w[0]) {
        Some(i) => Err(format!(
            "{name}: row {} ({} µs) is before the row before it ({} µs)",
            i + 1,
            t[i + 1],
            t[i]
        )),
        None => Ok(()),
    }
}

/// The sorted distinct tick times.
fn ticks(gyro: &GyroRows, suns: &VectorRows, mags: &VectorRows, stars: &StarRows) -> Vec<u64> {
    let mut t: Vec<u64> = gyro
        .t_us
        .iter()
        .chain(&suns.t_us)
        .chain(&mags.t_us)
        .chain(&stars.tick_us)
        .copied()
        .collect();
    t.sort_unstable();
    t.dedup();
    t
}

/// Rows `from..` of `times` at `tick`: advances `from` past them.
fn take_at(times: &[u64], from: &mut usize, tick: u64) -> core::ops::Range<usize> {
    let start = *from;
    while *from < times.len() && times[*from] == tick {
        *from += 1;
    }
    start..*from
}

/// Start the filter from `set` if it can: a star solution, else the first two vector
/// measurements. The report gets every member's part in it.
fn try_start(f: &mut History, tick: u64, set: &[Measurement], out: &mut ReportColumns) -> bool {
    let star = set.iter().position(|m| matches!(m, Measurement::Star(_)));
    let vectors: Vec<(usize, VectorMeasurement)> = set
        .iter()
        .enumerate()
        .filter_map(|(i, m)| match m {
            Measurement::Vector(v) => Some((i, *v)),
            _ => None,
        })
        .collect();
    let used: Vec<usize> = match star {
        Some(i) => match set[i] {
            Measurement::Star(s) if f.init_from_star(&s, [0.0; 3]).is_ok() => vec![i],
            _ => Vec::new(),
        },
        None if vectors.len() >= 2 => {
            let two = [vectors[0].1, vectors[1].1];
            if f.init_from_vectors(&two, [0.0; 3]).is_ok() {
                vec![vectors[0].0, vectors[1].0]
            } else {
                Vec::new()
            }
        }
        None => Vec::new(),
    };
    for (i, m) in set.iter().enumerate() {
        let outcome = if used.contains(&i) { STARTED } else { UNUSED };
        out.push_outside(tick, m, outcome);
    }
    !used.is_empty()
}

/// The replay of the module comment.
pub(crate) fn replay(
    f: &mut Mekf<128>,
    gyro: &GyroRows,
    suns: &VectorRows,
    mags: &VectorRows,
    stars: &StarRows,
) -> pyo3::PyResult<Replayed> {
    let sorted = check_sorted("gyro", &gyro.t_us)
        .and_then(|()| check_sorted("suns", &suns.t_us))
        .and_then(|()| check_sorted("mags", &mags.t_us))
        .and_then(|()| check_sorted("stars.tick_us", &stars.tick_us));
    sorted.map_err(input_error)?;
    let mut out = Replayed::default();
    let (mut ig, mut is, mut im, mut ist) = (0, 0, 0, 0);
    let mut set: Vec<Measurement> = Vec::with_capacity(ekf_core::MAX_SET);
    for tick in ticks(gyro, suns, mags, stars) {
        let running = f.is_initialised() && !f.reinit_requested();
        let samples = take_at(&gyro.t_us, &mut ig, tick);
        if samples.len() > 1 {
            return Err(input_error(format!("gyro: two samples at {tick} µs")));
        }
        for k in samples {
            if !running {
                out.gyro_before_start += 1;
            } else if f.propagate(gyro.rate[k], tick).is_err() {
                out.gyro_refused += 1;
            }
        }
        set.clear();
        set.extend(take_at(&suns.t_us, &mut is, tick).map(|k| Measurement::Vector(suns.get(k))));
        set.extend(take_at(&mags.t_us, &mut im, tick).map(|k| Measurement::Vector(mags.get(k))));
        set.extend(
            take_at(&stars.tick_us, &mut ist, tick).map(|k| Measurement::Star(stars.get(k))),
        );
        if set.len() > ekf_core::MAX_SET {
            return Err(input_error(format!(
                "{} measurements at {tick} µs, the filter takes {} in one set",
                set.len(),
                ekf_core::MAX_SET
            )));
        }
        if set.is_empty() {
        } else if running {
            let report = f.update(&set).map_err(|e| filter_error(&e))?;
            for (m, s) in set.iter().zip(report.statuses()) {
                out.reports.push_status(tick, m, s);
            }
        } else {
            try_start(f, tick, &set, &mut out.reports);
        }
        if let Some(e) = f.estimate() {
            out.estimates.push(tick, &e);
        }
    }
    Ok(out)
}
