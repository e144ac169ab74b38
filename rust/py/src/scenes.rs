//! Scenes: reading any supported scan, streaming one in chunks, writing PLY
//! and labelled LAS copies. Glue only; the work is in
//! `contextnet3d_core::scenes`.

use std::path::PathBuf;
use std::sync::Mutex;

use contextnet3d_core::scenes::{self, Scene, SceneChunk, SceneReader};
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays;
use crate::errors::{guarded, IntoPyResult};
use crate::s3dis::rows;

/// The fields of a scene as a dict of numpy arrays (the Python `Scene` wraps it).
fn scene_dict(py: Python<'_>, scene: Scene) -> PyResult<Bound<'_, PyDict>> {
    let dict = PyDict::new(py);
    dict.set_item("name", scene.name)?;
    dict.set_item("offset", Array1::from(scene.offset.to_vec()).into_pyarray(py))?;
    dict.set_item("xyz", rows(scene.xyz).into_pyarray(py))?;
    dict.set_item("xy64", rows(scene.xy64).into_pyarray(py))?;
    match scene.rgb {
        Some(rgb) => dict.set_item("rgb", rows(rgb).into_pyarray(py))?,
        None => dict.set_item("rgb", py.None())?,
    }
    match scene.labels {
        Some(labels) => dict.set_item("labels", Array1::from(labels).into_pyarray(py))?,
        None => dict.set_item("labels", py.None())?,
    }
    dict.set_item("source", scene.source)?;
    dict.set_item("format", scene.format.as_str())?;
    Ok(dict)
}

/// A chunk as a dict: xyz float64 (n, 3) in the scan's own coordinates, rgb
/// uint8 (n, 3) or None, labels uint8 (n,) or None.
fn chunk_dict(py: Python<'_>, chunk: SceneChunk) -> PyResult<Bound<'_, PyDict>> {
    let dict = PyDict::new(py);
    dict.set_item("xyz", rows(chunk.xyz).into_pyarray(py))?;
    match chunk.rgb {
        Some(rgb) => dict.set_item("rgb", rows(rgb).into_pyarray(py))?,
        None => dict.set_item("rgb", py.None())?,
    }
    match chunk.labels {
        Some(labels) => dict.set_item("labels", Array1::from(labels).into_pyarray(py))?,
        None => dict.set_item("labels", py.None())?,
    }
    Ok(dict)
}

guarded! {
/// Reads a scene file or S3DIS room folder; see `contextnet3d.scenes.read_scene`.
#[pyfunction]
fn read_scene(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyDict>> {
    let scene = py.detach(|| scenes::read_scene(&path)).into_py_result()?;
    scene_dict(py, scene)
}

/// Writes binary little-endian PLY; see `contextnet3d.scenes.write_ply`.
#[pyfunction]
#[pyo3(signature = (path, xyz, rgb = None, labels = None))]
fn write_ply(py: Python<'_>, path: PathBuf, xyz: &Bound<'_, PyAny>, rgb: Option<&Bound<'_, PyAny>>, labels: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
    let xyz = arrays::contiguous::<f64>(xyz, "xyz", arrays::FLOAT, "float64")?;
    let n = xyz.shape()[0];
    if xyz.shape().len() != 2 || xyz.shape()[1] != 3 {
        return Err(PyValueError::new_err(format!("xyz must have shape (N, 3), got {:?}", xyz.shape())));
    }
    let rgb = rgb.map(|r| arrays::contiguous::<u8>(r, "rgb", arrays::INTEGER, "uint8")).transpose()?;
    if let Some(rgb) = &rgb {
        if rgb.shape() != [n, 3] {
            return Err(PyValueError::new_err(format!("rgb must have shape ({n}, 3) like xyz, got {:?}", rgb.shape())));
        }
    }
    let labels = labels.map(|l| arrays::contiguous::<u8>(l, "labels", arrays::INTEGER, "uint8")).transpose()?;
    if let Some(labels) = &labels {
        if labels.shape() != [n] {
            return Err(PyValueError::new_err(format!("labels must have shape ({n},) like xyz, got {:?}", labels.shape())));
        }
    }
    let points: Vec<[f64; 3]> = xyz.as_slice()?.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
    let rgb_rows: Option<&[[u8; 3]]> = match &rgb {
        Some(rgb) => Some(bytemuck::cast_slice(rgb.as_slice()?)),
        None => None,
    };
    let label_slice = match &labels {
        Some(labels) => Some(labels.as_slice()?),
        None => None,
    };
    py.detach(|| scenes::write_ply(&path, &points, rgb_rows, label_slice)).into_py_result()
}

/// Copies a LAS/LAZ file with its classification set to `labels`; see
/// `contextnet3d.scenes.write_las_with_labels`.
#[pyfunction]
#[pyo3(signature = (input, output, labels, *, chunk_points = 1 << 20))]
fn write_las_with_labels(py: Python<'_>, input: PathBuf, output: PathBuf, labels: &Bound<'_, PyAny>, chunk_points: usize) -> PyResult<()> {
    let labels = arrays::contiguous::<u8>(labels, "labels", arrays::INTEGER, "uint8")?;
    if labels.shape().len() != 1 {
        return Err(PyValueError::new_err(format!("labels must have shape (N,), got {:?}", labels.shape())));
    }
    let labels = labels.as_slice()?;
    py.detach(|| scenes::write_las_with_labels(&input, &output, labels, chunk_points)).into_py_result()
}
}

/// A scan's points a chunk at a time; see `contextnet3d.scenes.SceneReader`.
#[pyclass(name = "SceneReader", module = "contextnet3d._native", frozen)]
pub struct PySceneReader {
    inner: Mutex<Option<SceneReader>>,
    path: PathBuf,
}

impl PySceneReader {
    fn with<T>(&self, f: impl FnOnce(&mut SceneReader) -> PyResult<T>) -> PyResult<T> {
        let mut guard = self.inner.lock().map_err(|_| PyRuntimeError::new_err("the reader was poisoned by an earlier error"))?;
        match guard.as_mut() {
            Some(reader) => f(reader),
            None => Err(PyValueError::new_err(format!("the reader of {} is closed", self.path.display()))),
        }
    }
}

#[pymethods]
impl PySceneReader {
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        crate::errors::guard("SceneReader", || {
            let reader = py.detach(|| SceneReader::open(&path)).into_py_result()?;
            Ok(PySceneReader { inner: Mutex::new(Some(reader)), path })
        })
    }

    fn __len__(&self) -> PyResult<usize> {
        self.with(|r| Ok(r.len() as usize))
    }

    #[getter]
    fn format(&self) -> PyResult<&'static str> {
        self.with(|r| Ok(r.format().as_str()))
    }

    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    /// ((min x, y, z), (max x, y, z)) in float64.
    fn bounds(&self, py: Python<'_>) -> PyResult<([f64; 3], [f64; 3])> {
        crate::errors::guard("SceneReader.bounds", || self.with(|r| py.detach(move || r.bounds()).into_py_result()))
    }

    /// The next chunk as a dict (xyz float64, rgb, labels), or None at the end.
    fn read_chunk<'py>(&self, py: Python<'py>, max_points: &Bound<'py, PyAny>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let max_points = arrays::count(max_points, "max_points", 1)?;
        crate::errors::guard("SceneReader.read_chunk", || {
            let chunk = self.with(|r| py.detach(|| r.read_chunk(max_points)).into_py_result())?;
            chunk.map(|c| chunk_dict(py, c)).transpose()
        })
    }

    /// Closes the file; later calls raise ValueError.
    fn close(&self) -> PyResult<()> {
        let mut guard = self.inner.lock().map_err(|_| PyRuntimeError::new_err("the reader was poisoned by an earlier error"))?;
        guard.take();
        Ok(())
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(read_scene, m)?)?;
    m.add_function(wrap_pyfunction!(write_ply, m)?)?;
    m.add_function(wrap_pyfunction!(write_las_with_labels, m)?)?;
    m.add_class::<PySceneReader>()
}
