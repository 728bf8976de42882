//! The sensor-noise fragment `host-sim characterize` writes (`config.toml`), read at
//! build time: `build.rs` turns it into the constants of `config.rs`, so the firmware
//! flies the figures the ground measured. Shared with `host-sim`'s tests by path.
//!
//! Accepted: a `[gyro]` table with `arw_deg_sqrt_s` (N, °/√s), `rrw_deg_s_sqrt_s`
//! (K, °/s/√s) and `bias_instability_deg_s` (read and checked; the filter models N and
//! K only), and a `[magnetometer]` table with `noise_t` (T per axis, 1σ); `#` comments.
//! Anything else is refused with its line.

/// The figures a fragment gives; `None` where it is silent (the firmware keeps its
/// datasheet figure).
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub struct Noise {
    /// Angle random walk N, °/√s.
    pub arw_deg_sqrt_s: Option<f64>,
    /// Rate random walk K, °/s/√s.
    pub rrw_deg_s_sqrt_s: Option<f64>,
    /// Bias instability B, °/s (not used by the filter).
    pub bias_instability_deg_s: Option<f64>,
    /// Magnetometer noise per axis, T.
    pub mag_noise_t: Option<f64>,
}

/// Read a fragment; an error names the line and what is wrong with it.
pub fn parse(text: &str) -> Result<Noise, String> {
    let mut noise = Noise::default();
    let mut table = "";
    for (i, raw) in text.lines().enumerate() {
        let n = i + 1;
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        if let Some(t) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            table = match t.trim() {
                "gyro" => "gyro",
                "magnetometer" => "magnetometer",
                other => {
                    return Err(format!(
                        "line {n}: table [{other}] is not gyro or magnetometer"
                    ));
                }
            };
            continue;
        }
        let Some((key, value)) = line.split_once('=') else {
            return Err(format!("line {n}: `{line}` is not `key = value`"));
        };
        let (key, value) = (key.trim(), value.trim());
        let v: f64 = value
            .parse()
            .map_err(|_| format!("line {n}: {table}.{key}: `{value}` is not a number"))?;
        if !(v.is_finite() && v >= 0.0) {
            return Err(format!(
                "line {n}: {table}.{key}: {v} is not a finite figure ≥ 0"
            ));
        }
        let slot = match (table, key) {
            ("gyro", "arw_deg_sqrt_s") => &mut noise.arw_deg_sqrt_s,
            ("gyro", "rrw_deg_s_sqrt_s") => &mut noise.rrw_deg_s_sqrt_s,
            ("gyro", "bias_instability_deg_s") => &mut noise.bias_instability_deg_s,
            ("magnetometer", "noise_t") => &mut noise.mag_noise_t,
            _ => {
                return Err(format!(
                    "line {n}: `{key}` in [{table}] is not a figure the firmware takes"
                ));
            }
        };
        *slot = Some(v);
    }
    if noise.mag_noise_t == Some(0.0) || noise.arw_deg_sqrt_s == Some(0.0) {
        return Err("a noise figure of 0 would make the filter trust the sensor absolutely".into());
    }
    Ok(noise)
}
