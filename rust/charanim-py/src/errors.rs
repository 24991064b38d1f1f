//! Mapping of `charanim_core::CoreError` onto the Python exception family defined in
//! `charanim.errors` (one class per variant), so that `except charanim.CharanimError`
//! catches everything the kernels raise and the classes have a single home.

use charanim_core::CoreError;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

/// Convert a core error into the matching `charanim.errors` exception.
pub fn to_py(py: Python<'_>, err: CoreError) -> PyErr {
    let (class, msg) = match err {
        CoreError::InvalidInput(msg) => ("InputError", msg),
        CoreError::Geometry(msg) => ("GeometryError", msg),
        CoreError::Numerical(msg) => ("NumericalError", msg),
    };
    let made = py
        .import("charanim.errors")
        .and_then(|m| m.getattr(class))
        .and_then(|cls| cls.call1((msg.clone(),)));
    match made {
        Ok(exc) => PyErr::from_value(exc),
        // charanim.errors is part of the same wheel; fall back rather than lose the message.
        Err(_) => PyRuntimeError::new_err(msg),
    }
}

/// Run `f`, turning a Rust panic into a Python exception instead of letting it unwind
/// across the FFI boundary (PyO3 would raise `PanicException`, which is not ours).
pub fn guard<T>(py: Python<'_>, f: impl FnOnce() -> charanim_core::Result<T>) -> PyResult<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(to_py(py, e)),
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(to_py(
                py,
                CoreError::Numerical(format!("internal error in charanim._core: {what}")),
            ))
        }
    }
}
