//! `Config`: the filter's configuration from a dict in datasheet units (the keys of
//! bindings/python/README.md, "Configuration"), from the simulator's scenario TOML, or
//! the thesis's sensor set; validated by ekf-core, each refusal naming its key.

use ekf_core::config::{Arw, CorrelatedFigures, Rrw, VectorNoise, VectorSensorFigures};
use ekf_core::{
    ConfigError, DatasheetFigures, FilterConfig, GyroCalibrationConfig, MAX_VECTOR_SENSORS,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::config_error;
use crate::filter::History;

/// A validated filter configuration.
#[pyclass(module = "mekf._mekf", frozen)]
#[derive(Clone, Debug)]
pub struct Config {
    pub(crate) figures: DatasheetFigures,
    pub(crate) cfg: FilterConfig,
}

/// A dict being read: every key taken is remembered, so that a key nobody takes is
/// refused by name.
struct Section<'py> {
    dict: Bound<'py, PyDict>,
    path: String,
    taken: Vec<&'static str>,
}

impl<'py> Section<'py> {
    fn of(value: &Bound<'py, PyAny>, path: &str) -> PyResult<Section<'py>> {
        let dict = value
            .cast::<PyDict>()
            .map_err(|_| config_error(path, format!("{path}: expected a dict")))?
            .clone();
        Ok(Section {
            dict,
            path: path.to_string(),
            taken: Vec::new(),
        })
    }

    fn key(&self, k: &str) -> String {
        if self.path.is_empty() {
            k.to_string()
        } else {
            format!("{}.{k}", self.path)
        }
    }

    fn get(&mut self, k: &'static str) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.taken.push(k);
        Ok(self.dict.get_item(k)?.filter(|v| !v.is_none()))
    }

    fn num_or(&mut self, k: &'static str, default: Option<f32>) -> PyResult<f32> {
        let key = self.key(k);
        match self.get(k)? {
            Some(v) => v
                .extract::<f64>()
                .map(|x| x as f32)
                .map_err(|_| config_error(&key, format!("{key}: expected a number"))),
            None => default.ok_or_else(|| config_error(&key, format!("{key}: missing"))),
        }
    }

    fn num(&mut self, k: &'static str) -> PyResult<f32> {
        self.num_or(k, None)
    }

    fn vec3(&mut self, k: &'static str) -> PyResult<[f32; 3]> {
        let key = self.key(k);
        let v = self
            .get(k)?
            .ok_or_else(|| config_error(&key, format!("{key}: missing")))?;
        v.extract::<[f64; 3]>()
            .map(|a| a.map(|x| x as f32))
            .map_err(|_| config_error(&key, format!("{key}: expected three numbers")))
    }

    /// A 3×3 rotation, rows first; the identity when absent.
    fn dcm(&mut self, k: &'static str) -> PyResult<[[f32; 3]; 3]> {
        let key = self.key(k);
        match self.get(k)? {
            None => Ok([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
            Some(v) => v
                .extract::<[[f64; 3]; 3]>()
                .map(|m| m.map(|r| r.map(|x| x as f32)))
                .map_err(|_| config_error(&key, format!("{key}: expected a 3×3 matrix"))),
        }
    }

    /// Refuse any key not taken.
    fn done(self) -> PyResult<()> {
        for k in self.dict.keys() {
            let name: String = k.str()?.extract()?;
            if !self.taken.iter().any(|t| *t == name) {
                let key = self.key(&name);
                return Err(config_error(
                    &key,
                    format!("{key}: unknown key; known: {}", self.taken.join(", ")),
                ));
            }
        }
        Ok(())
    }
}

fn gyro_section(s: &mut Section<'_>) -> PyResult<(Arw, Rrw, f32, f32, f32)> {
    let arw = match s.get("arw_deg_sqrt_h")? {
        Some(_) => Arw::DegPerSqrtHour(s.num("arw_deg_sqrt_h")?),
        None => Arw::DegPerSqrtSecond(s.num("arw_deg_sqrt_s")?),
    };
    let rrw = match s.get("rrw_deg_h_sqrt_h")? {
        Some(_) => Rrw::DegPerHourPerSqrtHour(s.num("rrw_deg_h_sqrt_h")?),
        None => Rrw::DegPerSecondPerSqrtSecond(s.num("rrw_deg_s_sqrt_s")?),
    };
    let bias = s.num("initial_bias_deg_s")?;
    let range = s.num("range_deg_s")?;
    let rate = s.num("rate_hz")?;
    Ok((arw, rrw, bias, range, rate))
}

fn vector_sensor(v: &Bound<'_, PyAny>, path: &str) -> PyResult<VectorSensorFigures> {
    let mut s = Section::of(v, path)?;
    let dcm = s.dcm("dcm_body_to_sensor")?;
    let noise = match s.get("field_noise")? {
        Some(_) => VectorNoise::FieldRms {
            noise: s.num("field_noise")?,
            magnitude: s.num("field_magnitude")?,
        },
        None => VectorNoise::DegRms(s.num("noise_deg_rms")?),
    };
    let deg = s.num_or("correlated_deg_rms", Some(0.0))?;
    let tau = s.num_or("correlated_tau_s", Some(0.0))?;
    s.done()?;
    Ok(VectorSensorFigures {
        dcm_body_to_sensor: dcm,
        noise,
        correlated: (deg != 0.0).then_some(CorrelatedFigures {
            deg_rms: deg,
            tau_s: tau,
        }),
    })
}

fn vector_sensors(
    list: Option<Bound<'_, PyAny>>,
) -> PyResult<[Option<VectorSensorFigures>; MAX_VECTOR_SENSORS]> {
    let mut out = [None; MAX_VECTOR_SENSORS];
    let Some(list) = list else { return Ok(out) };
    let list = list.cast::<PyList>().map_err(|_| {
        config_error(
            "vector_sensors",
            "vector_sensors: expected a list (None for an empty slot)",
        )
    })?;
    if list.len() > MAX_VECTOR_SENSORS {
        return Err(config_error(
            "vector_sensors",
            format!(
                "vector_sensors: {} slots, the filter has {MAX_VECTOR_SENSORS}",
                list.len()
            ),
        ));
    }
    for (i, v) in list.iter().enumerate() {
        if !v.is_none() {
            out[i] = Some(vector_sensor(&v, &format!("vector_sensors[{i}]"))?);
        }
    }
    Ok(out)
}

fn gyro_calibration(v: Option<Bound<'_, PyAny>>) -> PyResult<Option<GyroCalibrationConfig>> {
    let Some(v) = v else { return Ok(None) };
    let mut s = Section::of(&v, "gyro_calibration")?;
    let scale_sigma = s.num("scale_sigma")?;
    let misalignment_sigma_rad = s.num("misalignment_sigma_rad")?;
    let consider = match s.get("consider")? {
        Some(c) => c.extract::<bool>().map_err(|_| {
            config_error(
                "gyro_calibration.consider",
                "gyro_calibration.consider: expected a bool",
            )
        })?,
        None => false,
    };
    s.done()?;
    Ok(Some(GyroCalibrationConfig {
        scale_sigma,
        misalignment_sigma_rad,
        consider,
    }))
}

/// The configuration of a dict in the README's keys.
fn from_dict(d: &Bound<'_, PyAny>) -> PyResult<Config> {
    let mut top = Section::of(d, "")?;
    let gyro = top
        .get("gyro")?
        .ok_or_else(|| config_error("gyro", "gyro: missing"))?;
    let mut g = Section::of(&gyro, "gyro")?;
    let (arw, rrw, bias, range, rate) = gyro_section(&mut g)?;
    g.done()?;
    let star = top
        .get("star_tracker")?
        .ok_or_else(|| config_error("star_tracker", "star_tracker: missing"))?;
    let mut st = Section::of(&star, "star_tracker")?;
    let star_sigma = st.vec3("arcsec_3sigma")?;
    let star_dcm = st.dcm("dcm_body_to_tracker")?;
    st.done()?;
    let figures = DatasheetFigures {
        gyro_arw: arw,
        gyro_rrw: rrw,
        gyro_initial_bias_deg_s: bias,
        gyro_range_deg_s: range,
        gyro_rate_hz: rate,
        star_arcsec_3sigma: star_sigma,
        star_dcm_body_to_tracker: star_dcm,
        vector_sensors: vector_sensors(top.get("vector_sensors")?)?,
        initial_attitude_deg: top.num_or("initial_attitude_deg", Some(5.0))?,
    };
    let mut cfg = FilterConfig::from_datasheet(&figures);
    cfg.gate_probability = top.num_or("gate_probability", Some(cfg.gate_probability))?;
    cfg.max_latency_s = top.num_or("max_latency_s", Some(cfg.max_latency_s))?;
    cfg.gyro_calibration = gyro_calibration(top.get("gyro_calibration")?)?;
    top.done()?;
    Config::checked(figures, cfg)
}

/// The key a configuration error is about.
fn field_of(e: &ConfigError, f: &DatasheetFigures) -> String {
    let slot_key = |slot: u8, leaf: &str| format!("vector_sensors[{slot}].{leaf}");
    match e {
        ConfigError::GyroNoise => "gyro.arw_deg_sqrt_s".into(),
        ConfigError::StarSigma => "star_tracker.arcsec_3sigma".into(),
        ConfigError::StarMounting => "star_tracker.dcm_body_to_tracker".into(),
        ConfigError::VectorSigma { slot } => {
            let field = f
                .vector_sensors
                .get(usize::from(*slot))
                .and_then(|v| v.as_ref())
                .is_some_and(|v| matches!(v.noise, VectorNoise::FieldRms { .. }));
            slot_key(
                *slot,
                if field {
                    "field_noise"
                } else {
                    "noise_deg_rms"
                },
            )
        }
        ConfigError::Mounting { slot } => slot_key(*slot, "dcm_body_to_sensor"),
        ConfigError::Correlated { slot } => slot_key(*slot, "correlated_deg_rms"),
        ConfigError::TooManyCorrelated => "vector_sensors".into(),
        ConfigError::InitialSigma => "initial_attitude_deg".into(),
        ConfigError::Gate => "gate_probability".into(),
        ConfigError::Limits => "gyro.range_deg_s".into(),
        ConfigError::HistoryTooShort { .. } => "max_latency_s".into(),
        ConfigError::GyroCalibration => "gyro_calibration".into(),
        _ => String::new(),
    }
}

/// An f32 as the f64 of its shortest decimal form (0.028, not 0.02800000086426735),
/// so that a dict printed or saved reads as the datasheet figure it came from.
fn num(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(f64::from(x))
}

fn flat_dcm(m: &[[f32; 3]; 3]) -> [[f64; 3]; 3] {
    m.map(|r| r.map(num))
}

impl Config {
    /// `cfg` if ekf-core accepts it (with the gyro history the Python filter keeps).
    pub(crate) fn checked(figures: DatasheetFigures, cfg: FilterConfig) -> PyResult<Config> {
        match History::with_history(cfg) {
            Ok(_) => Ok(Config { figures, cfg }),
            Err(e) => {
                let field = field_of(&e, &figures);
                Err(config_error(&field, format!("{field}: {e}")))
            }
        }
    }

    fn vector_dict<'py>(py: Python<'py>, v: &VectorSensorFigures) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("dcm_body_to_sensor", flat_dcm(&v.dcm_body_to_sensor))?;
        match v.noise {
            VectorNoise::DegRms(x) => d.set_item("noise_deg_rms", num(x))?,
            VectorNoise::FieldRms { noise, magnitude } => {
                d.set_item("field_noise", num(noise))?;
                d.set_item("field_magnitude", num(magnitude))?;
            }
        }
        if let Some(c) = v.correlated {
            d.set_item("correlated_deg_rms", num(c.deg_rms))?;
            d.set_item("correlated_tau_s", num(c.tau_s))?;
        }
        Ok(d)
    }

    fn gyro_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let f = &self.figures;
        let g = PyDict::new(py);
        match f.gyro_arw {
            Arw::DegPerSqrtHour(x) => g.set_item("arw_deg_sqrt_h", num(x))?,
            Arw::DegPerSqrtSecond(x) => g.set_item("arw_deg_sqrt_s", num(x))?,
        }
        match f.gyro_rrw {
            Rrw::DegPerHourPerSqrtHour(x) => g.set_item("rrw_deg_h_sqrt_h", num(x))?,
            Rrw::DegPerSecondPerSqrtSecond(x) => g.set_item("rrw_deg_s_sqrt_s", num(x))?,
        }
        g.set_item("initial_bias_deg_s", num(f.gyro_initial_bias_deg_s))?;
        g.set_item("range_deg_s", num(f.gyro_range_deg_s))?;
        g.set_item("rate_hz", num(f.gyro_rate_hz))?;
        Ok(g)
    }
}

#[pymethods]
impl Config {
    /// From a dict in datasheet units (README, "Configuration").
    #[new]
    fn new(d: &Bound<'_, PyAny>) -> PyResult<Config> {
        from_dict(d)
    }

    /// The thesis's sensor set: ADIS16405 gyro, 1 Hz star tracker, two sun sensors and
    /// the magnetometer.
    #[staticmethod]
    fn thesis() -> PyResult<Config> {
        let figures = DatasheetFigures::thesis();
        Config::checked(figures, FilterConfig::from_datasheet(&figures))
    }

    /// The filter configuration the simulator flies for a scenario: a built-in name
    /// (`thesis-4`, `realistic`, …) or the path of a scenario TOML file.
    #[staticmethod]
    fn from_scenario(name_or_path: &str) -> PyResult<Config> {
        let sc = crate::sim::scenario(name_or_path)?;
        Config::checked(
            host_sim::spacecraft::onboard::datasheet_figures(&sc),
            host_sim::spacecraft::onboard::filter_config(&sc),
        )
    }

    /// The configuration as a dict in the keys `Config(dict)` takes.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let f = &self.figures;
        let d = PyDict::new(py);
        d.set_item("gyro", self.gyro_dict(py)?)?;
        let st = PyDict::new(py);
        st.set_item("arcsec_3sigma", f.star_arcsec_3sigma.map(num))?;
        st.set_item("dcm_body_to_tracker", flat_dcm(&f.star_dcm_body_to_tracker))?;
        d.set_item("star_tracker", st)?;
        let list = PyList::empty(py);
        for v in &f.vector_sensors {
            match v {
                Some(v) => list.append(Config::vector_dict(py, v)?)?,
                None => list.append(py.None())?,
            }
        }
        d.set_item("vector_sensors", list)?;
        d.set_item("initial_attitude_deg", num(f.initial_attitude_deg))?;
        d.set_item("gate_probability", num(self.cfg.gate_probability))?;
        d.set_item("max_latency_s", num(self.cfg.max_latency_s))?;
        if let Some(c) = self.cfg.gyro_calibration {
            let g = PyDict::new(py);
            g.set_item("scale_sigma", num(c.scale_sigma))?;
            g.set_item("misalignment_sigma_rad", num(c.misalignment_sigma_rad))?;
            g.set_item("consider", c.consider)?;
            d.set_item("gyro_calibration", g)?;
        }
        Ok(d)
    }

    /// Gyro sample period, s.
    #[getter]
    fn gyro_period_s(&self) -> f32 {
        self.cfg.gyro_period_s
    }

    /// Star tracker 1σ about its x, y, z axes, rad.
    #[getter]
    fn star_sigma_rad(&self) -> [f32; 3] {
        self.cfg.star.sigma_rad
    }

    /// Gyro angle random walk σv, rad/√s, and rate random walk σu, rad/s/√s.
    #[getter]
    fn gyro_noise_si(&self) -> (f32, f32) {
        (self.cfg.gyro.arw_rad_sqrt_s, self.cfg.gyro.rrw_rad_s_sqrt_s)
    }

    fn __repr__(&self) -> String {
        format!("Config({:?})", self.figures)
    }
}
