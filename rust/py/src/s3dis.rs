//! S3DIS preparation: reading raw rooms, cutting blocks, bulk preparation.
//! Glue only; the work is in `contextnet3d_core::s3dis`.

use std::borrow::Cow;
use std::path::PathBuf;

use contextnet3d_core::s3dis::prepare::{self, Outcome, RoomDone};
use contextnet3d_core::blocks::{self, BlockPlan, RandomBlockOptions, RandomBlockSampler};
use contextnet3d_core::s3dis::{self, BadLinePolicy, ReportEntry, Room, SourceFile};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays;
use crate::errors::{guarded, IntoPyResult};
use crate::options::PyBlockOptions;

type Report = Vec<(String, u64, &'static str, String, String)>;

fn report_rows(report: Vec<ReportEntry>) -> Report {
    report
        .into_iter()
        .map(|r| (r.file.to_string_lossy().into_owned(), r.line, r.action.as_str(), r.text, r.detail))
        .collect()
}

/// (N, K) rows as a numpy-ready array, reusing the Vec's memory: rows of K
/// plain values are K values in a row, so the cast moves no data (a room's
/// xyz and colours, 15 MB a million points, used to be copied here).
pub(crate) fn rows<T: numpy::Element + bytemuck::Pod, const K: usize>(values: Vec<[T; K]>) -> Array2<T> {
    let n = values.len();
    let flat = bytemuck::allocation::try_cast_vec::<[T; K], T>(values)
        .unwrap_or_else(|(_, values)| values.into_iter().flatten().collect());
    Array2::from_shape_vec((n, K), flat).expect("n rows of K")
}

/// The fields of a room as a dict of numpy arrays (the Python `Room` wraps it).
fn room_dict(py: Python<'_>, room: Room) -> PyResult<Bound<'_, PyDict>> {
    let dict = PyDict::new(py);
    dict.set_item("area", room.area)?;
    dict.set_item("name", room.name)?;
    dict.set_item("offset", Array1::from(room.offset.to_vec()).into_pyarray(py))?;
    let n = room.xyz.len();
    dict.set_item("xyz", rows(room.xyz).into_pyarray(py))?;
    dict.set_item("rgb", rows(room.rgb).into_pyarray(py))?;
    dict.set_item("label", Array1::from(room.label).into_pyarray(py))?;
    dict.set_item("report", report_rows(room.report))?;
    // The float64 x, y that block membership is decided on (None where
    // unknown), and the points' files, to name a point's line in errors.
    if room.xy64.len() == n && n > 0 {
        dict.set_item("xy64", rows(room.xy64).into_pyarray(py))?;
    } else {
        dict.set_item("xy64", py.None())?;
    }
    let sources: Vec<(String, usize)> = room.sources.into_iter().map(|s| (s.path.to_string_lossy().into_owned(), s.first)).collect();
    dict.set_item("sources", sources)?;
    Ok(dict)
}

guarded! {
/// Reads `room_dir/Annotations/*.txt`; see `contextnet3d.s3dis.load_room`.
#[pyfunction]
#[pyo3(signature = (room_dir, *, on_bad_line = "error"))]
fn load_room<'py>(py: Python<'py>, room_dir: PathBuf, on_bad_line: &str) -> PyResult<Bound<'py, PyDict>> {
    let policy: BadLinePolicy = on_bad_line.parse().into_py_result()?;
    let room = py.detach(|| s3dis::load_room(&room_dir, policy)).into_py_result()?;
    room_dict(py, room)
}
}

/// A room's points, colours and labels as the Rust core takes them.
type RoomViews<'a> = (Cow<'a, [[f32; 3]]>, &'a [[u8; 3]], &'a [u8]);

/// The arrays of a room as the Rust core takes them, checked: xyz float32
/// (N, 3), rgb uint8 (N, 3), label uint8 (N,).
struct RoomArrays<'py> {
    xyz: PyReadonlyArrayDyn<'py, f32>,
    rgb: PyReadonlyArrayDyn<'py, u8>,
    label: PyReadonlyArrayDyn<'py, u8>,
}

impl<'py> RoomArrays<'py> {
    fn new(xyz: &Bound<'py, PyAny>, rgb: &Bound<'py, PyAny>, label: &Bound<'py, PyAny>) -> PyResult<Self> {
        // Finiteness is the core's to check: it takes the maxima in the same pass.
        let xyz = arrays::point_array(xyz, "xyz", &[2])?;
        let rgb = arrays::contiguous::<u8>(rgb, "rgb", arrays::INTEGER, "uint8")?;
        let label = arrays::contiguous::<u8>(label, "label", arrays::INTEGER, "uint8")?;
        let n = xyz.shape()[0];
        if rgb.shape() != [n, 3] {
            return Err(PyValueError::new_err(format!("rgb must have shape ({n}, 3) like xyz, got {:?}", rgb.shape())));
        }
        if label.shape() != [n] {
            return Err(PyValueError::new_err(format!("label must have shape ({n},) like xyz, got {:?}", label.shape())));
        }
        Ok(RoomArrays { xyz, rgb, label })
    }

    /// (points, colours, labels); views, not copies ([u8; 3] has alignment
    /// 1, and the shapes were checked).
    fn views(&self) -> PyResult<RoomViews<'_>> {
        Ok((arrays::view_points(self.xyz.as_slice()?), bytemuck::cast_slice(self.rgb.as_slice()?), self.label.as_slice()?))
    }
}

/// (features, labels, indices, origins, counts), as `Blocks` takes them.
type BlockArrays<'py> = (
    Bound<'py, PyArray3<f32>>,
    Bound<'py, PyArray2<u8>>,
    Bound<'py, PyArray2<i64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<i64>>,
);

/// The rows of `blocks` blocks of `num_point` points, allocated by numpy and
/// written by `fill` without the GIL; `fill` returns the origins and counts.
/// numpy allocates them because for large arrays it asks the kernel for huge
/// pages, which makes faulting in fresh memory several times cheaper than a
/// Vec's 4 KiB pages (see `BlockPlan`).
fn numpy_blocks<'py, F>(py: Python<'py>, blocks: usize, num_point: usize, fill: F) -> PyResult<BlockArrays<'py>>
where
    F: FnOnce(&mut [f32], &mut [u8], &mut [i64]) -> contextnet3d_core::error::Result<(Vec<[f64; 2]>, Vec<i64>)> + Send,
{
    // Through numpy.zeros, so that an output too large for memory is numpy's
    // MemoryError naming the shape, not a panic.
    let numpy = py.import("numpy")?;
    let features = numpy.call_method1("zeros", ((blocks, num_point, blocks::CHANNELS), "float32"))?.downcast_into::<PyArray3<f32>>()?;
    let labels = numpy.call_method1("zeros", ((blocks, num_point), "uint8"))?.downcast_into::<PyArray2<u8>>()?;
    let indices = numpy.call_method1("zeros", ((blocks, num_point), "int64"))?.downcast_into::<PyArray2<i64>>()?;
    let (origins, counts) = {
        let (mut f, mut l, mut i) = (features.readwrite(), labels.readwrite(), indices.readwrite());
        let (f, l, i) = (f.as_slice_mut()?, l.as_slice_mut()?, i.as_slice_mut()?);
        py.detach(|| fill(f, l, i)).into_py_result()?
    };
    Ok((features, labels, indices, rows(origins).into_pyarray(py), Array1::from(counts).into_pyarray(py)))
}

guarded! {
/// Cuts a room into blocks; see `contextnet3d.s3dis.room_blocks`.
/// Returns (features, labels, indices, origins, counts).
/// `xy64` (float64 (N, 2)), where given, decides membership and the grid's
/// extent (PointNet's rule); `sources` ((path, first point) per file) lets
/// an error about one point name its file and line.
#[pyfunction]
#[pyo3(signature = (xyz, rgb, label, options, *, xy64 = None, sources = Vec::new()))]
fn room_blocks<'py>(
    py: Python<'py>,
    xyz: &Bound<'py, PyAny>,
    rgb: &Bound<'py, PyAny>,
    label: &Bound<'py, PyAny>,
    options: PyBlockOptions,
    xy64: Option<&Bound<'py, PyAny>>,
    sources: Vec<(PathBuf, usize)>,
) -> PyResult<BlockArrays<'py>> {
    let PyBlockOptions(options) = options;
    let num_point = options.num_point;
    let room = RoomArrays::new(xyz, rgb, label)?;
    let (points, colours, labels) = room.views()?;
    let sources: Vec<SourceFile> = sources.into_iter().map(|(path, first)| SourceFile { path, first }).collect();
    let locate = |index: usize| s3dis::room::locate_point(&sources, index);
    let coordinates = match xy64 {
        Some(value) => {
            let array = arrays::contiguous::<f64>(value, "xy64", arrays::FLOAT, "float64")?;
            if array.shape() != [points.len(), 2] {
                return Err(PyValueError::new_err(format!("xy64 must have shape ({}, 2) like xyz, got {:?}", points.len(), array.shape())));
            }
            Some(array)
        }
        None => None,
    };
    let plan = match &coordinates {
        Some(array) => {
            let xy: &[[f64; 2]] = bytemuck::cast_slice(array.as_slice()?);
            py.detach(|| BlockPlan::with_coordinates(&points, xy, colours, labels, &options, &locate)).into_py_result()?
        }
        None => py.detach(|| BlockPlan::with_coordinates(&points, &points, colours, labels, &options, &locate)).into_py_result()?,
    };
    numpy_blocks(py, plan.len(), num_point, |f, l, i| {
        plan.fill(f, l, i)?;
        Ok((plan.origins().to_vec(), plan.counts()))
    })
}
}

guarded! {
/// Draws blocks at random places; see `contextnet3d.s3dis.random_blocks`.
/// Returns (features, labels, indices, origins, counts).
#[pyfunction]
#[pyo3(signature = (xyz, rgb, label, options, *, count, attempts))]
fn random_blocks<'py>(
    py: Python<'py>,
    xyz: &Bound<'py, PyAny>,
    rgb: &Bound<'py, PyAny>,
    label: &Bound<'py, PyAny>,
    options: PyBlockOptions,
    count: usize,
    attempts: usize,
) -> PyResult<BlockArrays<'py>> {
    // The stride is the grid's and not used here.
    let PyBlockOptions(block) = options;
    let num_point = block.num_point;
    let options = RandomBlockOptions { count, block, attempts };
    options.validate().into_py_result()?;
    let room = RoomArrays::new(xyz, rgb, label)?;
    let (points, colours, labels) = room.views()?;
    numpy_blocks(py, count, num_point, |f, l, i| blocks::random::random_blocks_into(&points, colours, labels, &options, f, l, i))
}
}

/// A room indexed once for drawing random blocks again and again; see
/// `contextnet3d.s3dis.RandomBlockSampler`. Holds copies of the arrays.
#[pyclass(name = "RandomBlockSampler", module = "contextnet3d._native", frozen)]
struct PyRandomBlockSampler {
    sampler: RandomBlockSampler,
}

#[pymethods]
impl PyRandomBlockSampler {
    #[new]
    #[pyo3(signature = (xyz, rgb, label, options, *, attempts))]
    fn new(
        py: Python<'_>,
        xyz: &Bound<'_, PyAny>,
        rgb: &Bound<'_, PyAny>,
        label: &Bound<'_, PyAny>,
        options: PyBlockOptions,
        attempts: usize,
    ) -> PyResult<Self> {
        // The stride is the grid's and the seed is each draw's: neither is used here.
        let PyBlockOptions(block) = options;
        let room = RoomArrays::new(xyz, rgb, label)?;
        let (points, colours, labels) = room.views()?;
        let sampler = py.detach(|| RandomBlockSampler::new(&points, colours, labels, &block, attempts)).into_py_result()?;
        Ok(PyRandomBlockSampler { sampler })
    }

    /// (features, labels, indices, origins, counts) of `count` blocks drawn from `seed`.
    fn draw<'py>(&self, py: Python<'py>, count: usize, seed: u64) -> PyResult<BlockArrays<'py>> {
        let sampler = &self.sampler;
        numpy_blocks(py, count, sampler.options().num_point, |f, l, i| sampler.draw_into(count, seed, f, l, i))
    }

    fn __len__(&self) -> usize {
        self.sampler.len()
    }
}

/// A room to prepare, as Python sees it: (area, name, path, cached).
type SourceTuple = (String, String, PathBuf, bool);

guarded! {
/// The rooms under a raw tree, an Area folder or a collect output, in
/// (area number, room name) order, as (area, name, path, cached) tuples.
#[pyfunction]
#[pyo3(signature = (input, *, areas = Vec::new()))]
fn find_rooms(py: Python<'_>, input: PathBuf, areas: Vec<u32>) -> PyResult<Vec<SourceTuple>> {
    let rooms = py.detach(|| prepare::find_rooms(&input, &areas)).into_py_result()?;
    Ok(rooms.into_iter().map(|r| { let cached = r.is_cached(); (r.area, r.name, r.path, cached) }).collect())
}
}

pub fn done_dict(py: Python<'_>, done: RoomDone) -> PyResult<Bound<'_, PyDict>> {
    let dict = PyDict::new(py);
    let (outcome, reason) = match done.outcome {
        Outcome::Written => ("written", None),
        Outcome::Skipped => ("skipped", None),
        Outcome::Redone(why) => ("redone", Some(why)),
    };
    dict.set_item("area", done.area)?;
    dict.set_item("name", done.name)?;
    dict.set_item("outcome", outcome)?;
    dict.set_item("reason", reason)?;
    dict.set_item("output", done.output.to_string_lossy().replace('\\', "/"))?;
    dict.set_item("points", done.points)?;
    dict.set_item("origins", rows(done.origins).into_pyarray(py))?;
    dict.set_item("counts", Array1::from(done.counts).into_pyarray(py))?;
    dict.set_item("report", report_rows(done.report))?;
    Ok(dict)
}

guarded! {
/// Reads a cached `.room` file back (the fields of a `Room`).
#[pyfunction]
fn read_room_file<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let room = py.detach(|| prepare::read_room_file(&path)).into_py_result()?;
    room_dict(py, room)
}
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(load_room, m)?)?;
    m.add_function(wrap_pyfunction!(room_blocks, m)?)?;
    m.add_function(wrap_pyfunction!(random_blocks, m)?)?;
    m.add_class::<PyRandomBlockSampler>()?;
    m.add_function(wrap_pyfunction!(find_rooms, m)?)?;
    m.add_function(wrap_pyfunction!(read_room_file, m)?)
}
