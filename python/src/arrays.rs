//! A [`Table`] handed to Python: each column's `Vec` becomes a numpy array that owns it (no copy),
//! reshaped to (rows, width) when every row of a repeated field has the same length.

use numpy::{Element, IntoPyArray, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::columns::{Table, Values};

/// The width shared by every row of a repeated field, or `None` (ragged, or no rows).
fn uniform_width(offsets: &[u64]) -> Option<usize> {
    let width = offsets.get(1)? - offsets[0];
    offsets
        .windows(2)
        .all(|w| w[1] - w[0] == width)
        .then_some(width as usize)
}

fn array<'py, T: Element>(
    py: Python<'py>,
    values: Vec<T>,
    shape: Option<[usize; 2]>,
) -> PyResult<Bound<'py, PyAny>> {
    let flat = values.into_pyarray(py);
    Ok(match shape {
        Some(shape) => flat.reshape(shape)?.into_any(),
        None => flat.into_any(),
    })
}

/// `{"log_time": u64[rows], "columns": {name: array}, "offsets": {name: u64[rows + 1]}}`;
/// string fields are lists of `str`, and only repeated fields have offsets.
pub fn table<'py>(py: Python<'py>, table: Table) -> PyResult<Bound<'py, PyDict>> {
    let rows = table.rows();
    let out = PyDict::new(py);
    out.set_item("log_time", table.log_time.into_pyarray(py))?;
    let columns = PyDict::new(py);
    let offsets = PyDict::new(py);
    for column in table.columns {
        let shape = column
            .offsets
            .as_deref()
            .and_then(uniform_width)
            .map(|width| [rows, width]);
        let values = match column.values {
            Values::F64(v) => array(py, v, shape)?,
            Values::U64(v) => array(py, v, shape)?,
            Values::U32(v) => array(py, v, shape)?,
            Values::I32(v) => array(py, v, shape)?,
            Values::Bool(v) => array(py, v, shape)?,
            Values::Str(v) => PyList::new(py, v)?.into_any(),
        };
        columns.set_item(&column.name, values)?;
        if let Some(o) = column.offsets {
            offsets.set_item(&column.name, o.into_pyarray(py))?;
        }
    }
    out.set_item("columns", columns)?;
    out.set_item("offsets", offsets)?;
    Ok(out)
}
