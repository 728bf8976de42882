//! Between numpy arrays and ekf-core's types: the measurement rows the Python side
//! passes as plain contiguous arrays (one per field of its structured dtypes), and the
//! report columns it turns back into a structured array.

use ekf_core::{FusionStatus, Measurement, Outcome, SensorId, StarMeasurement, VectorMeasurement};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{error_name, input_error};

/// The report's outcome codes (`mekf.FUSED`, …).
pub(crate) const FUSED: u8 = 0;
/// Gated by the χ² test.
pub(crate) const GATED: u8 = 1;
/// Refused; `error` names why.
pub(crate) const INVALID: u8 = 2;
/// Used to start the filter.
pub(crate) const STARTED: u8 = 3;
/// Offered while the filter was not running, and not used.
pub(crate) const UNUSED: u8 = 4;

/// Vector-sensor rows: time (µs), slot, direction (sensor frame), reference (ECI),
/// 1σ (rad; 0 for the configured one).
#[derive(Debug)]
pub(crate) struct VectorRows {
    pub t_us: Vec<u64>,
    pub slot: Vec<u8>,
    pub dir: Vec<[f32; 3]>,
    pub refs: Vec<[f32; 3]>,
    pub sigma: Vec<f32>,
}

/// Star-tracker rows: the tick that received each (µs), its image time (µs) and its
/// quaternion ECI → tracker, scalar last.
#[derive(Debug)]
pub(crate) struct StarRows {
    pub tick_us: Vec<u64>,
    pub t_us: Vec<u64>,
    pub q: Vec<[f32; 4]>,
}

/// Refuse an array whose data does not start on its element's alignment (numpy makes
/// such views of packed structured arrays; reading them would be undefined).
fn aligned<T: numpy::Element, D: numpy::ndarray::Dimension>(
    name: &str,
    a: &numpy::PyReadonlyArray<'_, T, D>,
) -> PyResult<()> {
    use numpy::PyArrayMethods;
    if a.data().is_aligned() {
        Ok(())
    } else {
        Err(input_error(format!(
            "{name}: not aligned; pass np.ascontiguousarray(x).copy()"
        )))
    }
}

pub(crate) fn rows3(
    name: &str,
    a: &PyReadonlyArray2<'_, f32>,
    n: usize,
) -> PyResult<Vec<[f32; 3]>> {
    rows_n::<3>(name, a, n)
}

pub(crate) fn rows_n<const N: usize>(
    name: &str,
    a: &PyReadonlyArray2<'_, f32>,
    n: usize,
) -> PyResult<Vec<[f32; N]>> {
    aligned(name, a)?;
    let v = a.as_array();
    if v.nrows() != n || v.ncols() != N {
        return Err(input_error(format!(
            "{name}: shape {:?}, expected ({n}, {N})",
            v.shape()
        )));
    }
    Ok(v.rows()
        .into_iter()
        .map(|r| core::array::from_fn(|k| r[k]))
        .collect())
}

pub(crate) fn col<T: Copy + numpy::Element>(
    name: &str,
    a: &PyReadonlyArray1<'_, T>,
    n: usize,
) -> PyResult<Vec<T>> {
    aligned(name, a)?;
    let v = a.as_array();
    if v.len() != n {
        return Err(input_error(format!(
            "{name}: {} rows, expected {n}",
            v.len()
        )));
    }
    Ok(v.iter().copied().collect())
}

/// Field `key` of the columns `d` of array `name`.
fn field<'py, T: pyo3::conversion::FromPyObjectOwned<'py>>(
    name: &str,
    d: &Bound<'py, PyDict>,
    key: &str,
) -> PyResult<T> {
    let v = d
        .get_item(key)?
        .ok_or_else(|| input_error(format!("{name}: no field `{key}`")))?;
    v.extract::<T>().map_err(|_| {
        input_error(format!(
            "{name}.{key}: not an array of the expected type and shape"
        ))
    })
}

impl VectorRows {
    /// From columns `t_us`, `slot`, `dir_sensor`, `ref_eci`, `sigma_rad`.
    pub(crate) fn from_dict(name: &str, d: &Bound<'_, PyDict>) -> PyResult<VectorRows> {
        let t: PyReadonlyArray1<'_, u64> = field(name, d, "t_us")?;
        let n = t.as_array().len();
        Ok(VectorRows {
            t_us: col(&format!("{name}.t_us"), &t, n)?,
            slot: col(&format!("{name}.slot"), &field(name, d, "slot")?, n)?,
            dir: rows3(
                &format!("{name}.dir_sensor"),
                &field(name, d, "dir_sensor")?,
                n,
            )?,
            refs: rows3(&format!("{name}.ref_eci"), &field(name, d, "ref_eci")?, n)?,
            sigma: col(
                &format!("{name}.sigma_rad"),
                &field(name, d, "sigma_rad")?,
                n,
            )?,
        })
    }

    pub(crate) fn len(&self) -> usize {
        self.t_us.len()
    }

    pub(crate) fn get(&self, i: usize) -> VectorMeasurement {
        VectorMeasurement {
            slot: self.slot[i],
            dir_sensor: self.dir[i],
            ref_eci: self.refs[i],
            t_us: self.t_us[i],
            sigma_rad: (self.sigma[i] != 0.0).then_some(self.sigma[i]),
        }
    }
}

impl StarRows {
    /// From columns `tick_us` (absent: the image time), `t_us`, `q_eci_to_tracker`.
    pub(crate) fn from_dict(name: &str, d: &Bound<'_, PyDict>) -> PyResult<StarRows> {
        let t: PyReadonlyArray1<'_, u64> = field(name, d, "t_us")?;
        let n = t.as_array().len();
        let t_us = col(&format!("{name}.t_us"), &t, n)?;
        let tick_us = match d.get_item("tick_us")? {
            Some(_) => col(&format!("{name}.tick_us"), &field(name, d, "tick_us")?, n)?,
            None => t_us.clone(),
        };
        Ok(StarRows {
            tick_us,
            t_us,
            q: rows_n::<4>(
                &format!("{name}.q_eci_to_tracker"),
                &field(name, d, "q_eci_to_tracker")?,
                n,
            )?,
        })
    }

    pub(crate) fn len(&self) -> usize {
        self.t_us.len()
    }

    pub(crate) fn get(&self, i: usize) -> StarMeasurement {
        StarMeasurement {
            q_eci_to_tracker: self.q[i],
            t_us: self.t_us[i],
        }
    }
}

/// Gyro rows: time (µs) and rate (rad/s, body axes, bias included).
#[derive(Debug)]
pub(crate) struct GyroRows {
    pub t_us: Vec<u64>,
    pub rate: Vec<[f32; 3]>,
}

impl GyroRows {
    /// From columns `t_us`, `rate`.
    pub(crate) fn from_dict(name: &str, d: &Bound<'_, PyDict>) -> PyResult<GyroRows> {
        let t: PyReadonlyArray1<'_, u64> = field(name, d, "t_us")?;
        let n = t.as_array().len();
        Ok(GyroRows {
            t_us: col(&format!("{name}.t_us"), &t, n)?,
            rate: rows3(&format!("{name}.rate"), &field(name, d, "rate")?, n)?,
        })
    }
}

/// The report's columns, one entry per measurement offered.
#[derive(Debug, Default)]
pub(crate) struct ReportColumns {
    tick_us: Vec<u64>,
    t_us: Vec<u64>,
    sensor: Vec<u8>,
    outcome: Vec<u8>,
    error: Vec<String>,
    test_ratio: Vec<f32>,
    nis: Vec<f32>,
    dof: Vec<u8>,
    innov: Vec<f32>,
    innov_var: Vec<f32>,
    age_s: Vec<f32>,
}

/// 0 for the star tracker, 1 + slot for a vector sensor (as the C API numbers them).
pub(crate) fn sensor_number(m: &Measurement) -> u8 {
    match m {
        Measurement::Star(_) => 0,
        Measurement::Vector(v) => v.slot.saturating_add(1),
    }
}

fn time_of(m: &Measurement) -> u64 {
    match m {
        Measurement::Star(s) => s.t_us,
        Measurement::Vector(v) => v.t_us,
    }
}

impl ReportColumns {
    /// A measurement the filter saw, with its status.
    pub(crate) fn push_status(&mut self, tick_us: u64, m: &Measurement, s: &FusionStatus) {
        let (outcome, ratio, error) = match s.outcome {
            Outcome::Fused { test_ratio } => (FUSED, test_ratio, String::new()),
            Outcome::Gated { test_ratio } => (GATED, test_ratio, String::new()),
            Outcome::Invalid(e) => (INVALID, f32::NAN, error_name(&e)),
        };
        self.tick_us.push(tick_us);
        self.t_us.push(time_of(m));
        self.sensor.push(match s.sensor {
            SensorId::Star => 0,
            SensorId::Vector(k) => k.saturating_add(1),
        });
        self.outcome.push(outcome);
        self.error.push(error);
        self.test_ratio.push(ratio);
        self.nis.push(s.nis);
        self.dof.push(s.dof);
        self.innov.extend_from_slice(&s.innov);
        self.innov_var.extend_from_slice(&s.innov_var);
        self.age_s.push(s.age_s);
    }

    /// A measurement that started the filter ([`STARTED`]) or was not used
    /// ([`UNUSED`]).
    pub(crate) fn push_outside(&mut self, tick_us: u64, m: &Measurement, outcome: u8) {
        self.tick_us.push(tick_us);
        self.t_us.push(time_of(m));
        self.sensor.push(sensor_number(m));
        self.outcome.push(outcome);
        self.error.push(String::new());
        for v in [&mut self.test_ratio, &mut self.nis, &mut self.age_s] {
            v.push(f32::NAN);
        }
        self.dof.push(0);
        self.innov.extend_from_slice(&[f32::NAN; 3]);
        self.innov_var.extend_from_slice(&[f32::NAN; 3]);
    }

    /// The columns as a dict of arrays (the Python side makes the structured array).
    pub(crate) fn into_dict(self, py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        let n = self.tick_us.len();
        let three = |v: Vec<f32>| {
            Array2::from_shape_vec((n, 3), v).map_err(|e| input_error(format!("report: {e}")))
        };
        let d = PyDict::new(py);
        d.set_item("tick_us", self.tick_us.into_pyarray(py))?;
        d.set_item("t_us", self.t_us.into_pyarray(py))?;
        d.set_item("sensor", self.sensor.into_pyarray(py))?;
        d.set_item("outcome", self.outcome.into_pyarray(py))?;
        d.set_item("error", self.error)?;
        d.set_item("test_ratio", self.test_ratio.into_pyarray(py))?;
        d.set_item("nis", self.nis.into_pyarray(py))?;
        d.set_item("dof", self.dof.into_pyarray(py))?;
        d.set_item("innov", three(self.innov)?.into_pyarray(py))?;
        d.set_item("innov_var", three(self.innov_var)?.into_pyarray(py))?;
        d.set_item("age_s", self.age_s.into_pyarray(py))?;
        Ok(d)
    }
}

/// Estimate columns, one row per tick once the filter runs.
#[derive(Debug, Default)]
pub(crate) struct EstimateColumns {
    pub tick_us: Vec<u64>,
    pub t_us: Vec<u64>,
    pub q: Vec<f32>,
    pub bias: Vec<f32>,
    pub rate: Vec<f32>,
    pub sigma: Vec<f32>,
}

impl EstimateColumns {
    pub(crate) fn push(&mut self, tick_us: u64, e: &ekf_core::Estimate) {
        self.tick_us.push(tick_us);
        self.t_us.push(e.t_us);
        self.q.extend_from_slice(&e.q_eci_to_body);
        self.bias.extend_from_slice(&e.gyro_bias_rad_s);
        self.rate.extend_from_slice(&e.rate_rad_s);
        self.sigma.extend_from_slice(&e.sigma);
    }

    pub(crate) fn into_dict(self, py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        let n = self.tick_us.len();
        let shaped = |v: Vec<f32>, k: usize| {
            Array2::from_shape_vec((n, k), v).map_err(|e| input_error(format!("estimate: {e}")))
        };
        let d = PyDict::new(py);
        d.set_item("tick_us", self.tick_us.into_pyarray(py))?;
        d.set_item("t_us", self.t_us.into_pyarray(py))?;
        d.set_item("q_eci_to_body", shaped(self.q, 4)?.into_pyarray(py))?;
        d.set_item("gyro_bias_rad_s", shaped(self.bias, 3)?.into_pyarray(py))?;
        d.set_item("rate_rad_s", shaped(self.rate, 3)?.into_pyarray(py))?;
        d.set_item("sigma", shaped(self.sigma, 6)?.into_pyarray(py))?;
        Ok(d)
    }
}
