//! `Filter`: one MEKF, called sample by sample (the Python class `mekf.Mekf` wraps it
//! with structured arrays).

use ekf_core::{Measurement, Mekf, RecoveryCause};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{EstimateColumns, ReportColumns, StarRows, VectorRows};
use crate::config::Config;
use crate::errors::{filter_error, input_error};

/// The filter the package runs: 128 gyro samples of history, as the simulator keeps
/// (the default 0.75 s latency limit at gyro rates up to 170 Hz).
pub(crate) type History = Mekf<128>;

/// One MEKF.
#[pyclass(module = "mekf._mekf")]
#[derive(Debug)]
pub struct Filter {
    mekf: Box<History>,
}

/// The measurements of one update: vector rows in order, then star rows.
pub(crate) fn set_of(vectors: &VectorRows, stars: &StarRows) -> PyResult<Vec<Measurement>> {
    let n = vectors.len() + stars.len();
    if n > ekf_core::MAX_SET {
        return Err(input_error(format!(
            "{n} measurements in one update, the filter takes {}",
            ekf_core::MAX_SET
        )));
    }
    let mut set: Vec<Measurement> = (0..vectors.len())
        .map(|i| Measurement::Vector(vectors.get(i)))
        .collect();
    set.extend((0..stars.len()).map(|i| Measurement::Star(stars.get(i))));
    Ok(set)
}

#[pymethods]
impl Filter {
    #[new]
    fn new(config: &Config) -> PyResult<Filter> {
        // `Config` was validated with this history; the error is kept for safety.
        let mekf = History::with_history(config.cfg)
            .map_err(|e| input_error(format!("configuration: {e}")))?;
        Ok(Filter {
            mekf: Box::new(mekf),
        })
    }

    /// Start from attitude `q` (ECI → body, scalar last), bias (rad/s) at `t_us`.
    fn init(&mut self, q: [f32; 4], bias: [f32; 3], t_us: u64) -> PyResult<()> {
        self.mekf.init(q, bias, t_us).map_err(|e| filter_error(&e))
    }

    /// Start from a star solution (ECI → tracker, scalar last) taken at `t_us`.
    fn init_from_star(&mut self, q: [f32; 4], t_us: u64, bias: [f32; 3]) -> PyResult<()> {
        let m = ekf_core::StarMeasurement {
            q_eci_to_tracker: q,
            t_us,
        };
        self.mekf
            .init_from_star(&m, bias)
            .map_err(|e| filter_error(&e))
    }

    /// Start from two or more simultaneous vector measurements (TRIAD, QUEST): the
    /// columns of a vector array.
    fn init_from_vectors(&mut self, vectors: &Bound<'_, PyDict>, bias: [f32; 3]) -> PyResult<()> {
        let rows = VectorRows::from_dict("vectors", vectors)?;
        let ms: Vec<_> = (0..rows.len()).map(|i| rows.get(i)).collect();
        self.mekf
            .init_from_vectors(&ms, bias)
            .map_err(|e| filter_error(&e))
    }

    /// Propagate on a gyro sample (rad/s, body axes, bias included) taken at `t_us`.
    fn propagate(&mut self, rate: [f32; 3], t_us: u64) -> PyResult<()> {
        self.mekf
            .propagate(rate, t_us)
            .map_err(|e| filter_error(&e))
    }

    /// Fuse the vector rows, then the star rows, as one set (the columns of a vector
    /// and a star array); the report's columns.
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        vectors: &Bound<'py, PyDict>,
        stars: &Bound<'py, PyDict>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let vectors = VectorRows::from_dict("vectors", vectors)?;
        let stars = StarRows::from_dict("stars", stars)?;
        let set = set_of(&vectors, &stars)?;
        let now = self.mekf.estimate().map_or(0, |e| e.t_us);
        let report = self.mekf.update(&set).map_err(|e| filter_error(&e))?;
        let mut cols = ReportColumns::default();
        for (m, s) in set.iter().zip(report.statuses()) {
            cols.push_status(now, m, s);
        }
        cols.into_dict(py)
    }

    /// The estimate's columns for one row, or `None` before initialisation.
    fn estimate<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(e) = self.mekf.estimate() else {
            return Ok(None);
        };
        let mut cols = EstimateColumns::default();
        cols.push(e.t_us, &e);
        cols.into_dict(py).map(Some)
    }

    /// P (6×6: attitude error in body axes, rad; bias, rad/s), or `None`.
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f32>>>> {
        let Some(p) = self.mekf.covariance() else {
            return Ok(None);
        };
        let flat: Vec<f32> = p.iter().flatten().copied().collect();
        let a = Array2::from_shape_vec((6, 6), flat).map_err(|e| input_error(e.to_string()))?;
        Ok(Some(a.into_pyarray(py)))
    }

    /// The counters and consistency figures, as a dict.
    fn health<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        health_dict(py, &self.mekf)
    }

    /// The filter has an estimate.
    #[getter]
    fn initialised(&self) -> bool {
        self.mekf.is_initialised()
    }

    /// A recovery asked for the filter to be started again.
    #[getter]
    fn reinit_requested(&self) -> bool {
        self.mekf.reinit_requested()
    }
}

pub(crate) fn health_dict<'py>(py: Python<'py>, m: &History) -> PyResult<Bound<'py, PyDict>> {
    let h = m.health();
    let sensor = |s: &ekf_core::SensorHealth| -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("fused", s.fused)?;
        d.set_item("gated", s.gated)?;
        d.set_item("invalid", s.invalid)?;
        d.set_item("gated_in_row", s.gated_in_row)?;
        d.set_item("last_nis", s.last_nis)?;
        Ok(d)
    };
    let d = PyDict::new(py);
    d.set_item("star", sensor(&h.star)?)?;
    let vectors: PyResult<Vec<_>> = h.vector.iter().map(sensor).collect();
    d.set_item("vector", vectors?)?;
    d.set_item("propagations", h.propagations)?;
    d.set_item("refused_samples", h.refused_samples)?;
    d.set_item("resets", h.resets)?;
    d.set_item("recoveries", h.recoveries)?;
    d.set_item(
        "last_recovery",
        h.last_recovery.map(|c| match c {
            RecoveryCause::NonFinite => "NonFinite",
            RecoveryCause::NotPositiveDefinite => "NotPositiveDefinite",
            RecoveryCause::Divergence(_) => "Divergence",
            RecoveryCause::TimeGap => "TimeGap",
        }),
    )?;
    d.set_item("reinit_requested", h.reinit_requested)?;
    d.set_item("trace_p", h.trace_p)?;
    Ok(d)
}
