//! The core's preparation loop ([`contextnet3d_core::prepare::run`]) for
//! `contextnet3d.s3dis.prepare` / `collect`: the GIL is released for the
//! run and taken only in the progress callback, which also checks for
//! Ctrl-C, so a KeyboardInterrupt stops the run between rooms.

use std::ops::ControlFlow;
use std::path::PathBuf;

use contextnet3d_core::prepare::run::{self, Job, Progress, RunOptions};
use contextnet3d_core::prepare::{Outcome, RoomDone, RoomSource};
use contextnet3d_core::s3dis::run_arguments::Naming;
use contextnet3d_core::s3dis::BadLinePolicy;
use contextnet3d_core::Error;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{guarded, to_py_err, IntoPyResult};
use crate::options::PyBlockOptions;
use crate::s3dis::done_dict;

/// The progress of a run as calls of a Python callable
/// `progress(event, room, total, note)`: `("planned", "", rooms, "")` once,
/// then per room `("started", "Area_N/room", 0, "")` and `("finished",
/// "Area_N/room", 0, note)`, the note saying why a room was redone ("" else).
/// An exception there (a KeyboardInterrupt from the signal check, for one)
/// stops the run and is raised once the loop has returned.
struct PythonProgress {
    callback: Option<Py<PyAny>>,
    raised: Option<PyErr>,
}

impl PythonProgress {
    fn call(&mut self, event: &str, room: &str, total: usize, note: &str) -> ControlFlow<()> {
        let result = Python::attach(|py| -> PyResult<()> {
            if let Some(callback) = &self.callback {
                callback.call1(py, (event, room, total, note))?;
            }
            py.check_signals()
        });
        match result {
            Ok(()) => ControlFlow::Continue(()),
            Err(error) => {
                self.raised = Some(error);
                ControlFlow::Break(())
            }
        }
    }
}

impl Progress for PythonProgress {
    fn planned(&mut self, rooms: &[RoomSource]) {
        // An exception here is recorded and stops the run at the first room.
        let _ = self.call("planned", "", rooms.len(), "");
    }

    fn started(&mut self, source: &RoomSource) -> ControlFlow<()> {
        if self.raised.is_some() {
            return ControlFlow::Break(());
        }
        self.call("started", &run::room_name(source), 0, "")
    }

    fn finished(&mut self, source: &RoomSource, result: Result<&RoomDone, &Error>) -> ControlFlow<()> {
        let note = match result {
            Ok(RoomDone { outcome: Outcome::Redone(why), .. }) => format!("redone ({why})"),
            _ => String::new(),
        };
        self.call("finished", &run::room_name(source), 0, &note)
    }
}

guarded! {
/// Runs `collect` (`options` None) or `split` over every room of `inputs`
/// into `out`: the core's loop, which checks the paths and the free disk,
/// locks `out`, keeps or redoes each room, and writes `report.tsv` and (for
/// a split) `manifest.parquet`. Returns `{"rooms": [room dicts], "failures":
/// [("Area_N/room", exception)], "not_written": [exception per manifest or
/// report that could not be written], "summary": "N rooms (...), P
/// points[, B blocks]"}`. A refused argument is named by its keyword
/// (`num_point`), or by its flag (`--num-point`) with `flags`.
#[pyfunction]
#[pyo3(signature = (inputs, out, options = None, *, areas = Vec::new(), on_bad_line = "error", wait_for_lock = false, progress = None, flags = false))]
#[allow(clippy::too_many_arguments)]
fn prepare_run<'py>(
    py: Python<'py>,
    inputs: Vec<PathBuf>,
    out: PathBuf,
    options: Option<PyBlockOptions>,
    areas: Vec<u32>,
    on_bad_line: &str,
    wait_for_lock: bool,
    progress: Option<Py<PyAny>>,
    flags: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let policy: BadLinePolicy = on_bad_line.parse().into_py_result()?;
    let job = match options {
        Some(PyBlockOptions(options)) => Job::Split(options),
        None => Job::Collect,
    };
    let naming = if flags { Naming::Flags } else { Naming::Keywords };
    let options = RunOptions { inputs, out, job, areas, policy, wait_for_lock, naming };
    let mut progress = PythonProgress { callback: progress, raised: None };
    let result = py.detach(|| run::run(&options, &mut progress));
    if let Some(error) = progress.raised {
        return Err(error);
    }
    let done = result.into_py_result()?;
    let dict = PyDict::new(py);
    let rooms = done.done.into_iter().map(|room| done_dict(py, room)).collect::<PyResult<Vec<_>>>()?;
    dict.set_item("rooms", rooms)?;
    let failures: Vec<(String, Py<PyAny>)> =
        done.failed.into_iter().map(|(room, error)| (room, to_py_err(error).into_value(py).into_any())).collect();
    dict.set_item("failures", failures)?;
    let not_written: Vec<Py<PyAny>> = done.not_written.into_iter().map(|error| to_py_err(error).into_value(py).into_any()).collect();
    dict.set_item("not_written", not_written)?;
    dict.set_item("summary", done.summary.line(matches!(options.job, Job::Split(_))))?;
    Ok(dict)
}
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(prepare_run, m)?)
}
