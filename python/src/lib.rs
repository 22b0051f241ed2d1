//! `polypack._polypack`: the Rust side of the Python package. It reads recordings with
//! polypack's own reader into columns ([`columns`], [`arrays`]) and runs polypack's own analysis;
//! nothing here computes a physical quantity. `python/polypack/__init__.py` is the public API.

use std::path::PathBuf;

use polypack::analysis::recording::{AnalysisError, analyse};
use polypack::analysis::{envelope, fabric, failure, probe, replay, state};
use polypack::record::{self, FrameKind, RecordError, Recording, proto, topic};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

mod arrays;
mod columns;
mod rows;

use columns::Table;

create_exception!(
    _polypack,
    RecordingError,
    PyException,
    "A recording that cannot be read: missing, not MCAP, or damaged. The message is the CLI's \
     (file and byte offset); `offset` is the byte offset of the damage, or None."
);

/// The Python exception of a reader error, with its message and byte offset.
fn recording_error(py: Python<'_>, message: String, offset: Option<u64>) -> PyErr {
    let err = RecordingError::new_err(message);
    // Setting an attribute on a fresh exception instance cannot fail in practice; should it, the
    // message still carries the offset.
    let _ = err.value(py).setattr("offset", offset);
    err
}

fn record_error(py: Python<'_>, e: RecordError) -> PyErr {
    let offset = e.offset();
    recording_error(py, e.to_string(), offset)
}

/// What `polypack info` warns for an unfinished file.
fn truncation_warning(rec: &Recording) -> Option<String> {
    rec.truncation().map(|t| {
        format!(
            "{} is {t}. Every complete chunk before byte {} was read.",
            rec.path().display(),
            t.valid_bytes
        )
    })
}

/// The recorded topics to read: those asked for (standard names only), or every standard
/// topic the file has, in `topic::ALL` order.
fn topics_to_read(
    rec: &Recording,
    asked: Option<Vec<String>>,
) -> PyResult<Vec<(&'static str, FrameKind)>> {
    match asked {
        None => Ok(topic::ALL
            .into_iter()
            .filter(|(name, _)| rec.channel(name).is_some())
            .collect()),
        Some(asked) => asked
            .iter()
            .map(|name| {
                topic::ALL
                    .into_iter()
                    .find(|(t, _)| t == name)
                    .ok_or_else(|| {
                        PyValueError::new_err(format!(
                            "{name:?} is not a polypack topic; the topics are {}",
                            topic::ALL.map(|(t, _)| t).join(", ")
                        ))
                    })
            })
            .collect(),
    }
}

/// Everything `read` hands to Python, built without the GIL.
struct Read {
    path: String,
    complete: bool,
    truncation: Option<String>,
    tables: Vec<(&'static str, Table)>,
    metadata: Vec<record::MetadataRecord>,
    attachments: Vec<record::AttachmentRecord>,
}

fn read_recording(
    path: &PathBuf,
    asked: Option<Vec<String>>,
    start: Option<f64>,
    end: Option<f64>,
) -> Result<PyResult<Read>, RecordError> {
    let rec = Recording::open(path)?;
    let topics = match topics_to_read(&rec, asked) {
        Ok(t) => t,
        Err(e) => return Ok(Err(e)),
    };
    let names: Vec<&str> = topics.iter().map(|(t, _)| *t).collect();
    let mut tables: Vec<Table> = topics.iter().map(|&(_, k)| Table::of_kind(k)).collect();
    let from = start.and_then(record::log_time).unwrap_or(0);
    let until = end.map_or(u64::MAX, |t| record::log_time(t).unwrap_or(0));
    for item in rec.frames_from(&names, start.unwrap_or(0.0)) {
        let item = item?;
        // polypack logs in time order, so nothing after `until` is wanted.
        if item.log_time > until {
            break;
        }
        if item.log_time >= from {
            columns::push_frame(&mut tables[item.topic], item.log_time, &item.frame);
        }
    }
    Ok(Ok(Read {
        path: path.display().to_string(),
        complete: rec.is_complete(),
        truncation: truncation_warning(&rec),
        tables: names.into_iter().zip(tables).collect(),
        metadata: rec.metadata().to_vec(),
        attachments: rec.attachments().to_vec(),
    }))
}

/// Reads the topics of a recording into columns (see `polypack.open`). Raises RecordingError
/// on the first damaged record.
#[pyfunction]
#[pyo3(signature = (path, topics=None, start=None, end=None))]
fn read<'py>(
    py: Python<'py>,
    path: PathBuf,
    topics: Option<Vec<String>>,
    start: Option<f64>,
    end: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let read = py
        .detach(|| read_recording(&path, topics, start, end))
        .map_err(|e| record_error(py, e))??;
    let out = PyDict::new(py);
    out.set_item("path", read.path)?;
    out.set_item("complete", read.complete)?;
    out.set_item("truncation", read.truncation)?;
    let topics = PyDict::new(py);
    for (name, table) in read.tables {
        topics.set_item(name, arrays::table(py, table)?)?;
    }
    out.set_item("topics", topics)?;
    let metadata = PyDict::new(py);
    for m in read.metadata {
        metadata.set_item(m.name, m.entries)?;
    }
    out.set_item("metadata", metadata)?;
    let attachments = PyList::empty(py);
    for a in read.attachments {
        let item = PyDict::new(py);
        item.set_item("name", a.name)?;
        item.set_item("media_type", a.media_type)?;
        item.set_item("log_time", a.log_time)?;
        item.set_item("data", PyBytes::new(py, &a.data))?;
        attachments.append(item)?;
    }
    out.set_item("attachments", attachments)?;
    Ok(out)
}

fn json<T: serde::Serialize>(value: &T) -> PyResult<String> {
    // The serializer and settings of `polypack analyze`'s analysis.json, so numbers match bit
    // for bit (NaN and infinities become null there too).
    serde_json::to_string_pretty(value).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// `polypack analyze`'s analysis.json of a recording, as text.
#[pyfunction]
fn analyze_json(py: Python<'_>, path: PathBuf) -> PyResult<String> {
    match py.detach(|| analyse(&path)) {
        Ok(a) => json(&a),
        Err(AnalysisError::Record(e)) => {
            let offset = e.offset();
            Err(recording_error(
                py,
                format!("cannot analyse {}: {e}", path.display()),
                offset,
            ))
        }
        Err(e) => Err(recording_error(
            py,
            format!("cannot analyse {}: {e}", path.display()),
            None,
        )),
    }
}

/// The recording's truncation warning without reading its messages (None when finished).
#[pyfunction]
fn truncation(py: Python<'_>, path: PathBuf) -> PyResult<Option<String>> {
    let rec = Recording::open(&path).map_err(|e| record_error(py, e))?;
    Ok(truncation_warning(&rec))
}

/// The contact-normal distribution N(φ), its fits (Eq. (14) and a + b cos 2(φ − φ0)) and the
/// fabric tensor of one /contacts row among `particles` particles, as JSON.
#[pyfunction]
#[pyo3(signature = (contacts, particles, bins=36))]
fn fabric_json(contacts: &Bound<'_, PyDict>, particles: usize, bins: usize) -> PyResult<String> {
    if bins == 0 {
        return Err(PyValueError::new_err("bins must be at least 1"));
    }
    let c: proto::Contacts = rows::message(contacts)?;
    json(&fabric::fabric(&c, particles, bins))
}

/// N0 of the tiling, from the /sample row.
#[pyfunction]
fn tiling_coordination(sample: &Bound<'_, PyDict>) -> PyResult<f64> {
    Ok(fabric::tiling_coordination(&rows::message(sample)?))
}

/// The damage parameter d = (N0 − N)/N0, Eq. (16).
#[pyfunction]
fn damage(n0: f64, n: f64) -> f64 {
    fabric::damage(n0, n)
}

/// The Love–Weber stress of one state (rows of /particles, /contacts, /membrane of the same
/// step), compression positive, over k_n; rows x, y.
#[pyfunction]
fn love_stress(
    particles: &Bound<'_, PyDict>,
    contacts: &Bound<'_, PyDict>,
    membrane: &Bound<'_, PyDict>,
) -> PyResult<[[f64; 2]; 2]> {
    let m: proto::Membrane = rows::message(membrane)?;
    if m.x.len() < 3 {
        return Err(PyValueError::new_err(
            "the membrane row has fewer than 3 vertices: no enclosed area",
        ));
    }
    let s = state::love_stress(&rows::message(particles)?, &rows::message(contacts)?, &m);
    Ok([[s[(0, 0)], s[(0, 1)]], [s[(1, 0)], s[(1, 1)]]])
}

/// The average displacement gradient between two /particles rows on the material points of a
/// /membrane row (extension positive); rows x, y.
#[pyfunction]
fn displacement_gradient(
    membrane: &Bound<'_, PyDict>,
    from_particles: &Bound<'_, PyDict>,
    to_particles: &Bound<'_, PyDict>,
) -> PyResult<[[f64; 2]; 2]> {
    let g = replay::displacement_gradient(
        &rows::message(membrane)?,
        &rows::message(from_particles)?,
        &rows::message(to_particles)?,
    );
    Ok([[g[(0, 0)], g[(0, 1)]], [g[(1, 0)], g[(1, 1)]]])
}

/// The strain increment (dε1, dε3) of Eq. (6) between two /particles rows, compression
/// positive, on the material points of the earlier state's /membrane row.
#[pyfunction]
fn strain_increment(
    membrane: &Bound<'_, PyDict>,
    from_particles: &Bound<'_, PyDict>,
    to_particles: &Bound<'_, PyDict>,
) -> PyResult<(f64, f64)> {
    Ok(replay::strain_increment(
        &rows::message(membrane)?,
        &rows::message(from_particles)?,
        &rows::message(to_particles)?,
    ))
}

/// The response-envelope analysis (E, ν, α, φ, ψ, h fits) of the /probe rows, as JSON.
#[pyfunction]
fn envelope_json(probe_rows: Vec<Bound<'_, PyDict>>) -> PyResult<String> {
    let states = probe_rows
        .iter()
        .map(rows::message::<proto::ProbeState>)
        .collect::<PyResult<Vec<_>>>()?;
    let (env, _): (envelope::Envelope, _) =
        probe::envelope(&states).map_err(|e| PyValueError::new_err(e.to_string()))?;
    json(&env.analyse())
}

/// The failure surface (critical points and the Eq. (13) fit) of the /failure rows, as JSON.
#[pyfunction]
fn failure_json(trial_rows: Vec<Bound<'_, PyDict>>, k_n_mpa: f64) -> PyResult<String> {
    let trials = trial_rows
        .iter()
        .map(rows::message::<proto::FailureTrial>)
        .collect::<PyResult<Vec<_>>>()?;
    json(&failure::surface(&trials, k_n_mpa))
}

/// Names of the enum values, per enum: {"EventKind": {1: "EVENT_KIND_RUN_START", ...}, ...}.
#[pyfunction]
fn enum_names(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let out = PyDict::new(py);
    macro_rules! names {
        ($($e:ident),*) => {$(
            let values = PyDict::new(py);
            for v in 0..64 {
                if let Ok(e) = proto::$e::try_from(v) {
                    values.set_item(v, e.as_str_name())?;
                }
            }
            out.set_item(stringify!($e), values)?;
        )*};
    }
    names!(EventKind, SegmentKind, Localization, ProbePhase);
    Ok(out)
}

/// The serialized FileDescriptorSet of polypack's schema (the one every recording embeds).
#[pyfunction]
fn file_descriptor_set(py: Python<'_>) -> Bound<'_, PyBytes> {
    PyBytes::new(py, record::file_descriptor_set())
}

#[pymodule]
fn _polypack(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("RecordingError", m.py().get_type::<RecordingError>())?;
    m.add("SCHEMA_VERSION", record::SCHEMA_VERSION)?;
    m.add("NORMAL_BINS", polypack::analysis::recording::NORMAL_BINS)?;
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(truncation, m)?)?;
    m.add_function(wrap_pyfunction!(analyze_json, m)?)?;
    m.add_function(wrap_pyfunction!(fabric_json, m)?)?;
    m.add_function(wrap_pyfunction!(tiling_coordination, m)?)?;
    m.add_function(wrap_pyfunction!(damage, m)?)?;
    m.add_function(wrap_pyfunction!(love_stress, m)?)?;
    m.add_function(wrap_pyfunction!(displacement_gradient, m)?)?;
    m.add_function(wrap_pyfunction!(strain_increment, m)?)?;
    m.add_function(wrap_pyfunction!(envelope_json, m)?)?;
    m.add_function(wrap_pyfunction!(failure_json, m)?)?;
    m.add_function(wrap_pyfunction!(enum_names, m)?)?;
    m.add_function(wrap_pyfunction!(file_descriptor_set, m)?)?;
    Ok(())
}
