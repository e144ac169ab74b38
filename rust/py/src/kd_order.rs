use contextnet3d_core::kd_order::kd_order_batch;
use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{IntoPyArray, PyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::arrays;
use crate::errors::{guarded, IntoPyResult};

guarded! {
/// Balanced k-d tree order of a point cloud: an int64 permutation such that
/// every aligned run of 2^k points of `points[order]` is one node of the tree.
///
/// points: (N, 3) or (B, N, 3), float32 or float64 (computed in float32),
/// N a power of two. Returns (N,) or (B, N) int64. Batches run in parallel
/// with the GIL released. Ties on a node's split axis are broken by the other
/// two coordinates (in axis order), then the original index, so a shuffled
/// cloud gets the same point sequence.
#[pyfunction]
fn kd_order<'py>(py: Python<'py>, points: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArrayDyn<i64>>> {
    let array = arrays::points(points, "points", &[2, 3])?;
    let shape = array.shape().to_vec();
    let cloud_size = shape[shape.len() - 2];
    let flat = array.as_slice()?;
    let order = py
        .detach(|| kd_order_batch(&arrays::view_points(flat), cloud_size))
        .into_py_result()?;
    let out_shape: Vec<usize> = shape[..shape.len() - 1].to_vec();
    let out = ArrayD::from_shape_vec(IxDyn(&out_shape), order)
        .expect("one index per point");
    Ok(out.into_pyarray(py))
}
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(kd_order, m)?)
}
