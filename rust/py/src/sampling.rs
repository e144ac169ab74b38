use contextnet3d_core::sampling::{self, ResampleMode};
use numpy::ndarray::{Array1, Array2, ArrayD, IxDyn};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::arrays;
use crate::errors::{guarded, IntoPyResult};

guarded! {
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
    n: &Bound<'py, PyAny>,
    num_point: &Bound<'py, PyAny>,
    seed: &Bound<'py, PyAny>,
    mode: &str,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let mode: ResampleMode = mode.parse().into_py_result()?;
    let (n, num_point) = (arrays::count(n, "n", 0)?, arrays::count(num_point, "num_point", 0)?);
    let seed = arrays::seed(seed)?;
    let indices = py
        .detach(|| sampling::resample(n, num_point, seed, mode))
        .into_py_result()?;
    Ok(Array1::from(indices).into_pyarray(py))
}
}

guarded! {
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
    n: &Bound<'py, PyAny>,
    seed: &Bound<'py, PyAny>,
) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<i64>>)> {
    let (n, seed) = (arrays::count(n, "n", 0)?, arrays::seed(seed)?);
    let vertices = arrays::contiguous::<f64>(vertices, "vertices", arrays::FLOAT, "float64")?;
    let faces = face_array(faces, vertices.shape().first().copied().unwrap_or(0))?;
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
    // Views of the rows (numpy's buffers are aligned for f64 and i64).
    let vertex_rows = rows_of_three(vertex_values);
    let face_rows = rows_of_three(faces.as_slice()?);
    let samples = py
        .detach(|| sampling::sample_surface(&vertex_rows, &face_rows, n, seed))
        .into_py_result()?;
    Ok((
        point_rows(samples.points).into_pyarray(py),
        point_rows(samples.normals).into_pyarray(py),
        Array1::from(samples.face_index).into_pyarray(py),
    ))
}
}

/// Faces as int64, checked where a cast could hide a value: an unsigned
/// index of 2**63 or more would wrap to a negative int64, and the message
/// would then show a number the caller never passed.
fn face_array<'py>(faces: &Bound<'py, PyAny>, vertex_count: usize) -> PyResult<PyReadonlyArrayDyn<'py, i64>> {
    let faces = faces.py().import("numpy")?.call_method1("asarray", (faces,)).unwrap_or_else(|_| faces.clone());
    let kind = faces.getattr("dtype").and_then(|d| d.getattr("kind")).and_then(|k| k.extract::<String>());
    if kind.is_ok_and(|k| k == "u") {
        let unsigned = arrays::contiguous::<u64>(&faces, "faces", arrays::INTEGER, "uint64")?;
        let values = unsigned.as_slice()?;
        if let Some(bad) = values.iter().position(|&v| v >= vertex_count as u64) {
            return Err(PyValueError::new_err(format!(
                "faces[{}] = {} is not a vertex index: the mesh has {vertex_count} vertices (valid 0..{vertex_count})",
                arrays::index_text(bad, unsigned.shape()),
                values[bad]
            )));
        }
    }
    arrays::contiguous::<i64>(&faces, "faces", arrays::INTEGER, "int64")
}

/// Rows of three values as `[T; 3]`, without a copy when aligned.
fn rows_of_three<T: bytemuck::Pod>(values: &[T]) -> std::borrow::Cow<'_, [[T; 3]]> {
    match bytemuck::try_cast_slice::<T, [T; 3]>(values) {
        Ok(rows) => std::borrow::Cow::Borrowed(rows),
        Err(_) => std::borrow::Cow::Owned(values.chunks_exact(3).map(|v| [v[0], v[1], v[2]]).collect()),
    }
}

/// (n, 3) float32 rows, reusing the Vec's memory (no second copy of a big
/// sample).
fn point_rows(values: Vec<[f32; 3]>) -> Array2<f32> {
    let n = values.len();
    let flat = bytemuck::allocation::try_cast_vec::<[f32; 3], f32>(values)
        .unwrap_or_else(|(_, values)| values.into_iter().flatten().collect());
    Array2::from_shape_vec((n, 3), flat).expect("n rows of 3")
}

guarded! {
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
    n: &Bound<'py, PyAny>,
    start: i128,
) -> PyResult<Bound<'py, PyArrayDyn<i64>>> {
    let n = arrays::count(n, "n", 0)?;
    let start = arrays::in_range(start, "start", 0, usize::MAX as i128)? as usize;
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
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(resample, m)?)?;
    m.add_function(wrap_pyfunction!(sample_surface, m)?)?;
    m.add_function(wrap_pyfunction!(farthest_point_sample, m)?)
}
