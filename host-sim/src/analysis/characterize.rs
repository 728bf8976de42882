//! `characterize`: a gyro or magnetometer log in, its noise figures out — the terminal
//! table, `characterization.json`, `adev.csv`, `adev.png` (gyro) and `config.toml`, a
//! fragment `run --config` reads.
//!
//! Log formats: CSV, one sample per line, `t, x, y, z` — time in seconds and the three
//! sensor axes — with `#` lines and one header line (any line whose first field is
//! not a number) ignored; or an ADIS16405 burst capture ([`read_adis_capture`]). Units are given on the command line (`--units`); the
//! sample interval is `1/--rate-hz` or, without it, the median step of the time column.

use std::path::Path;

use crate::analysis::allan::{AdevPoint, AxisStats, NoiseTerms, axis_stats, fit, overlapping_adev};

/// What the log holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Angular rate.
    Gyro,
    /// Magnetic field.
    Mag,
}

/// A log read into SI units (rad/s or T).
#[derive(Debug, Clone)]
pub struct Log {
    /// Time tags, s.
    pub t: Vec<f64>,
    /// Samples per axis.
    pub axes: [Vec<f64>; 3],
}

/// The scale from a unit name to SI: rad/s for a gyro, T for a magnetometer.
pub fn unit_scale(kind: Kind, unit: &str) -> Result<f64, String> {
    let u = unit.to_ascii_lowercase();
    match (kind, u.as_str()) {
        (Kind::Gyro, "rad/s") => Ok(1.0),
        (Kind::Gyro, "deg/s") => Ok(std::f64::consts::PI / 180.0),
        (Kind::Mag, "t") => Ok(1.0),
        (Kind::Mag, "ut") => Ok(1e-6),
        (Kind::Mag, "nt") => Ok(1e-9),
        (Kind::Mag, "gauss") => Ok(1e-4),
        (Kind::Mag, "mgauss") => Ok(1e-7),
        (Kind::Gyro, _) => Err(format!("gyro units: rad/s or deg/s, not `{unit}`")),
        (Kind::Mag, _) => Err(format!(
            "magnetometer units: T, uT, nT, gauss or mgauss, not `{unit}`"
        )),
    }
}

/// The data lines of a log, read as CSV: `(line number, trimmed fields)`, blank and
/// `#` lines skipped, and the first remaining line too when its first field is not a
/// number (a header). Rows may differ in their number of fields: each reader says
/// what it expected.
fn data_lines(path: &Path) -> Result<Vec<(u64, csv::StringRecord)>, String> {
    let reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let mut out = Vec::new();
    for rec in reader.into_records() {
        let rec = rec.map_err(|e| crate::table::error(path, &e))?;
        let n = rec.position().map_or(0, csv::Position::line);
        let header = out.is_empty() && rec.get(0).is_none_or(|f| f.parse::<f64>().is_err());
        if !header {
            out.push((n, rec));
        }
    }
    Ok(out)
}

/// `t` must follow the log's last time tag.
fn check_rising(log: &Log, t: f64, here: &str) -> Result<(), String> {
    match log.t.last() {
        Some(last) if t <= *last => {
            Err(format!("{here}: field `t`: {t} s does not follow {last} s"))
        }
        _ => Ok(()),
    }
}

/// Read a log, every sample times `scale`. A malformed line is an error naming the
/// file, the line and the field.
pub fn read_log(path: &Path, scale: f64) -> Result<Log, String> {
    let mut log = Log {
        t: Vec::new(),
        axes: [Vec::new(), Vec::new(), Vec::new()],
    };
    for (n, f) in data_lines(path)? {
        let at = |k: usize, name: &str| -> Result<f64, String> {
            let s = f.get(k).ok_or_else(|| {
                format!(
                    "{}:{}: no `{name}` field ({} fields, 4 expected)",
                    path.display(),
                    n,
                    f.len()
                )
            })?;
            let v: f64 = s.parse().map_err(|_| {
                format!(
                    "{}:{}: field `{name}`: `{s}` is not a number",
                    path.display(),
                    n
                )
            })?;
            if !v.is_finite() {
                return Err(format!(
                    "{}:{}: field `{name}` is not finite",
                    path.display(),
                    n
                ));
            }
            Ok(v)
        };
        let t = at(0, "t")?;
        check_rising(&log, t, &format!("{}:{n}", path.display()))?;
        log.t.push(t);
        for (k, name) in ["x", "y", "z"].iter().enumerate() {
            let v = at(k + 1, name)?;
            log.axes[k].push(v * scale);
        }
    }
    if log.t.len() < 2 {
        return Err(format!("{}: fewer than two samples", path.display()));
    }
    Ok(log)
}

/// Read an ADIS16405 burst capture: one burst per line, `t, hex` — the time in
/// seconds and the 24 bytes the part returned after the burst command (12 big-endian
/// words: SUPPLY_OUT, X/Y/ZGYRO_OUT, X/Y/ZACCL_OUT, X/Y/ZMAGN_OUT, TEMP_OUT, AUX_ADC)
/// as 48 hex digits — decoded by the flight driver's `decode_burst` at the gyro
/// `range` (°/s: 75, 150 or 300, as SENS_AVG was set). The gyro (rad/s) or the
/// magnetometer (T) words are kept. A burst without ND on every word is stale and
/// counted, not used; a line that is not a time and 48 hex digits is an error.
pub fn read_adis_capture(
    path: &Path,
    range_deg_s: f64,
    kind: Kind,
) -> Result<(Log, usize), String> {
    use sensor_drivers::adis16405::{GyroRange, decode_burst};
    let range = [
        (75.0, GyroRange::Dps75),
        (150.0, GyroRange::Dps150),
        (300.0, GyroRange::Dps300),
    ]
    .into_iter()
    .find(|(r, _)| *r == range_deg_s)
    .map(|(_, g)| g)
    .ok_or_else(|| {
        format!("--adis-capture: the gyro range is 75, 150 or 300 °/s, not {range_deg_s}")
    })?;
    let mut log = Log {
        t: Vec::new(),
        axes: [Vec::new(), Vec::new(), Vec::new()],
    };
    let mut stale = 0;
    for (n, f) in data_lines(path)? {
        let here = format!("{}:{n}", path.display());
        if f.len() != 2 {
            return Err(format!(
                "{here}: {} fields, 2 expected (t, burst hex)",
                f.len()
            ));
        }
        let t: f64 = f[0]
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| format!("{here}: field `t`: `{}` is not a number", &f[0]))?;
        let hex = f[1].as_bytes().to_vec();
        if hex.len() != 48 {
            return Err(format!(
                "{here}: field `burst`: {} hex digits, 48 expected",
                hex.len()
            ));
        }
        let mut words = [0u16; 12];
        for (k, w) in words.iter_mut().enumerate() {
            let digits = std::str::from_utf8(&hex[4 * k..4 * k + 4]).unwrap_or("");
            *w = u16::from_str_radix(digits, 16)
                .map_err(|_| format!("{here}: field `burst`: `{digits}` is not hex"))?;
        }
        let s = decode_burst(&words, range);
        if !s.new_data {
            stale += 1;
            continue;
        }
        check_rising(&log, t, &here)?;
        log.t.push(t);
        let v = match kind {
            Kind::Gyro => s.gyro_rad_s,
            Kind::Mag => s.mag_t,
        };
        for k in 0..3 {
            log.axes[k].push(f64::from(v[k]));
        }
    }
    if log.t.len() < 2 {
        return Err(format!("{}: fewer than two fresh bursts", path.display()));
    }
    Ok((log, stale))
}

/// The median time step, s.
pub fn median_step(t: &[f64]) -> f64 {
    let mut d: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

/// A gyro's figures per axis.
#[derive(Debug, Clone, serde::Serialize)]
pub struct GyroReport {
    /// Sample interval used, s.
    pub tau0_s: f64,
    /// Samples per axis.
    pub samples: usize,
    /// Mean rate per axis (the bias over the log), rad/s.
    pub mean_rad_s: [f64; 3],
    /// The fitted terms per axis, SI (rad/s·√s, rad/s, rad/s/√s, rad).
    pub terms: [NoiseTerms; 3],
    /// The Allan deviation per axis, rad/s.
    #[serde(skip)]
    pub adev: [Vec<AdevPoint>; 3],
}

/// Characterise a gyro log.
pub fn gyro(log: &Log, tau0_s: f64) -> GyroReport {
    let adev: [Vec<AdevPoint>; 3] =
        core::array::from_fn(|k| overlapping_adev(&log.axes[k], tau0_s));
    GyroReport {
        tau0_s,
        samples: log.t.len(),
        mean_rad_s: core::array::from_fn(|k| log.axes[k].iter().sum::<f64>() / log.t.len() as f64),
        terms: core::array::from_fn(|k| fit(&adev[k])),
        adev,
    }
}

impl GyroReport {
    /// The figures the simulator's `[gyro]` table takes: the mean of the three axes,
    /// in its units (°/√s, °/s/√s, °/s).
    pub fn toml(&self) -> String {
        let deg = 180.0 / std::f64::consts::PI;
        let mean = |f: &dyn Fn(&NoiseTerms) -> f64| self.terms.iter().map(f).sum::<f64>() / 3.0;
        let mut s = String::from(
            "# From `host-sim characterize` (overlapping Allan deviation, IEEE Std 952):\n\
             # the mean of the three axes. Use with `run --config`.\n[gyro]\n",
        );
        s += &format!("arw_deg_sqrt_s = {:.6}\n", mean(&|t| t.arw) * deg);
        s += &format!("rrw_deg_s_sqrt_s = {:.3e}\n", mean(&|t| t.rrw) * deg);
        // The curve's minimum is B only if N and K alone do not explain it: their own
        // minimum is √(2NK/√3); the simulator's bias instability is a process of its
        // own, added to the random walks.
        let excess: Vec<Option<f64>> = self
            .terms
            .iter()
            .zip(&self.adev)
            .map(|(t, pts)| {
                let b = t.bias_instability?;
                let floor = (2.0 * t.arw * t.rrw / 3f64.sqrt()).sqrt();
                let at = pts
                    .iter()
                    .find(|p| Some(p.tau_s) == t.bias_instability_tau_s)?;
                (b * crate::analysis::allan::B_FACTOR.sqrt() > floor * (1.0 + 3.0 * at.rel_err))
                    .then_some(b)
            })
            .collect();
        let read: Vec<f64> = self
            .terms
            .iter()
            .filter_map(|t| t.bias_instability)
            .collect();
        if excess.iter().all(Option::is_some) {
            s += &format!(
                "# Bias instability read at the Allan deviation's minimum (0.664 B).\nbias_instability_deg_s = {:.6}\n",
                excess.iter().flatten().sum::<f64>() / 3.0 * deg
            );
        } else if read.len() == 3 {
            s += &format!(
                "# The Allan deviation's minimum ({:.6} °/s as 0.664 B) is where N and K cross:\n# no bias instability beyond them (bias_instability_deg_s left at 0).\n",
                read.iter().sum::<f64>() / 3.0 * deg
            );
        } else {
            s += "# Bias instability: the Allan deviation has no minimum inside the log (too short).\n";
        }
        s
    }

    /// The terminal table, in °/√s, °/h, °/s/√s.
    pub fn table(&self) -> String {
        let deg = 180.0 / std::f64::consts::PI;
        let mut s = format!(
            "{} samples, τ₀ = {:.6} s\naxis  mean °/s    N °/√s     B °/s (°/h)          K °/s/√s    Q °\n",
            self.samples, self.tau0_s
        );
        for (k, t) in self.terms.iter().enumerate() {
            let b = t.bias_instability.map_or("—".to_string(), |b| {
                format!("{:.6} ({:.2})", b * deg, b * deg * 3600.0)
            });
            s += &format!(
                "{}     {:+.5}   {:.6}   {:<20} {:.3e}   {:.2e}\n",
                ["x", "y", "z"][k],
                self.mean_rad_s[k] * deg,
                t.arw * deg,
                b,
                t.rrw * deg,
                t.quantization * deg
            );
        }
        s
    }

    /// `adev.csv`: τ and per axis the deviation, its 1σ relative interval and the
    /// fitted curve, °/s.
    pub fn csv(&self) -> String {
        let deg = 180.0 / std::f64::consts::PI;
        let mut s = String::from(
            "# adev.csv: overlapping Allan deviation, °/s; rel: 1σ relative interval; fit: the fitted Q/N/B/K curve\n\
             tau_s,x,x_rel,x_fit,y,y_rel,y_fit,z,z_rel,z_fit\n",
        );
        for i in 0..self.adev[0].len() {
            let tau = self.adev[0][i].tau_s;
            s += &format!("{tau}");
            for k in 0..3 {
                let p = self.adev[k][i];
                s += &format!(
                    ",{:.6e},{:.4},{:.6e}",
                    p.adev * deg,
                    p.rel_err,
                    self.terms[k].adev(tau) * deg
                );
            }
            s += "\n";
        }
        s
    }
}

/// A magnetometer's figures (thesis §III.C.3): mean, standard deviation and a
/// 20-bin histogram per axis, T.
pub fn mag(log: &Log) -> [AxisStats; 3] {
    core::array::from_fn(|k| axis_stats(&log.axes[k], 20))
}

/// The `[magnetometer]` fragment: the noise the simulator takes (the mean of the
/// axes' σ), T.
pub fn mag_toml(stats: &[AxisStats; 3]) -> String {
    let s = stats.iter().map(|a| a.std).sum::<f64>() / 3.0;
    format!(
        "# From `host-sim characterize --kind mag`: the mean of the three axes' σ.\n[magnetometer]\nnoise_t = {s:.4e}\n"
    )
}

/// Draw `adev.png`: the three axes' deviations with their intervals and the fitted
/// slopes, log–log.
pub fn plot(path: &Path, r: &GyroReport) -> Result<(), Box<dyn std::error::Error>> {
    let deg = 180.0 / std::f64::consts::PI;
    let sets: Vec<crate::files::plots::ErrorPoints> = (0..3)
        .map(|k| {
            (
                format!("{} axis", ["x", "y", "z"][k]),
                r.adev[k]
                    .iter()
                    .map(|p| (p.tau_s, p.adev * deg, p.rel_err))
                    .collect(),
            )
        })
        .collect();
    let fits: Vec<(String, Vec<(f64, f64)>)> = (0..3)
        .map(|k| {
            let t = r.terms[k];
            (
                format!(
                    "{} fit: N {:.4} °/√s, K {:.2e} °/s/√s",
                    ["x", "y", "z"][k],
                    t.arw * deg,
                    t.rrw * deg
                ),
                r.adev[k]
                    .iter()
                    .map(|p| (p.tau_s, t.adev(p.tau_s) * deg))
                    .collect(),
            )
        })
        .collect();
    crate::files::plots::loglog(path, "Allan deviation", "τ, s", "σ(τ), °/s", &sets, &fits)
}
