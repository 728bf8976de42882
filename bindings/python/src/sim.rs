//! The simulator's side (`host-sim`): its scenarios (the filter configuration it flies
//! for each), its reader of `measurements.csv`, and its own replay of such a file — the
//! Rust path that `mekf.replay` is checked against.

use ekf_core::Measurement;
use host_sim::replay::{read_measurements as read_file, replay};
use host_sim::scenario::{BUILT_IN, Scenario};
use numpy::IntoPyArray;
use numpy::ndarray::Array2;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{config_error, input_error};

/// A built-in scenario by name, or a scenario TOML file, validated as `host-sim`
/// validates it.
pub(crate) fn scenario(name_or_path: &str) -> PyResult<Scenario> {
    let sc = match Scenario::built_in(name_or_path) {
        Some(sc) => sc,
        None => {
            let path = std::path::Path::new(name_or_path);
            let text = std::fs::read_to_string(path).map_err(|e| {
                config_error(
                    "",
                    format!(
                        "{name_or_path}: not a built-in scenario ({}) nor a readable file: {e}",
                        BUILT_IN.join(", ")
                    ),
                )
            })?;
            Scenario::from_toml(&text)
                .map_err(|e| config_error("", format!("{name_or_path}: {e}")))?
        }
    };
    sc.validate()
        .map_err(|e| config_error("", format!("{name_or_path}: {e}")))?;
    Ok(sc)
}

fn array<'py>(py: Python<'py>, rows: Vec<f32>, k: usize) -> PyResult<Bound<'py, PyAny>> {
    let n = rows.len() / k;
    let a = Array2::from_shape_vec((n, k), rows).map_err(|e| input_error(e.to_string()))?;
    Ok(a.into_pyarray(py).into_any())
}

/// Columns of one kind of row.
#[derive(Default)]
struct Columns {
    tick: Vec<u64>,
    t: Vec<u64>,
    slot: Vec<u8>,
    a: Vec<f32>,
    b: Vec<f32>,
    sigma: Vec<f32>,
}

impl Columns {
    fn vectors<'py>(self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("t_us", self.t.into_pyarray(py))?;
        d.set_item("slot", self.slot.into_pyarray(py))?;
        d.set_item("dir_sensor", array(py, self.a, 3)?)?;
        d.set_item("ref_eci", array(py, self.b, 3)?)?;
        d.set_item("sigma_rad", self.sigma.into_pyarray(py))?;
        Ok(d)
    }
}

/// `measurements.csv` read by the simulator's reader for scenario `scenario`
/// (its star mounting and magnetometer noise): the columns of the gyro, star, sun and
/// magnetometer arrays.
#[pyfunction]
pub(crate) fn read_measurements<'py>(
    py: Python<'py>,
    path: &str,
    scenario: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let sc = self::scenario(scenario)?;
    let rec = read_file(std::path::Path::new(path), &sc).map_err(input_error)?;
    let (mut gyro, mut stars, mut suns, mut mags) = Default::default();
    let (gyro, stars, suns, mags): (&mut Columns, &mut Columns, &mut Columns, &mut Columns) =
        (&mut gyro, &mut stars, &mut suns, &mut mags);
    for tick in &rec.ticks {
        if let Some((w, _)) = tick.gyro {
            gyro.t.push(tick.t_us);
            gyro.a.extend_from_slice(&w);
        }
        for (m, _) in &tick.set {
            match m {
                Measurement::Star(s) => {
                    stars.tick.push(tick.t_us);
                    stars.t.push(s.t_us);
                    stars.a.extend_from_slice(&s.q_eci_to_tracker);
                }
                Measurement::Vector(v) => {
                    let to = if v.slot == 2 { &mut *mags } else { &mut *suns };
                    to.t.push(v.t_us);
                    to.slot.push(v.slot);
                    to.a.extend_from_slice(&v.dir_sensor);
                    to.b.extend_from_slice(&v.ref_eci);
                    to.sigma.push(v.sigma_rad.unwrap_or(0.0));
                }
            }
        }
    }
    let out = PyDict::new(py);
    let g = PyDict::new(py);
    g.set_item("t_us", core::mem::take(&mut gyro.t).into_pyarray(py))?;
    g.set_item("rate", array(py, core::mem::take(&mut gyro.a), 3)?)?;
    out.set_item("gyro", g)?;
    let s = PyDict::new(py);
    s.set_item("tick_us", core::mem::take(&mut stars.tick).into_pyarray(py))?;
    s.set_item("t_us", core::mem::take(&mut stars.t).into_pyarray(py))?;
    s.set_item(
        "q_eci_to_tracker",
        array(py, core::mem::take(&mut stars.a), 4)?,
    )?;
    out.set_item("stars", s)?;
    out.set_item("suns", core::mem::take(suns).vectors(py)?)?;
    out.set_item("mags", core::mem::take(mags).vectors(py)?)?;
    Ok(out)
}

/// The simulator's own replay of `measurements.csv` (what `host-sim replay` runs):
/// the estimate after each tick, as columns `tick_us`, `q_eci_to_body`,
/// `gyro_bias_rad_s`, `sigma`.
#[pyfunction]
pub(crate) fn replay_file<'py>(
    py: Python<'py>,
    path: &str,
    scenario: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let sc = self::scenario(scenario)?;
    let rec = read_file(std::path::Path::new(path), &sc).map_err(input_error)?;
    let (rows, _, _) = replay(&sc, &rec).map_err(input_error)?;
    let mut tick = Vec::with_capacity(rows.len());
    let (mut q, mut bias, mut sigma) = (Vec::new(), Vec::new(), Vec::new());
    for r in &rows {
        tick.push(ekf_core::time::us_from_secs(r.t).unwrap_or(0));
        q.extend_from_slice(&r.q);
        bias.extend_from_slice(&r.bias);
        sigma.extend_from_slice(&r.sigma);
    }
    let d = PyDict::new(py);
    d.set_item("tick_us", tick.into_pyarray(py))?;
    d.set_item("q_eci_to_body", array(py, q, 4)?)?;
    d.set_item("gyro_bias_rad_s", array(py, bias, 3)?)?;
    d.set_item("sigma", array(py, sigma, 6)?)?;
    Ok(d)
}
