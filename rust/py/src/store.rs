//! Prepared files and runs: the output folder's lock, the checked header and
//! checksums of a `.room` / `.blocks` file (numpy memory-maps the arrays
//! itself), and the checks a run makes before its first room. Glue only; the
//! work is in `contextnet3d_core::s3dis::{store, output_lock, run_arguments}`.

use std::path::PathBuf;

use contextnet3d_core::s3dis::output_lock::LockedOutput;
use contextnet3d_core::s3dis::prepare::{self, RoomSource, SourceKind};
use contextnet3d_core::s3dis::run_arguments::{self, Naming};
use contextnet3d_core::s3dis::store::{self, Header};
use contextnet3d_core::blocks::{Features, Sampling};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{guarded, IntoPyResult};
use crate::options::PyBlockOptions;

/// The lock on an output folder, held until `release()` or the end of a
/// `with` block (or the process). Another run into the folder, from Python
/// or the CLI, fails naming this one, or waits with `wait=True`.
#[pyclass(name = "LockedOutput", module = "contextnet3d._native")]
pub struct PyLockedOutput {
    inner: Option<LockedOutput>,
    path: PathBuf,
}

impl PyLockedOutput {
    /// The held lock, or an error once released.
    pub fn held(&self) -> PyResult<&LockedOutput> {
        self.inner
            .as_ref()
            .ok_or_else(|| PyRuntimeError::new_err(format!("the lock on {} was released; take it again", self.path.display())))
    }
}

#[pymethods]
impl PyLockedOutput {
    #[new]
    #[pyo3(signature = (out, *, wait = false))]
    fn new(py: Python<'_>, out: PathBuf, wait: bool) -> PyResult<Self> {
        let lock = py
            .detach(|| {
                LockedOutput::acquire(&out, wait, &mut |holder| {
                    eprintln!("waiting for the run that is writing to {} ({holder})", out.display());
                })
            })
            .into_py_result()?;
        Ok(PyLockedOutput { inner: Some(lock), path: out })
    }

    /// The output folder.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    /// Releases the lock (again is a no-op).
    fn release(&mut self) {
        self.inner = None;
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    #[pyo3(signature = (*_exc))]
    fn __exit__(&mut self, _exc: &Bound<'_, pyo3::types::PyTuple>) -> bool {
        self.release();
        false
    }
}

fn read_checked(path: &std::path::Path, kind: &str) -> contextnet3d_core::Result<Header> {
    match kind {
        "room" => prepare::read_room_header(path),
        "blocks" => prepare::read_shard_header(path),
        _ => Err(contextnet3d_core::Error::invalid(format!("kind must be 'room' or 'blocks', got {kind:?}"))),
    }
}

type SourceTuple = (String, String, PathBuf, bool);

/// The rooms of a run as the core takes them.
fn room_sources(rooms: Vec<SourceTuple>) -> Vec<RoomSource> {
    rooms.into_iter().map(|(area, name, path, cached)| RoomSource { area, name, path, kind: if cached { SourceKind::CachedRoom } else { SourceKind::RawRoom } }).collect()
}

// A panic in any of these is a RuntimeError naming the function (errors::guard).
guarded! {
/// The checked header of a prepared file: `{"arrays": [(name, numpy dtype,
/// shape, byte offset)], "meta": [(key, value)]}`; a damaged file is a
/// `DataFormatError` naming it.
#[pyfunction]
fn read_prepared_header<'py>(py: Python<'py>, path: PathBuf, kind: &str) -> PyResult<Bound<'py, PyDict>> {
    let header = py.detach(|| read_checked(&path, kind)).into_py_result()?;
    let dict = PyDict::new(py);
    let arrays: Vec<(String, String, Vec<usize>, usize)> =
        header.arrays.into_iter().map(|a| (a.name, a.dtype, a.shape, a.offset)).collect();
    dict.set_item("arrays", arrays)?;
    dict.set_item("meta", header.meta)?;
    Ok(dict)
}

/// Reads every array of a prepared file once and checks it against its
/// checksum; a mismatch is a `DataFormatError` naming the file and array.
#[pyfunction]
fn verify_prepared(py: Python<'_>, path: PathBuf, kind: &str) -> PyResult<()> {
    py.detach(|| store::verify(&path, &read_checked(&path, kind)?)).into_py_result()
}

/// Checks a run's block parameters as `contextnet3d-blocks split` does; with
/// `flags` the messages name `--num-point`, else `num_point`.
#[pyfunction]
#[pyo3(signature = (*, block_size, stride, num_point, min_points, seed, sampling, features, flags = false))]
#[allow(clippy::too_many_arguments)]
fn check_block_arguments(
    block_size: f64,
    stride: f64,
    num_point: i128,
    min_points: i128,
    seed: i128,
    sampling: &str,
    features: &str,
    flags: bool,
) -> PyResult<()> {
    let naming = if flags { Naming::Flags } else { Naming::Keywords };
    let sampling: Sampling = sampling.parse().into_py_result()?;
    let features: Features = features.parse().into_py_result()?;
    run_arguments::block_options(naming, block_size, stride, num_point, min_points, seed, sampling, features)
        .into_py_result()
        .map(drop)
}

/// Checks a thread count as the CLI does (>= 1).
#[pyfunction]
#[pyo3(signature = (threads, *, flags = false))]
fn check_threads(threads: i128, flags: bool) -> PyResult<usize> {
    run_arguments::threads(if flags { Naming::Flags } else { Naming::Keywords }, threads).into_py_result()
}

/// Checks RAW and OUT before a run: RAW a folder of rooms, OUT not a file.
#[pyfunction]
fn check_paths(py: Python<'_>, raw: PathBuf, out: PathBuf) -> PyResult<()> {
    py.detach(|| run_arguments::check_paths(&raw, &out)).into_py_result()
}


/// Refuses a run whose estimated output exceeds OUT's free disk; `options`
/// is the `BlockOptions` of a split, None for a collect.
#[pyfunction]
#[pyo3(signature = (rooms, out, *, options = None))]
fn check_disk(py: Python<'_>, rooms: Vec<SourceTuple>, out: PathBuf, options: Option<PyBlockOptions>) -> PyResult<()> {
    let rooms = room_sources(rooms);
    let options = options.map(|PyBlockOptions(options)| options);
    py.detach(|| run_arguments::check_disk(&rooms, &out, options.as_ref())).into_py_result()
}

/// Refuses a run whose `rooms_in_flight` largest rooms need more memory
/// than is available (a `ValueError` saying what to change: with `flags`
/// in `--num-point` words, else `num_point`); `options` as for check_disk.
#[pyfunction]
#[pyo3(signature = (rooms, *, options = None, rooms_in_flight = 1, flags = false))]
fn check_memory(
    py: Python<'_>,
    rooms: Vec<SourceTuple>,
    options: Option<PyBlockOptions>,
    rooms_in_flight: usize,
    flags: bool,
) -> PyResult<()> {
    let rooms = room_sources(rooms);
    let options = options.map(|PyBlockOptions(options)| options);
    let naming = if flags { Naming::Flags } else { Naming::Keywords };
    py.detach(|| run_arguments::check_memory(naming, &rooms, options.as_ref(), rooms_in_flight)).into_py_result()
}
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyLockedOutput>()?;
    m.add_function(wrap_pyfunction!(read_prepared_header, m)?)?;
    m.add_function(wrap_pyfunction!(verify_prepared, m)?)?;
    m.add_function(wrap_pyfunction!(check_block_arguments, m)?)?;
    m.add_function(wrap_pyfunction!(check_threads, m)?)?;
    m.add_function(wrap_pyfunction!(check_paths, m)?)?;
    m.add_function(wrap_pyfunction!(check_disk, m)?)?;
    m.add_function(wrap_pyfunction!(check_memory, m)?)
}
