//! The MEKF for Python (bindings/python/README.md). This is the extension module
//! `mekf._mekf`; the package `mekf` (python/mekf) wraps it with numpy structured
//! arrays, type stubs and a Basilisk module.
//!
//! Units are SI inside (rad, rad/s, µs time stamps); the configuration takes the
//! datasheet units its keys say and converts them once, through
//! `ekf_core::FilterConfig::from_datasheet`. Quaternions are scalar last, ECI → body.

mod arrays;
mod config;
mod errors;
mod filter;
mod replay_loop;
mod sim;

use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{GyroRows, StarRows, VectorRows};

/// A whole recording through a new filter (python/mekf/__init__.py's `replay`): the
/// columns of the estimates, of the report, and the gyro samples not used.
#[pyfunction]
fn replay<'py>(
    py: Python<'py>,
    config: &config::Config,
    inputs: &Bound<'py, PyDict>,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let part = |name: &str| -> PyResult<Bound<'py, PyDict>> {
        inputs
            .get_item(name)?
            .ok_or_else(|| errors::input_error(format!("no `{name}` columns")))?
            .cast_into::<PyDict>()
            .map_err(|_| errors::input_error(format!("`{name}`: expected a dict of columns")))
    };
    let gyro = GyroRows::from_dict("gyro", &part("gyro")?)?;
    let suns = VectorRows::from_dict("suns", &part("suns")?)?;
    let mags = VectorRows::from_dict("mags", &part("mags")?)?;
    let stars = StarRows::from_dict("stars", &part("stars")?)?;
    let mut f = filter::History::with_history(config.cfg)
        .map_err(|e| errors::input_error(format!("configuration: {e}")))?;
    // The loop holds no Python object: other Python threads run meanwhile.
    let out = py.detach(|| replay_loop::replay(&mut f, &gyro, &suns, &mags, &stars))?;
    let counts = PyDict::new(py);
    counts.set_item("gyro_refused", out.gyro_refused)?;
    counts.set_item("gyro_before_start", out.gyro_before_start)?;
    counts.set_item("health", filter::health_dict(py, &f)?)?;
    Ok((
        out.estimates.into_dict(py)?,
        out.reports.into_dict(py)?,
        counts,
    ))
}

#[pymodule]
fn _mekf(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<config::Config>()?;
    m.add_class::<filter::Filter>()?;
    m.add_function(wrap_pyfunction!(replay, m)?)?;
    m.add_function(wrap_pyfunction!(sim::read_measurements, m)?)?;
    m.add_function(wrap_pyfunction!(sim::replay_file, m)?)?;
    m.add("MAX_SET", ekf_core::MAX_SET)?;
    m.add("MAX_VECTOR_SENSORS", ekf_core::MAX_VECTOR_SENSORS)?;
    m.add("FUSED", arrays::FUSED)?;
    m.add("GATED", arrays::GATED)?;
    m.add("INVALID", arrays::INVALID)?;
    m.add("STARTED", arrays::STARTED)?;
    m.add("UNUSED", arrays::UNUSED)?;
    Ok(())
}
