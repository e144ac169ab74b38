//! The covering of a scene for inference; glue only, the work is in
//! `contextnet3d_core::blocks::cover`.

use contextnet3d_core::blocks::{cover_scene, CoverOptions};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays;
use crate::errors::{guarded, IntoPyResult};
use crate::s3dis::rows;

guarded! {
/// The blocks and passes covering the points `xy`; see
/// `contextnet3d.inference.cover.cover_scene`.
///
/// xy: (N, 2) float64 shifted to the scene's minimum corner; maxima: the
/// whole scene's (x, y) maxima; core: optional (N,) uint8, only the blocks
/// holding one of its points. Returns a dict: grid int64 (B, 2), counts int64
/// (B,), pass_block int64 (P,), pass_points int64 (P, num_point),
/// pass_weights float32 (P, num_point).
#[pyfunction]
#[pyo3(signature = (xy, maxima, *, block_size, stride, num_point, seed, core = None))]
#[allow(clippy::too_many_arguments)]
fn cover_blocks<'py>(
    py: Python<'py>,
    xy: &Bound<'py, PyAny>,
    maxima: (f64, f64),
    block_size: f64,
    stride: f64,
    num_point: &Bound<'py, PyAny>,
    seed: &Bound<'py, PyAny>,
    core: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let options = CoverOptions { block_size, stride, num_point: arrays::count(num_point, "num_point", 1)?, seed: arrays::seed(seed)? };
    let xy = arrays::contiguous::<f64>(xy, "xy", arrays::FLOAT, "float64")?;
    let shape = xy.shape().to_vec();
    if shape.len() != 2 || shape[1] != 2 {
        return Err(PyValueError::new_err(format!("xy must be (N, 2) float64 shifted coordinates, got shape {shape:?}")));
    }
    let points: &[[f64; 2]] = bytemuck::try_cast_slice(xy.as_slice()?).map_err(|_| PyValueError::new_err("xy is not aligned for float64"))?;
    let core = core.map(|c| arrays::contiguous::<u8>(c, "core", arrays::INTEGER, "uint8")).transpose()?;
    let flags: Option<Vec<bool>> = match &core {
        Some(core) => Some(core.as_slice()?.iter().map(|&c| c != 0).collect()),
        None => None,
    };
    let cover = py.detach(|| cover_scene(points, [maxima.0, maxima.1], flags.as_deref(), &options)).into_py_result()?;
    let passes = cover.num_passes();
    let n = cover.num_point;
    let dict = PyDict::new(py);
    dict.set_item("grid", rows(cover.grid).into_pyarray(py))?;
    dict.set_item("counts", Array1::from(cover.counts).into_pyarray(py))?;
    dict.set_item("pass_block", Array1::from(cover.pass_block).into_pyarray(py))?;
    let points = Array2::from_shape_vec((passes, n), cover.pass_points).expect("num_point slots a pass");
    dict.set_item("pass_points", points.into_pyarray(py))?;
    let weights = Array2::from_shape_vec((passes, n), cover.pass_weights).expect("num_point slots a pass");
    dict.set_item("pass_weights", weights.into_pyarray(py))?;
    Ok(dict)
}
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(cover_blocks, m)?)
}
