//! Whole-scene inference: the covering of a scene, the network input of its
//! passes and the averaging of their outputs. Glue only; the work is in
//! `contextnet3d_core::blocks::{cover, passes}`.

use contextnet3d_core::blocks::{self, cover_scene, CoverOptions, Features, PassLayout};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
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

guarded! {
/// The network input of passes; see `contextnet3d.inference.features.pass_batch`.
///
/// xyz: (N, 3) float32 shifted; rgb: (N, 3) uint8 or None; pass_points
/// (P, num_point) int64 and pass_weights (P, num_point) float32 from the
/// covering; origins (P, 2) float64; maxima: the scene's xyz maxima.
/// Returns (points float32 (P, num_point, channels) in k-d order, index int64
/// (P, num_point), weight float32 (P, num_point)) permuted alike.
#[pyfunction]
#[pyo3(signature = (xyz, rgb, pass_points, pass_weights, origins, maxima, *, block_size, features, channels))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn pass_inputs<'py>(
    py: Python<'py>,
    xyz: &Bound<'py, PyAny>,
    rgb: Option<&Bound<'py, PyAny>>,
    pass_points: &Bound<'py, PyAny>,
    pass_weights: &Bound<'py, PyAny>,
    origins: &Bound<'py, PyAny>,
    maxima: (f64, f64, f64),
    block_size: f64,
    features: &str,
    channels: usize,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let features: Features = features.parse().into_py_result()?;
    let xyz = arrays::contiguous::<f32>(xyz, "xyz", arrays::FLOAT, "float32")?;
    if xyz.shape().len() != 2 || xyz.shape()[1] != 3 {
        return Err(PyValueError::new_err(format!("xyz must have shape (N, 3), got {:?}", xyz.shape())));
    }
    let rgb = rgb.map(|r| arrays::contiguous::<u8>(r, "rgb", arrays::INTEGER, "uint8")).transpose()?;
    let points = arrays::contiguous::<i64>(pass_points, "pass_points", arrays::INTEGER, "int64")?;
    let shape = points.shape().to_vec();
    if shape.len() != 2 {
        return Err(PyValueError::new_err(format!("pass_points must be (P, num_point), got shape {shape:?}")));
    }
    let weights = arrays::contiguous::<f32>(pass_weights, "pass_weights", arrays::FLOAT, "float32")?;
    if weights.shape() != shape.as_slice() {
        return Err(PyValueError::new_err(format!("pass_weights must have pass_points' shape {shape:?}, got {:?}", weights.shape())));
    }
    let origins = arrays::contiguous::<f64>(origins, "origins", arrays::FLOAT, "float64")?;
    if origins.shape() != [shape[0], 2] {
        return Err(PyValueError::new_err(format!("origins must be ({}, 2), got {:?}", shape[0], origins.shape())));
    }
    let xyz_rows: &[[f32; 3]] = bytemuck::try_cast_slice(xyz.as_slice()?).map_err(|_| PyValueError::new_err("xyz is not aligned"))?;
    let rgb_rows: Option<&[[u8; 3]]> = match &rgb {
        Some(rgb) => Some(bytemuck::try_cast_slice(rgb.as_slice()?).map_err(|_| PyValueError::new_err("rgb must be (N, 3)"))?),
        None => None,
    };
    let origin_rows: &[[f64; 2]] = bytemuck::try_cast_slice(origins.as_slice()?).map_err(|_| PyValueError::new_err("origins is not aligned"))?;
    let layout = PassLayout { block_size, features, maxima: [maxima.0, maxima.1, maxima.2], channels };
    let (point_slice, weight_slice) = (points.as_slice()?, weights.as_slice()?);
    let out = py
        .detach(|| blocks::pass_inputs(xyz_rows, rgb_rows, point_slice, weight_slice, origin_rows, shape[1], &layout))
        .into_py_result()?;
    let (p, n) = (shape[0], shape[1]);
    let inputs = Array3::from_shape_vec((p, n, channels), out.points).expect("P x n x C values");
    let index = Array2::from_shape_vec((p, n), out.index).expect("P x n slots");
    let weight = Array2::from_shape_vec((p, n), out.weight).expect("P x n slots");
    Ok((inputs.into_pyarray(py).into_any(), index.into_pyarray(py).into_any(), weight.into_pyarray(py).into_any()))
}
}

guarded! {
/// Adds slots' weighted probabilities to their points' float64 sums and the
/// weights to their counts, in slot order, in place; see
/// `contextnet3d.inference.scene.accumulate_probabilities`.
///
/// sums: (N, K) float64, counts: (N,) float64 (both C-contiguous, written);
/// index: (M,) int64; probabilities: (M, K) float32; weight: (M,) float32.
#[pyfunction]
fn accumulate_passes<'py>(
    py: Python<'py>,
    sums: &Bound<'py, PyArrayDyn<f64>>,
    counts: &Bound<'py, PyArrayDyn<f64>>,
    index: &Bound<'py, PyAny>,
    probabilities: &Bound<'py, PyAny>,
    weight: &Bound<'py, PyAny>,
) -> PyResult<()> {
    let index = arrays::contiguous::<i64>(index, "index", arrays::INTEGER, "int64")?;
    let probabilities = arrays::contiguous::<f32>(probabilities, "probabilities", arrays::FLOAT, "float32")?;
    let weight = arrays::contiguous::<f32>(weight, "weight", arrays::FLOAT, "float32")?;
    let (mut sums, mut counts) = (sums.try_readwrite()?, counts.try_readwrite()?);
    let (sums, counts) = (sums.as_slice_mut()?, counts.as_slice_mut()?);
    let (index, probabilities, weight) = (index.as_slice()?, probabilities.as_slice()?, weight.as_slice()?);
    py.detach(|| blocks::accumulate(sums, counts, index, probabilities, weight)).into_py_result()
}
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(cover_blocks, m)?)?;
    m.add_function(wrap_pyfunction!(pass_inputs, m)?)?;
    m.add_function(wrap_pyfunction!(accumulate_passes, m)?)
}
