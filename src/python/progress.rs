//! A Python `progress(stage, done, total)` callable as the core's [`crate::progress::Progress`],
//! shared by `identify`, `diagnose` and `design`.

use super::errors::input_error;
use crate::progress::Progress;
use pyo3::prelude::*;
use std::sync::{Arc, Mutex};

/// The core's progress for a Python callable (None: no progress), and the first exception the
/// callable raised ([`Callback::finish`] raises it once the work has ended).
pub struct Callback {
    pub progress: Progress,
    error: Arc<Mutex<Option<PyErr>>>,
}

impl Callback {
    /// `progress` checked: None, or a callable (anything else is an InputError).
    pub fn new(progress: Option<Bound<'_, PyAny>>) -> PyResult<Callback> {
        let error: Arc<Mutex<Option<PyErr>>> = Default::default();
        let Some(cb) = progress.filter(|p| !p.is_none()) else {
            return Ok(Callback {
                progress: Progress::default(),
                error,
            });
        };
        if !cb.is_callable() {
            return Err(input_error(
                "progress: expected a callable progress(stage, done, total)",
            ));
        }
        let cb = cb.unbind();
        let err = error.clone();
        // Called with the GIL from whichever thread finished a unit; the first exception stops
        // further calls.
        let progress = Progress::new(move |stage, done, total| {
            Python::attach(|py| {
                // The lock is never held across the call: the callback may release the GIL
                // (writing to stderr does), and another thread would then wait on the lock
                // holding the GIL.
                if err.lock().unwrap_or_else(|p| p.into_inner()).is_some() {
                    return;
                }
                if let Err(x) = cb.call1(py, (stage, done, total)) {
                    err.lock().unwrap_or_else(|p| p.into_inner()).get_or_insert(x);
                }
            })
        });
        Ok(Callback { progress, error })
    }

    /// The callable's first exception, if it raised one.
    pub fn finish(&self) -> PyResult<()> {
        match self.error.lock().unwrap_or_else(|p| p.into_inner()).take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}
