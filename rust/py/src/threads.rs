use contextnet3d_core::parallel;
use pyo3::prelude::*;

use crate::errors::IntoPyResult;

/// Sets the number of worker threads of every parallel kernel. The initial
/// number comes from CONTEXTNET3D_NUM_THREADS, else the number of cores.
#[pyfunction]
fn set_num_threads(num_threads: usize) -> PyResult<()> {
    parallel::set_num_threads(num_threads).into_py_result()
}

/// The number of worker threads the parallel kernels use.
#[pyfunction]
fn num_threads() -> PyResult<usize> {
    parallel::num_threads().into_py_result()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(num_threads, m)?)
}
