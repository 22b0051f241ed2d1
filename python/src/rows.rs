//! The way back: one row of a topic (a Python dict of field name → value, as
//! `polypack.Topic.row` gives it) rebuilt into its protobuf message, so the Rust analysis
//! functions run on exactly the recorded values.

use numpy::{Element, PyReadonlyArray1};
use pyo3::PyErr;
use pyo3::conversion::FromPyObjectOwned;
use pyo3::exceptions::PyKeyError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A row dict and the prefix of the nested message being read (`state.` for `state.sigma1`).
pub struct Row<'a, 'py> {
    dict: &'a Bound<'py, PyDict>,
    prefix: String,
}

/// A message rebuilt from a row ([`crate::columns`] implements it for every message type).
pub trait FromRow: Sized {
    fn from_row(row: &Row<'_, '_>) -> PyResult<Self>;
}

impl<'a, 'py> Row<'a, 'py> {
    pub fn new(dict: &'a Bound<'py, PyDict>) -> Self {
        Row {
            dict,
            prefix: String::new(),
        }
    }

    fn key(&self, name: &str) -> String {
        format!("{}{}", self.prefix, name.trim_start_matches("r#"))
    }

    fn item(&self, name: &str) -> PyResult<Bound<'py, PyAny>> {
        let key = self.key(name);
        self.dict.get_item(&key)?.ok_or_else(|| {
            PyKeyError::new_err(format!(
                "the row has no field {key:?} (pass a row of the matching topic, e.g. \
                 recording.topic(\"/contacts\").row(k))"
            ))
        })
    }

    pub fn scalar<T: FromPyObjectOwned<'py>>(&self, name: &str) -> PyResult<T> {
        self.item(name)?.extract::<T>().map_err(Into::into)
    }

    /// A numpy array of the field's dtype is copied as one slice; anything else is converted
    /// element by element.
    pub fn repeated<T: Element + Clone + FromPyObjectOwned<'py>>(
        &self,
        name: &str,
    ) -> PyResult<Vec<T>> {
        let item = self.item(name)?;
        if let Ok(array) = item.extract::<PyReadonlyArray1<'py, T>>() {
            return Ok(match array.as_slice() {
                Ok(slice) => slice.to_vec(),
                Err(_) => array.as_array().iter().cloned().collect(),
            });
        }
        item.extract::<Vec<T>>()
    }

    /// An optional nested message: present when the row's `has_<name>` is true (or, for a row
    /// built by hand, when it has any `<name>.` field).
    pub fn nested<M: FromRow>(&self, name: &str) -> PyResult<Option<M>> {
        let present = match self.dict.get_item(self.key(&format!("has_{name}")))? {
            Some(flag) => flag.is_truthy()?,
            None => {
                let start = self.key(&format!("{name}."));
                let mut any = false;
                for key in self.dict.keys() {
                    if key.extract::<String>().is_ok_and(|k| k.starts_with(&start)) {
                        any = true;
                        break;
                    }
                }
                any
            }
        };
        if !present {
            return Ok(None);
        }
        let inner = Row {
            dict: self.dict,
            prefix: self.key(&format!("{name}.")),
        };
        M::from_row(&inner).map(Some)
    }
}

/// The message of a row dict.
pub fn message<M: FromRow>(dict: &Bound<'_, PyDict>) -> Result<M, PyErr> {
    M::from_row(&Row::new(dict))
}
