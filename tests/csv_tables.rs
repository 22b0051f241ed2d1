//! The CSV tables are RFC 4180 (quoted only where a field needs it, a quote inside doubled) with
//! a header that is the row struct's field list:
//!
//! - a stage name holding a comma and double quotes goes through `polypack run` and `polypack
//!   analyze` and reads back exactly, in every table that carries it, with every row as wide as
//!   its header;
//! - every CSV table the program writes (run, analyze, study, stability, tradeoff) parses with
//!   Python's standard `csv` module to the rows the program meant to write: its row structs,
//!   rendered here through serde_json (not through the csv crate) and compared in Python.
//!
//! The second needs a Python interpreter: `$POLYPACK_PYTHON` or `python3`. Without one it says
//! so and passes, unless `POLYPACK_REQUIRE_PYTHON_MCAP` is set (CI sets it once its Python is
//! installed), then it fails.

mod common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde::Serialize;

use common::{ok, polypack};
use polypack::analysis::recording::analyse;
use polypack::analysis::tables;
use polypack::protocol::execute::{Options, execute};
use polypack::scene::Scene;

/// Three stages of a 3 × 3 sample whose names hold commas and double quotes; the last fails
/// (the strain cap is low), so the recording has a stage diagnosis too.
const QUOTED: &str = r#"
sample = { nx = 3, ny = 3, seed = 3 }
numerics.relaxation = { strain_cap = 0.003 }
recording = { particles = "relaxed", membrane = "relaxed", state = "relaxed" }
stages = [
    { kind = "isotropic", name = 'squeeze, "hard"', pressure = 0.5, ramp_time = 0.25 },
    { kind = "axial", name = 'shear "soft", then hold', sigma1 = 0.6, ramp_time = 0.25 },
    { kind = "axial", name = 'fail, "here"', sigma1 = 1.5, ramp_time = 0.25 },
]
"#;

const NAMES: [&str; 3] = [
    "squeeze, \"hard\"",
    "shear \"soft\", then hold",
    "fail, \"here\"",
];

/// The columns of `file` named `columns`, every row checked to be as wide as the header.
fn columns(file: &Path, names: &[&str]) -> Vec<Vec<String>> {
    let mut reader = csv::Reader::from_path(file).expect("a CSV file");
    let header = reader.headers().expect("a header").clone();
    let at: Vec<usize> = names
        .iter()
        .map(|n| {
            header
                .iter()
                .position(|h| h == *n)
                .unwrap_or_else(|| panic!("{}: no column {n}", file.display()))
        })
        .collect();
    reader
        .records()
        .map(|r| {
            let r = r.expect("a well-formed record");
            assert_eq!(r.len(), header.len(), "{}: {r:?}", file.display());
            at.iter().map(|&k| r[k].to_string()).collect()
        })
        .collect()
}

#[test]
fn a_stage_name_with_a_comma_and_quotes_reads_back_exactly() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path();
    std::fs::write(dir.join("quoted.toml"), QUOTED).unwrap();
    ok(&polypack(
        &["--quiet", "run", "quoted.toml", "--out", "r"],
        dir,
    ));
    ok(&polypack(
        &[
            "--quiet",
            "analyze",
            "r/run.mcap",
            "--out",
            "a",
            "--no-figures",
        ],
        dir,
    ));

    let stages = columns(&dir.join("r/stages.csv"), &["name", "outcome"]);
    let outcomes: Vec<[&str; 2]> = stages.iter().map(|r| [&*r[0], &*r[1]]).collect();
    assert_eq!(
        outcomes,
        [
            [NAMES[0], "relaxed"],
            [NAMES[1], "relaxed"],
            [NAMES[2], "failed"]
        ]
    );
    // RFC 4180: the field is quoted and its quotes doubled.
    let text = std::fs::read_to_string(dir.join("r/stages.csv")).unwrap();
    assert!(text.contains(r#"0,"squeeze, ""hard""",relaxed,"#), "{text}");

    let names = |file: &str, column: &str| -> Vec<String> {
        columns(&dir.join("a").join(file), &[column])
            .into_iter()
            .map(|mut r| r.remove(0))
            .collect()
    };
    assert_eq!(names("states.csv", "stage_name"), NAMES);
    assert_eq!(names("friction.csv", "stage_or_direction"), NAMES);
    assert_eq!(
        columns(&dir.join("a/increments.csv"), &["from_stage", "to_stage"]),
        [[NAMES[0], NAMES[1]]]
    );
    assert_eq!(names("stage_diagnoses.csv", "stage_name"), [NAMES[2]]);
}

/// A 1-seed study on 4 × 4 samples with λ = 0.01 (few steps per t0): one probe and three
/// failure searches, enough for the Eq. (13) fit.
const STUDY: &str = r#"
sample = { nx = 4, ny = 4 }
material = { lambda = 0.01 }
numerics.relaxation = { max_time = 3.0 }
probe = { directions = 2 }
recording = { particles = "relaxed", membrane = "relaxed", state = "relaxed" }
study = { seeds = [1], pressures = [0.5], q_over_p = [0.0], failure_pressures = [0.25, 0.5, 0.75], failure_tolerance = 0.25 }
"#;

/// A stress path and a 2-direction probe at λ = 0.01, whose tradeoff reference run is cheap.
const TRADEOFF: &str = r#"
sample = { nx = 4, ny = 4, seed = 3 }
material = { lambda = 0.01 }
stages = [{ kind = "isotropic", pressure = 0.5, ramp_time = 0.25 }]
probe = { directions = 2, ramp_time = 0.1, hold_time = 0.25 }
recording = { particles = "relaxed", membrane = "relaxed", state = "relaxed", contacts = "off" }
"#;

/// Reads a CSV file with Python's `csv` (strict) and compares it with the rows and header of
/// a JSON file: `{"header": the row struct's default, "rows": [...]}`, each row a struct (an
/// object, in field order) or a tuple of structs (an array of objects) whose fields are
/// strings (the number wrappers' text), integers, bools or null (an empty field). A float is
/// refused: the csv crate would have written it with ryu, not as the tables print numbers.
const COMPARE: &str = r#"
import csv, json, sys
path, expected, mask = sys.argv[1], sys.argv[2], set(filter(None, sys.argv[3].split(",")))
def fields(v):
    if isinstance(v, list):
        return [f for x in v for f in fields(x)]
    return list(v.items())
def text(name, v):
    if v is None: return ""
    if isinstance(v, bool): return "true" if v else "false"
    if isinstance(v, int): return str(v)
    if isinstance(v, str): return v
    sys.exit(f"{path}: column {name} holds {v!r}, not a csv_table number wrapper")
e = json.load(open(expected, encoding="utf-8"))
header = [k for k, _ in fields(e["header"])]
want = [[text(k, v) for k, v in fields(r)] for r in e["rows"]]
with open(path, newline="", encoding="utf-8") as f:
    got = list(csv.reader(f, strict=True))
problems = []
if not got or got[0] != header:
    problems.append(f"header {got[:1]} != the row struct's fields {header}")
elif len(got) - 1 != len(want):
    problems.append(f"{len(got) - 1} rows != {len(want)} rows meant")
else:
    keep = [k for k, h in enumerate(header) if h not in mask]
    for n, (g, w) in enumerate(zip(got[1:], want), 1):
        if len(g) != len(header):
            problems.append(f"row {n}: {len(g)} fields for {len(header)} columns: {g}")
        elif [g[k] for k in keep] != [w[k] for k in keep]:
            diff = [(header[k], g[k], w[k]) for k in keep if g[k] != w[k]]
            problems.append(f"row {n}: (column, read, meant) {diff}")
if problems:
    sys.exit(f"{path}:\n  " + "\n  ".join(problems))
print(len(want))
"#;

fn python() -> Option<String> {
    let python = std::env::var("POLYPACK_PYTHON").unwrap_or_else(|_| "python3".to_owned());
    let runs = Command::new(&python)
        .args(["-c", "import csv, json"])
        .status();
    match runs {
        Ok(status) if status.success() => Some(python),
        _ if std::env::var_os("POLYPACK_REQUIRE_PYTHON_MCAP").is_some() => {
            panic!("{python} does not run, and POLYPACK_REQUIRE_PYTHON_MCAP is set")
        }
        _ => {
            eprintln!(
                "SKIPPED: no Python ({python}; set POLYPACK_PYTHON, or \
                 POLYPACK_REQUIRE_PYTHON_MCAP=1 to make this fatal)"
            );
            None
        }
    }
}

/// The rows a table was written from, as the Python script reads them.
#[derive(Serialize)]
struct Meant<'r, R> {
    header: R,
    rows: &'r [R],
}

/// Every table checked, and what went wrong.
struct Checks {
    python: String,
    checked: BTreeSet<String>,
    with_rows: BTreeSet<String>,
    problems: Vec<String>,
}

impl Checks {
    /// Checks `file` against `rows`, ignoring the values (not the presence) of the `masked`
    /// columns: wall times, and what depends on them.
    fn table<R: Serialize + Default>(&mut self, file: &Path, rows: &[R], masked: &[&str]) {
        let meant = Meant {
            header: R::default(),
            rows,
        };
        let json = file.with_extension("meant.json");
        std::fs::write(&json, serde_json::to_string(&meant).expect("json")).unwrap();
        let out = Command::new(&self.python)
            .args(["-c", COMPARE])
            .arg(file)
            .arg(&json)
            .arg(masked.join(","))
            .output()
            .expect("python runs");
        let name = file.file_name().unwrap().to_string_lossy().into_owned();
        if out.status.success() {
            if String::from_utf8_lossy(&out.stdout).trim() != "0" {
                self.with_rows.insert(name.clone());
            }
        } else {
            self.problems
                .push(String::from_utf8_lossy(&out.stderr).into_owned());
        }
        self.checked.insert(file.display().to_string());
    }
}

/// Every `*.csv` under `dir`.
fn csv_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).expect("a directory") {
        let path = entry.expect("an entry").path();
        if path.is_dir() {
            out.extend(csv_files(&path));
        } else if path.extension().is_some_and(|e| e == "csv") {
            out.push(path);
        }
    }
    out
}

/// The analysis tables of one recording, as `polypack analyze` wrote them into `dir`.
fn analysis_tables(c: &mut Checks, recording: &Path, dir: &Path) {
    let a = analyse(recording).expect("the recording analyses");
    c.table(&dir.join("states.csv"), &tables::states_rows(&a), &[]);
    c.table(
        &dir.join("increments.csv"),
        &tables::increments_rows(&a),
        &[],
    );
    if let Some(rows) = tables::envelope_rows(&a) {
        c.table(&dir.join("envelope.csv"), &rows, &[]);
    }
    if let Some(rows) = tables::failure_rows(&a) {
        c.table(&dir.join("failure.csv"), &rows, &[]);
    }
    // These are written only when they have rows.
    let rows = tables::friction_rows(&a);
    if !rows.is_empty() {
        c.table(&dir.join("friction.csv"), &rows, &[]);
    }
    let rows = tables::failure_trials_rows(&a);
    if !rows.is_empty() {
        c.table(&dir.join("failure_trials.csv"), &rows, &[]);
    }
    let rows = tables::stage_diagnoses_rows(&a);
    if !rows.is_empty() {
        c.table(&dir.join("stage_diagnoses.csv"), &rows, &[]);
    }
}

#[test]
#[ignore = "needs python3 (its standard csv module); .ci/run runs it"]
fn every_table_parses_with_pythons_csv_to_the_rows_written() {
    let Some(python) = python() else {
        return;
    };
    let mut c = Checks {
        python,
        checked: BTreeSet::new(),
        with_rows: BTreeSet::new(),
        problems: Vec::new(),
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path();
    for (file, text) in [
        ("quoted.toml", QUOTED),
        ("study.toml", STUDY),
        ("tradeoff.toml", TRADEOFF),
    ] {
        std::fs::write(dir.join(file), text).unwrap();
    }
    let analyze = |recording: &str, out: &str| {
        ok(&polypack(
            &[
                "--quiet",
                "analyze",
                recording,
                "--out",
                out,
                "--no-figures",
            ],
            dir,
        ));
    };

    // `polypack run` and `analyze`: stages, states, increments, friction, stage_diagnoses.
    // The stage table's rows come from the same scene run here (its wall times differ).
    ok(&polypack(
        &["--quiet", "run", "quoted.toml", "--out", "r"],
        dir,
    ));
    analyze("r/run.mcap", "a");
    let scene = Scene::from_toml_str(QUOTED, "quoted.toml").expect("a valid scene");
    let run = execute(&scene, Options::default()).expect("the scene runs");
    let summary = run.summary.expect("a run of stages");
    let rows = polypack::protocol::report::stages_rows(&scene, &summary);
    c.table(&dir.join("r/stages.csv"), &rows, &["wall_s"]);
    analysis_tables(&mut c, &dir.join("r/run.mcap"), &dir.join("a"));

    // `polypack study`: probes, failures, fits, rebuilt from the task recordings by the same
    // merge, which writes the same bytes again; a probe task's and a failure task's analysis:
    // envelope, friction, failure, failure_trials.
    ok(&polypack(
        &["--quiet", "study", "run", "study.toml", "--out", "s"],
        dir,
    ));
    let report = dir.join("s/report");
    let before: Vec<String> = ["probes.csv", "failures.csv", "fits.csv"]
        .iter()
        .map(|f| std::fs::read_to_string(report.join(f)).expect("a study table"))
        .collect();
    let plan = polypack::study::Plan::read(&dir.join("s")).expect("the study's plan");
    let merged = polypack::study::report::merge(&dir.join("s"), &plan).expect("a merge");
    let after: Vec<String> = ["probes.csv", "failures.csv", "fits.csv"]
        .iter()
        .map(|f| std::fs::read_to_string(report.join(f)).expect("a study table"))
        .collect();
    assert_eq!(
        before, after,
        "the merge rewrote the study's tables differently"
    );
    use polypack::study::report::{failures_rows, fits_rows, probes_rows};
    c.table(&report.join("probes.csv"), &probes_rows(&merged), &[]);
    c.table(&report.join("failures.csv"), &failures_rows(&merged), &[]);
    c.table(&report.join("fits.csv"), &fits_rows(&merged), &[]);
    for task in &plan.tasks {
        let recording = polypack::study::task_recording(&dir.join("s"), task);
        let out = dir.join("an").join(&task.name);
        analyze(recording.to_str().unwrap(), out.to_str().unwrap());
        analysis_tables(&mut c, &recording, &out);
    }

    // `polypack stability --quick --only lambda`: the same cases run here.
    ok(&polypack(
        &[
            "--quiet",
            "stability",
            "--quick",
            "--only",
            "lambda",
            "--out",
            "st",
        ],
        dir,
    ));
    let recordings = dir.join("st-here");
    std::fs::create_dir_all(&recordings).unwrap();
    let results: Vec<_> = polypack::stability::parameter_cases()
        .into_iter()
        .filter(|case| case.ci && case.name.contains("lambda"))
        .map(|case| {
            let r = polypack::stability::run_case(&case, &recordings);
            (case, r)
        })
        .collect();
    let rows = polypack::stability::report::rows(&results);
    c.table(&dir.join("st/stability.csv"), &rows, &["wall_s"]);

    // `polypack tradeoff --knobs lambda`: the same trials run here.
    ok(&polypack(
        &[
            "--quiet",
            "tradeoff",
            "tradeoff.toml",
            "--knobs",
            "lambda",
            "--out",
            "t",
        ],
        dir,
    ));
    let scene = Scene::from_toml_str(TRADEOFF, "tradeoff.toml").expect("a valid scene");
    let t = polypack::tradeoff::run(&scene, &[polypack::tradeoff::Knob::Lambda], &mut ())
        .expect("a tradeoff");
    let rows = polypack::tradeoff::report::rows(&t, scene.material.k_n_mpa);
    c.table(
        &dir.join("t/tradeoff.csv"),
        &rows,
        &["wall_s", "pareto", "pareto_steps"],
    );

    assert!(c.problems.is_empty(), "{}", c.problems.join("\n"));
    // Every table the commands wrote was checked, and each kind with rows.
    let written: BTreeSet<String> = csv_files(dir)
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    let unchecked: Vec<_> = written.difference(&c.checked).collect();
    assert!(unchecked.is_empty(), "tables not checked: {unchecked:?}");
    let kinds = [
        "stages.csv",
        "states.csv",
        "increments.csv",
        "envelope.csv",
        "friction.csv",
        "failure.csv",
        "failure_trials.csv",
        "stage_diagnoses.csv",
        "probes.csv",
        "failures.csv",
        "fits.csv",
        "stability.csv",
        "tradeoff.csv",
    ];
    let missing: Vec<_> = kinds
        .iter()
        .filter(|k| !c.with_rows.contains(**k))
        .collect();
    assert!(missing.is_empty(), "no table with rows of {missing:?}");
}
