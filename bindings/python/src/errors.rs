//! The package's exceptions (`mekf.ConfigError`, `mekf.FilterError`, defined in
//! python/mekf/_errors.py so that they carry the key or the cause as an attribute).

use ekf_core::FilterError;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// An instance of `mekf._errors.<class>(message, detail)`.
fn raise(class: &str, message: String, detail: &str) -> PyErr {
    Python::attach(|py| {
        let made = py
            .import("mekf._errors")
            .and_then(|m| m.getattr(class))
            .and_then(|c| c.call1((message.clone(), detail)));
        match made {
            Ok(e) => PyErr::from_value(e),
            // The package's own module is missing: still say what was wrong.
            Err(_) => PyValueError::new_err(message),
        }
    })
}

/// `mekf.ConfigError`: the configuration key `field` was refused.
pub(crate) fn config_error(field: &str, message: impl Into<String>) -> PyErr {
    raise("ConfigError", message.into(), field)
}

/// The name of a filter error (its variant, as `FilterError.code` and a report's
/// `error` give it).
pub(crate) fn error_name(e: &FilterError) -> String {
    let debug = format!("{e:?}");
    debug
        .split([' ', '{', '('])
        .next()
        .unwrap_or_default()
        .to_string()
}

/// `mekf.FilterError`: the filter refused an input; `code` names the cause.
pub(crate) fn filter_error(e: &FilterError) -> PyErr {
    raise("FilterError", format!("{e}"), &error_name(e))
}

/// A `ValueError` about the arrays given.
pub(crate) fn input_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}
