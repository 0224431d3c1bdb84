//! phyllo's errors as Python exceptions of one small hierarchy (`phyllo/_errors.py`):
//! `Error` ⊃ `InputError` (a `ValueError`) ⊃ `ConfigError`, `FileError` (an `OSError`),
//! `MeasurementError`, `Cancelled`. The message is the whole chain of causes, joined by
//! ": ", and the exception's `chain` attribute holds them one by one.

use phyllo::Error;
use pyo3::prelude::*;
use pyo3::types::PyList;

/// The exception classes, by name, as `phyllo._errors` defines them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    /// Bad input: an image, table, rig file, array or size.
    Input,
    /// A settings key or value.
    Config,
    /// A file or folder that cannot be read or written.
    File,
    /// The inputs are valid but hold too little to measure.
    Measurement,
    /// The run was cancelled (by the progress callback).
    Cancelled,
    /// Anything else (an internal error): the base class.
    Other,
}

impl Kind {
    fn class(self) -> &'static str {
        match self {
            Self::Input => "InputError",
            Self::Config => "ConfigError",
            Self::File => "FileError",
            Self::Measurement => "MeasurementError",
            Self::Cancelled => "Cancelled",
            Self::Other => "Error",
        }
    }
}

/// Which class an error of the facade is: by its innermost step's variant, and a file error
/// wherever the operating system refused a file.
fn kind_of(e: &Error) -> Kind {
    let mut cause: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(c) = cause {
        if c.is::<std::io::Error>() {
            return Kind::File;
        }
        cause = c.source();
    }
    let mut e = e;
    while let Error::During { source, .. } = e {
        e = source;
    }
    match e {
        Error::Cancelled | Error::Stereo(phyllo::stereo_match::StereoError::Cancelled) => {
            Kind::Cancelled
        }
        Error::Settings { .. } | Error::Config { .. } => Kind::Config,
        Error::Input(_) | Error::Flow(_) | Error::Discs(_) | Error::Light(_) => Kind::Measurement,
        _ => Kind::Input,
    }
}

/// The messages of `e` and its causes, outermost first.
pub(crate) fn chain(e: &(dyn std::error::Error + 'static)) -> Vec<String> {
    std::iter::successors(Some(e), |e| e.source())
        .map(ToString::to_string)
        .collect()
}

/// A Python exception of class `kind` with the message chain `chain`.
pub(crate) fn raise(py: Python<'_>, kind: Kind, chain: Vec<String>) -> PyErr {
    let message = chain.join(": ");
    let made = (|| -> PyResult<PyErr> {
        let class = py.import("phyllo._errors")?.getattr(kind.class())?;
        let exc = class.call1((message.clone(),))?;
        exc.setattr("chain", PyList::new(py, &chain)?)?;
        Ok(PyErr::from_value(exc))
    })();
    made.unwrap_or_else(|e| e)
}

/// A facade error as its Python exception.
pub(crate) fn to_py(py: Python<'_>, e: &Error) -> PyErr {
    raise(py, kind_of(e), chain(e))
}

/// An `InputError` about an argument (`what`: "left", "config").
pub(crate) fn input(py: Python<'_>, what: &str, reason: impl Into<String>) -> PyErr {
    raise(py, Kind::Input, vec![format!("{what}: {}", reason.into())])
}
