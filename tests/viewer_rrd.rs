//! `polypack view --save` checked by the real viewer (docs/design.md §6): every golden recording, and a
//! truncated copy, converts to an .rrd that `rerun rrd verify` (PyPI `rerun-sdk==0.36.3`, the
//! crate's version) accepts, with the expected entities and one row per recorded message, read
//! back with `rerun rrd print`.
//!
//! The viewer is `$POLYPACK_RERUN` or `rerun` on PATH. Without it the tests say SKIPPED and
//! pass, unless `POLYPACK_REQUIRE_RERUN` is set (`.ci/run` sets it after installing
//! rerun-sdk into a venv); then they fail.
#![cfg(feature = "viewer")]

mod viewer_common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use polypack::record::{Recording, topic};

use viewer_common::{chunks, golden};

/// The viewer's CLI, if there is one.
fn rerun() -> Option<PathBuf> {
    let explicit = std::env::var_os("POLYPACK_RERUN").map(PathBuf::from);
    let candidate = explicit.clone().unwrap_or_else(|| PathBuf::from("rerun"));
    let version = Command::new(&candidate)
        .arg("--version")
        .env("CI", "1")
        .output();
    match version {
        Ok(out) if out.status.success() => {
            let text = String::from_utf8_lossy(&out.stdout);
            assert!(
                text.contains(" 0.36.3 "),
                "{} is not the viewer 0.36.3 the crate writes for (.rrd is not stable across \
                 versions): {text}",
                candidate.display()
            );
            Some(candidate)
        }
        other => {
            let why = match other {
                Ok(out) => String::from_utf8_lossy(&out.stderr).into_owned(),
                Err(e) => e.to_string(),
            };
            assert!(
                std::env::var_os("POLYPACK_REQUIRE_RERUN").is_none(),
                "POLYPACK_REQUIRE_RERUN is set but the viewer {} does not run ({why}): did \
                 `.ci/run` fail to `pip install rerun-sdk==0.36.3`?",
                candidate.display()
            );
            eprintln!(
                "SKIPPED: no Rerun viewer ({}: {why}); pip install rerun-sdk==0.36.3 and set \
                 POLYPACK_RERUN to its `rerun`, or POLYPACK_REQUIRE_RERUN=1 to make this fatal",
                candidate.display()
            );
            None
        }
    }
}

/// Runs the viewer's CLI; `CI` keeps its usage analytics off.
fn run_rerun(rerun: &Path, args: &[&str], rrd: &Path) -> Output {
    let out = Command::new(rerun)
        .args(args)
        .arg(rrd)
        .env("CI", "1")
        .output()
        .expect("the rerun CLI runs");
    assert!(
        out.status.success(),
        "rerun {args:?} {} failed:\n{}\n{}",
        rrd.display(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn view(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_polypack"))
        .arg("view")
        .args(args)
        .output()
        .expect("the polypack binary runs")
}

/// Converts `mcap` to `rrd` with the real binary; returns its stderr.
fn convert(mcap: &Path, rrd: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        mcap.to_str().expect("a UTF-8 path"),
        "--save",
        rrd.to_str().expect("a UTF-8 path"),
    ];
    args.extend_from_slice(extra);
    let out = view(&args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "polypack view failed: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

/// The main component of each kind of entity: a chunk holding it is data, not static styling.
const DATA_COLUMNS: [&str; 5] = [
    "LineStrips2D:strips",
    "Points2D:positions",
    "Arrows2D:vectors",
    "Scalars:scalars",
    "TextLog:text",
];

/// Rows per entity of the data store, summed over chunks, from `rerun rrd print`'s one line per
/// chunk: `Chunk(<id>) with <n> rows (<size>) - /<entity> - data columns: [<columns>]`.
fn rows_per_entity(rerun: &Path, rrd: &Path) -> BTreeMap<String, u64> {
    let out = run_rerun(rerun, &["rrd", "print"], rrd);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let mut rows = BTreeMap::new();
    for line in stdout.lines().filter(|l| l.starts_with("Chunk(")) {
        let parse = || -> Option<(u64, String, &str)> {
            let (_, rest) = line.split_once(") with ")?;
            let (n, rest) = rest.split_once(" rows")?;
            let (_, rest) = rest.split_once(" - ")?;
            let (entity, columns) = rest.split_once(" - data columns: ")?;
            Some((n.parse().ok()?, entity.to_owned(), columns))
        };
        let (n, entity, columns) =
            parse().unwrap_or_else(|| panic!("unexpected `rerun rrd print` line: {line}"));
        if DATA_COLUMNS.iter().any(|c| columns.contains(c)) {
            *rows.entry(entity).or_default() += n;
        }
    }
    rows
}

fn count(rec: &Recording, topic: &str) -> u64 {
    rec.frames(&[topic]).filter(|f| f.is_ok()).count() as u64
}

/// The entities and their rows that a recording should give.
fn expected_rows(rec: &Recording) -> BTreeMap<String, u64> {
    let particles = count(rec, topic::PARTICLES);
    let contacts = count(rec, topic::CONTACTS);
    let membrane = count(rec, topic::MEMBRANE);
    let states = count(rec, topic::STATE);
    let events = count(rec, topic::EVENTS);
    let mut want = BTreeMap::new();
    let mut put = |entities: &[&str], n: u64| {
        for e in entities {
            if n > 0 {
                want.insert(format!("/{e}"), n);
            }
        }
    };
    put(&["world/polygons"], particles);
    put(
        &[
            "world/force_chains",
            "world/contacts/points",
            "world/contacts/sliding",
        ],
        contacts,
    );
    put(
        &[
            "world/membrane/a",
            "world/membrane/b",
            "world/membrane/loads",
        ],
        membrane,
    );
    put(
        &[
            "plots/stress",
            "plots/strain",
            "plots/energy",
            "plots/coordination",
            "plots/damage",
        ],
        states,
    );
    put(&["events"], events);
    want
}

fn check_rows(got: &BTreeMap<String, u64>, want: &BTreeMap<String, u64>, what: &str) {
    for (entity, n) in want {
        assert_eq!(
            got.get(entity),
            Some(n),
            "{what}: rows of {entity} in {got:?}"
        );
    }
    for entity in got.keys() {
        assert!(
            want.contains_key(entity),
            "{what}: unexpected entity {entity}"
        );
    }
}

#[test]
#[ignore = "needs the Rerun viewer (rerun-sdk==0.36.3, POLYPACK_RERUN); .ci/run runs it"]
fn golden_recordings_convert_to_files_the_viewer_verifies() {
    let Some(rerun) = rerun() else { return };
    let dir = tempfile::tempdir().expect("temp dir");
    for mcap in golden() {
        let name = mcap.file_stem().expect("a file name").to_string_lossy();
        let rrd = dir.path().join(format!("{name}.rrd"));
        convert(&mcap, &rrd, &["--quiet"]);
        let verify = run_rerun(&rerun, &["rrd", "verify"], &rrd);
        let said = String::from_utf8_lossy(&verify.stderr).to_string()
            + &String::from_utf8_lossy(&verify.stdout);
        assert!(said.contains("verified without error"), "{said}");

        let rec = Recording::open(&mcap).expect("opens");
        let want = expected_rows(&rec);
        assert!(
            want["/world/polygons"] > 1 && want.contains_key("/world/force_chains"),
            "{name}: the golden recording should hold particles and contacts: {want:?}"
        );
        let got = rows_per_entity(&rerun, &rrd);
        check_rows(&got, &want, &name);
    }
}

#[test]
#[ignore = "needs the Rerun viewer (rerun-sdk==0.36.3, POLYPACK_RERUN); .ci/run runs it"]
fn the_timelines_are_step_and_sim_time() {
    let Some(rerun) = rerun() else { return };
    let dir = tempfile::tempdir().expect("temp dir");
    let mcap = &golden()[0];
    let rrd = dir.path().join("timelines.rrd");
    convert(mcap, &rrd, &["--quiet"]);
    let out = run_rerun(
        &rerun,
        &["rrd", "print", "-vv", "--entity", "/world/polygons"],
        &rrd,
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("index_name: step"), "{stdout}");
    assert!(stdout.contains("index_name: sim_time"), "{stdout}");
    assert!(!stdout.contains("index_name: log_time"), "{stdout}");
}

#[test]
#[ignore = "needs the Rerun viewer (rerun-sdk==0.36.3, POLYPACK_RERUN); .ci/run runs it"]
fn a_truncated_recording_converts_up_to_its_last_complete_chunk_with_a_warning() {
    let Some(rerun) = rerun() else { return };
    let dir = tempfile::tempdir().expect("temp dir");
    let mcap = &golden()[0];
    let bytes = std::fs::read(mcap).expect("reads");
    let full = Recording::open(mcap).expect("opens");
    let all = count(&full, topic::PARTICLES);

    // Cut in the middle of the largest chunk after the first: it holds particle frames.
    let middle = chunks(&bytes)
        .into_iter()
        .skip(1)
        .max_by_key(|c| c.len())
        .map(|c| (c.start + c.end) / 2)
        .expect("the golden recording has several chunks");
    let cut_path = dir.path().join("cut.mcap");
    std::fs::write(&cut_path, &bytes[..middle]).expect("writes");
    let cut = Recording::open(&cut_path).expect("a cut file opens");
    assert!(cut.truncation().is_some());
    let readable = count(&cut, topic::PARTICLES);
    assert!(
        readable > 0 && readable < all,
        "the cut should keep some but not all of the {all} particle frames, kept {readable}"
    );

    let rrd = dir.path().join("cut.rrd");
    let stderr = convert(&cut_path, &rrd, &[]);
    assert!(stderr.contains("warning:"), "{stderr}");
    assert!(stderr.contains("truncated"), "{stderr}");
    assert!(stderr.contains("last complete chunk"), "{stderr}");
    run_rerun(&rerun, &["rrd", "verify"], &rrd);
    check_rows(
        &rows_per_entity(&rerun, &rrd),
        &expected_rows(&cut),
        "truncated",
    );
}

#[test]
#[ignore = "needs the Rerun viewer (rerun-sdk==0.36.3, POLYPACK_RERUN); .ci/run runs it"]
fn decimation_and_time_range_thin_the_file() {
    let Some(rerun) = rerun() else { return };
    let dir = tempfile::tempdir().expect("temp dir");
    let mcap = &golden()[0];
    let rec = Recording::open(mcap).expect("opens");
    let particles = count(&rec, topic::PARTICLES);
    let states = count(&rec, topic::STATE);

    let rrd = dir.path().join("every.rrd");
    convert(
        mcap,
        &rrd,
        &["--quiet", "--every", "5", "--color", "pressure"],
    );
    run_rerun(&rerun, &["rrd", "verify"], &rrd);
    let got = rows_per_entity(&rerun, &rrd);
    assert_eq!(got["/world/polygons"], particles.div_ceil(5));
    assert_eq!(got["/plots/stress"], states);

    let rrd = dir.path().join("range.rrd");
    convert(
        mcap,
        &rrd,
        &[
            "--quiet", "--from", "0.1", "--to", "0.2", "--color", "speed",
        ],
    );
    run_rerun(&rerun, &["rrd", "verify"], &rrd);
    let got = rows_per_entity(&rerun, &rrd);
    let in_range = rec
        .frames(&[topic::PARTICLES])
        .map(|f| f.expect("decodes").log_time)
        .filter(|t| (100_000_000..=200_000_000).contains(t))
        .count() as u64;
    assert!(in_range > 0 && in_range < particles);
    assert_eq!(got["/world/polygons"], in_range);
}

#[test]
fn without_save_and_without_a_viewer_on_path_the_error_says_what_to_do() {
    let empty = tempfile::tempdir().expect("temp dir");
    let golden = &golden()[0];
    let out = Command::new(env!("CARGO_BIN_EXE_polypack"))
        .arg("view")
        .arg(golden)
        .env("PATH", empty.path())
        .output()
        .expect("the polypack binary runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("no `rerun` viewer on PATH"), "{stderr}");
    assert!(stderr.contains("--save OUT.rrd"), "{stderr}");
    assert!(stderr.contains("pip install rerun-sdk==0.36.3"), "{stderr}");
}

#[test]
fn bad_arguments_are_refused_with_their_reason() {
    let golden = &golden()[0];
    let dir = tempfile::tempdir().expect("temp dir");
    let rrd = dir.path().join("x.rrd");
    let (g, r) = (golden.to_str().unwrap(), rrd.to_str().unwrap());
    for (args, says) in [
        (vec![g, "--save", r, "--every", "0"], "--every"),
        (vec![g, "--save", r, "--color", "velocity"], "--color"),
        (
            vec![g, "--save", r, "--from", "0.2", "--to", "0.1"],
            "empty",
        ),
        (
            vec!["/nonexistent/run.mcap", "--save", r],
            "/nonexistent/run.mcap",
        ),
    ] {
        let out = view(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

/// A process in a group of its own, stopped on drop: SIGTERM to the whole group (PyPI's `rerun`
/// is a Python wrapper around the real binary), so that a saving viewer closes its file.
struct Server(std::process::Child);

impl Drop for Server {
    fn drop(&mut self) {
        let group = format!("-{}", self.0.id());
        let _ = Command::new("kill").args(["-TERM", "--", &group]).status();
        for _ in 0..100 {
            if matches!(self.0.try_wait(), Ok(Some(_))) {
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
        let _ = Command::new("kill").args(["-KILL", "--", &group]).status();
        let _ = self.0.wait();
    }
}

#[test]
#[ignore = "needs the Rerun viewer (rerun-sdk==0.36.3, POLYPACK_RERUN); .ci/run runs it"]
fn without_save_the_recording_streams_to_the_viewer() {
    use std::net::TcpStream;
    use std::time::{Duration, Instant};

    let Some(rerun) = rerun() else { return };
    // The SDK's spawn finds a viewer already listening on its default port and streams to it:
    // here a headless one that saves what it receives.
    const PORT: u16 = 9876;
    if TcpStream::connect(("127.0.0.1", PORT)).is_ok() {
        eprintln!("SKIPPED: port {PORT} is taken (a Rerun viewer is running?)");
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let captured = dir.path().join("captured.rrd");
    use std::os::unix::process::CommandExt;
    let server = Server(
        Command::new(&rerun)
            .process_group(0)
            .arg("--port")
            .arg(PORT.to_string())
            .arg("--save")
            .arg(&captured)
            .env("CI", "1")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("the rerun CLI starts"),
    );
    let start = Instant::now();
    while TcpStream::connect(("127.0.0.1", PORT)).is_err() {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the saving viewer never listened on {PORT}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }

    // The viewer's directory first on PATH: `polypack view` looks for `rerun` there.
    let mut path = std::ffi::OsString::new();
    if let Some(dir) = rerun.parent().filter(|d| !d.as_os_str().is_empty()) {
        path.push(dir);
        path.push(":");
    }
    path.push(std::env::var_os("PATH").unwrap_or_default());
    let mcap = &golden()[0];
    let out = Command::new(env!("CARGO_BIN_EXE_polypack"))
        .arg("view")
        .arg(mcap)
        .env("PATH", &path)
        .env("CI", "1")
        .output()
        .expect("the polypack binary runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "polypack view failed: {stderr}");
    assert!(stderr.contains("sent to the viewer"), "{stderr}");
    // Let the server write what it received (until the file stops growing), then stop it
    // (SIGTERM: it closes the file).
    let size = || std::fs::metadata(&captured).map_or(0, |m| m.len());
    let mut last = u64::MAX;
    let start = Instant::now();
    while size() != last || last == 0 {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the saving viewer wrote nothing"
        );
        last = size();
        std::thread::sleep(Duration::from_millis(500));
    }
    drop(server);

    let rec = Recording::open(mcap).expect("opens");
    // A stream saved by a stopped server has no footer.
    run_rerun(
        &rerun,
        &["rrd", "verify", "--check-footers=false"],
        &captured,
    );
    let got = rows_per_entity(&rerun, &captured);
    check_rows(&got, &expected_rows(&rec), "streamed");
}
