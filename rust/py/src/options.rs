//! The one conversion of Python's `contextnet3d.blocks.BlockOptions` into the
//! core's `BlockOptions`: every function that cuts blocks takes the Python
//! dataclass and converts it here, checked as the kernels check it (a
//! preparation run adds the command line's ranges: `check_block_arguments`).

use contextnet3d_core::blocks::BlockOptions;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::{guarded, IntoPyResult};

/// The fields of a Python `BlockOptions`, read as attributes (any object
/// with them will do). Integers are taken wide so that a negative or huge
/// value is named with its range, not wrapped.
#[derive(FromPyObject)]
struct Fields {
    block_size: f64,
    stride: f64,
    num_point: i128,
    min_points: i128,
    sampling: String,
    features: String,
    seed: i128,
}

/// A Python `BlockOptions` converted and checked.
pub struct PyBlockOptions(pub BlockOptions);

impl<'py> FromPyObject<'py> for PyBlockOptions {
    fn extract_bound(options: &Bound<'py, PyAny>) -> PyResult<Self> {
        let Fields { block_size, stride, num_point, min_points, sampling, features, seed } = options.extract()?;
        let sampling = sampling.parse().into_py_result()?;
        let features = features.parse().into_py_result()?;
        let whole = |key: &str, value: i128, max: u128| {
            if value < 0 || value as u128 > max {
                return Err(PyValueError::new_err(format!("{key} must be a whole number from 0 to {max}, got {value}")));
            }
            Ok(value)
        };
        let options = BlockOptions {
            block_size,
            stride,
            num_point: whole("num_point", num_point, usize::MAX as u128)? as usize,
            min_points: whole("min_points", min_points, usize::MAX as u128)? as usize,
            sampling,
            features,
            seed: whole("seed", seed, u128::from(u64::MAX))? as u64,
        };
        options.validate().into_py_result()?;
        Ok(PyBlockOptions(options))
    }
}

guarded! {
/// Checks a `BlockOptions` as the kernels will take it (`BlockOptions`
/// calls this when made, so a bad value fails where it was written): the
/// conversion is the check.
#[pyfunction]
fn check_block_options(options: PyBlockOptions) -> PyResult<()> {
    let PyBlockOptions(_) = options;
    Ok(())
}
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(check_block_options, m)?)
}
