use contextnet3d_core::sampling::{self, ResampleMode};
use numpy::ndarray::{Array1, Array2, ArrayD, IxDyn};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::arrays;
use crate::errors::IntoPyResult;

/// int64 indices that bring a cloud of `n` points to exactly `num_point`.
///
/// mode="no-replacement": n >= num_point draws distinct indices; n < num_point
/// keeps every point and adds copies spread evenly (each point appears
/// floor or ceil of num_point/n times). mode="pointnet": PointNet's rule, with
/// replacement when n > num_point, the identity when n == num_point.
/// Deterministic for `seed` (ChaCha8 generator).
#[pyfunction]
#[pyo3(signature = (n, num_point, *, seed, mode = "no-replacement"))]
fn resample<'py>(
    py: Python<'py>,
    n: i64,
    num_point: i64,
    seed: u64,
    mode: &str,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let mode: ResampleMode = mode.parse().into_py_result()?;
    if n < 0 || num_point < 0 {
        return Err(PyValueError::new_err(format!(
            "n and num_point must be non-negative, got n = {n}, num_point = {num_point}"
        )));
    }
    let indices = py
        .detach(|| sampling::resample(n as usize, num_point as usize, seed, mode))
        .into_py_result()?;
    Ok(Array1::from(indices).into_pyarray(py))
}

/// `n` points uniformly on the surface of a triangle mesh: a face is chosen with
/// probability proportional to its area, the point uniformly on the face.
///
/// vertices: (V, 3) float; faces: (F, 3) integer vertex indices.
/// Returns (points float32 (n, 3), normals float32 (n, 3) = the unit face
/// normal, face_index int64 (n,)). Deterministic for `seed`, whatever the
/// number of threads.
#[pyfunction]
#[pyo3(signature = (vertices, faces, n, *, seed))]
#[allow(clippy::type_complexity)]
fn sample_surface<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
    n: usize,
    seed: u64,
) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<i64>>)> {
    let vertices = arrays::contiguous::<f64>(vertices, "vertices", arrays::FLOAT, "float64")?;
    let faces = arrays::contiguous::<i64>(faces, "faces", arrays::INTEGER, "int64")?;
    for (name, shape) in [("vertices", vertices.shape()), ("faces", faces.shape())] {
        if shape.len() != 2 || shape[1] != 3 {
            return Err(PyValueError::new_err(format!(
                "{name} must have shape ({}, 3), got {:?}",
                if name == "faces" { "F" } else { "V" },
                shape
            )));
        }
    }
    let vertex_values = vertices.as_slice()?;
    if let Some(bad) = vertex_values.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "vertices[{}, {}] is {}: vertex coordinates must be finite",
            bad / 3,
            bad % 3,
            vertex_values[bad]
        )));
    }
    let vertex_rows: Vec<[f64; 3]> = vertex_values.chunks_exact(3).map(|v| [v[0], v[1], v[2]]).collect();
    let face_rows: Vec<[i64; 3]> = faces.as_slice()?.chunks_exact(3).map(|f| [f[0], f[1], f[2]]).collect();
    let samples = py
        .detach(|| sampling::sample_surface(&vertex_rows, &face_rows, n, seed))
        .into_py_result()?;
    let rows = |v: Vec<[f32; 3]>| {
        Array2::from_shape_vec((n, 3), v.into_iter().flatten().collect()).expect("n rows of 3")
    };
    Ok((
        rows(samples.points).into_pyarray(py),
        rows(samples.normals).into_pyarray(py),
        Array1::from(samples.face_index).into_pyarray(py),
    ))
}

/// int64 indices of `n` points picked greedily, each the farthest (squared
/// Euclidean distance, float32) from those already picked, lowest index on
/// ties, beginning with `start`.
///
/// points: (N, 3) or (B, N, 3); returns (n,) or (B, n). Batches run in
/// parallel with the GIL released.
#[pyfunction]
#[pyo3(signature = (points, n, *, start = 0))]
fn farthest_point_sample<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    n: usize,
    start: usize,
) -> PyResult<Bound<'py, PyArrayDyn<i64>>> {
    let array = arrays::points(points, "points", &[2, 3])?;
    let shape = array.shape().to_vec();
    let cloud_size = shape[shape.len() - 2];
    let flat = array.as_slice()?;
    let picked = py
        .detach(|| sampling::farthest_point_sample_batch(&arrays::view_points(flat), cloud_size, n, start))
        .into_py_result()?;
    let mut out_shape: Vec<usize> = shape[..shape.len() - 2].to_vec();
    out_shape.push(n);
    Ok(ArrayD::from_shape_vec(IxDyn(&out_shape), picked)
        .expect("n indices per cloud")
        .into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(resample, m)?)?;
    m.add_function(wrap_pyfunction!(sample_surface, m)?)?;
    m.add_function(wrap_pyfunction!(farthest_point_sample, m)?)
}
