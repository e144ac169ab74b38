//! Checking arrays where they enter Rust.
//!
//! Anything array-like is accepted; it is converted (without a copy when it
//! already fits) to a C-contiguous array of the working dtype, so strided
//! views and float64 input just work. Wrong kinds of data are a `TypeError`,
//! wrong shapes and non-finite values a `ValueError`, each naming the argument
//! and what arrived.

use numpy::{Element, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// dtype kinds numpy uses: floating point, signed and unsigned integers.
pub const FLOAT: &[u8] = b"f";
pub const INTEGER: &[u8] = b"iu";

fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")),
    }
}

/// `value` as a read-only C-contiguous array of `T` (numpy dtype `target`),
/// provided its dtype kind is one of `kinds`.
pub fn contiguous<'py, T: Element>(
    value: &Bound<'py, PyAny>,
    name: &str,
    kinds: &[u8],
    target: &str,
) -> PyResult<PyReadonlyArrayDyn<'py, T>> {
    let py = value.py();
    let numpy = py.import("numpy")?;
    let array = match value.downcast::<PyUntypedArray>() {
        Ok(array) => array.clone(),
        Err(_) => numpy
            .call_method1("asarray", (value,))
            .and_then(|a| Ok(a.downcast_into::<PyUntypedArray>()?))
            .map_err(|_| {
                PyTypeError::new_err(format!(
                    "{name} must be a numpy array (or convertible to one), got {}",
                    value.get_type().name().map_or_else(|_| "?".into(), |n| n.to_string())
                ))
            })?,
    };
    let dtype = array.dtype();
    if !kinds.contains(&dtype.kind()) {
        let wanted = if kinds == FLOAT { "float32 or float64" } else { "an integer dtype" };
        return Err(PyTypeError::new_err(format!(
            "{name} must have dtype {wanted}, got {} (shape {})",
            dtype.str()?,
            shape_text(array.shape())
        )));
    }
    if target == "float32" && dtype.kind() == b'f' && dtype.itemsize() > 4 {
        check_float32_range(&array, name)?;
    }
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", target)?;
    let converted = numpy.call_method("ascontiguousarray", (&array,), Some(&kwargs))?;
    Ok(converted.downcast_into::<PyArrayDyn<T>>()?.readonly())
}

/// Refuses finite values of a wider float array that float32 cannot hold:
/// numpy's cast would turn them into inf (with a RuntimeWarning), and the
/// error would then call a finite value non-finite. NaN and inf pass, for
/// [`check_finite`] to report after the cast.
fn check_float32_range(array: &Bound<'_, PyUntypedArray>, name: &str) -> PyResult<()> {
    let wide = contiguous_f64(array)?;
    let values = wide.as_slice()?;
    let shape = array.shape();
    if let Some(flat) = values.iter().position(|&v| v.is_finite() && !(v as f32).is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{name}[{}] = {:e} is beyond float32's range (largest magnitude {:e}): the kernels \
             compute in float32; rescale the coordinates (e.g. to metres) or drop such points first",
            index_text(flat, shape),
            values[flat],
            f32::MAX
        )));
    }
    Ok(())
}

/// A float array as C-contiguous float64: a view when it already is one.
fn contiguous_f64<'py>(array: &Bound<'py, PyUntypedArray>) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    let py = array.py();
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    let converted = py.import("numpy")?.call_method("ascontiguousarray", (array,), Some(&kwargs))?;
    Ok(converted.downcast_into::<PyArrayDyn<f64>>()?.readonly())
}

/// The index `[i, j, ...]` of flat position `flat` in a C-ordered `shape`.
pub fn index_text(flat: usize, shape: &[usize]) -> String {
    let mut index = Vec::with_capacity(shape.len());
    let mut rest = flat;
    for &dim in shape.iter().rev() {
        index.push(rest % dim.max(1));
        rest /= dim.max(1);
    }
    index.reverse();
    index.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")
}

/// A count or seed argument: a Python (or numpy) integer in
/// `[minimum, maximum]`, else a `ValueError` naming the argument, the value
/// and the range (pyo3's own conversion raises `OverflowError` for -1 or
/// 2**64, which `except ValueError` misses and which names no argument).
/// Callers cast the result to the type whose range they gave.
pub fn whole_number(value: &Bound<'_, PyAny>, name: &str, minimum: i128, maximum: i128) -> PyResult<i128> {
    if value.is_instance_of::<pyo3::types::PyBool>() {
        return Err(PyTypeError::new_err(format!("{name} must be an integer, got a bool ({value})")));
    }
    match value.extract::<i128>() {
        Ok(number) => in_range(number, name, minimum, maximum),
        Err(e) if e.is_instance_of::<pyo3::exceptions::PyOverflowError>(value.py()) => {
            Err(out_of_range(&value.to_string(), name, minimum, maximum))
        }
        Err(_) => Err(PyTypeError::new_err(format!(
            "{name} must be an integer, got {} ({value})",
            value.get_type().name().map_or_else(|_| "?".into(), |n| n.to_string())
        ))),
    }
}

/// `number` if it lies in `[minimum, maximum]`, else [`whole_number`]'s
/// `ValueError` (for arguments with a default, which pyo3 extracts itself).
pub fn in_range(number: i128, name: &str, minimum: i128, maximum: i128) -> PyResult<i128> {
    if number < minimum || number > maximum {
        return Err(out_of_range(&number.to_string(), name, minimum, maximum));
    }
    Ok(number)
}

fn out_of_range(shown: &str, name: &str, minimum: i128, maximum: i128) -> PyErr {
    let wanted = if minimum == 0 { "a non-negative whole number".to_owned() } else { format!("a whole number >= {minimum}") };
    PyValueError::new_err(format!("{name} must be {wanted} (at most {maximum}), got {shown}"))
}

/// [`whole_number`] for a count, as usize.
pub fn count(value: &Bound<'_, PyAny>, name: &str, minimum: usize) -> PyResult<usize> {
    // usize <= 64 bits on every supported platform: the casts are exact.
    Ok(whole_number(value, name, minimum as i128, usize::MAX as i128)? as usize)
}

/// [`whole_number`] for a seed: any value a u64 holds.
pub fn seed(value: &Bound<'_, PyAny>) -> PyResult<u64> {
    Ok(whole_number(value, "seed", 0, i128::from(u64::MAX))? as u64)
}

/// Points as a float32 array whose last axis is 3, with `allowed_ndim`
/// leading-plus-point axes (2: (N, 3); 3: (B, N, 3)). Rejects NaN and inf.
pub fn points<'py>(
    value: &Bound<'py, PyAny>,
    name: &str,
    allowed_ndim: &[usize],
) -> PyResult<PyReadonlyArrayDyn<'py, f32>> {
    let array = point_array(value, name, allowed_ndim)?;
    check_finite(array.as_slice()?, name, array.shape())?;
    Ok(array)
}

/// [`points`] without the finiteness check, for kernels that make it
/// themselves in a pass they need anyway (the S3DIS block split takes the
/// room's maxima in the same pass).
pub fn point_array<'py>(
    value: &Bound<'py, PyAny>,
    name: &str,
    allowed_ndim: &[usize],
) -> PyResult<PyReadonlyArrayDyn<'py, f32>> {
    let array = contiguous::<f32>(value, name, FLOAT, "float32")?;
    let shape = array.shape();
    if !allowed_ndim.contains(&shape.len()) || shape.last() != Some(&3) {
        let forms = allowed_ndim
            .iter()
            .map(|d| match d {
                2 => "(N, 3)",
                3 => "(B, N, 3)",
                _ => "(..., 3)",
            })
            .collect::<Vec<_>>()
            .join(" or ");
        return Err(PyValueError::new_err(format!(
            "{name} must have shape {forms} (x, y, z per point), got {}",
            shape_text(shape)
        )));
    }
    Ok(array)
}

/// Rejects NaN and inf, naming the first offending element.
pub fn check_finite(values: &[f32], name: &str, shape: &[usize]) -> PyResult<()> {
    // Whole blocks first (a loop without an early exit vectorises), and the
    // first bad value only once a block has one.
    const BLOCK: usize = 4096;
    let first_bad = values
        .chunks(BLOCK)
        .position(|block| !block.iter().fold(true, |ok, v| ok & v.is_finite()))
        .and_then(|b| values[b * BLOCK..].iter().position(|v| !v.is_finite()).map(|i| b * BLOCK + i));
    if let Some(flat) = first_bad {
        return Err(PyValueError::new_err(format!(
            "{name} holds a non-finite value ({}) at index [{}]; drop or repair such points first",
            values[flat],
            index_text(flat, shape)
        )));
    }
    Ok(())
}

/// A flat float32 slice of xyz triples as `[f32; 3]` points.
pub fn as_points(values: &[f32]) -> Vec<[f32; 3]> {
    values.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect()
}

/// The same without a copy when the memory is suitably aligned (it always is
/// for arrays numpy allocated).
pub fn view_points(values: &[f32]) -> std::borrow::Cow<'_, [[f32; 3]]> {
    match bytemuck::try_cast_slice::<f32, [f32; 3]>(values) {
        Ok(points) => std::borrow::Cow::Borrowed(points),
        Err(_) => std::borrow::Cow::Owned(as_points(values)),
    }
}
