//! A third-party client opens what polypack writes (docs/design.md §4, §6): Python `mcap` +
//! `mcap-protobuf-support` decode every topic of a recording from its embedded schema alone,
//! with every chunk compression a scene can choose, and recover the complete chunks of a
//! truncated one and of a run killed while it recorded.
//!
//! The interpreter is `$POLYPACK_PYTHON` or `python3`. Without those packages the test says so
//! and passes, unless `POLYPACK_REQUIRE_PYTHON_MCAP` is set (CI sets it after
//! `pip install mcap==1.6.0 mcap-protobuf-support==0.6.0`), then it fails.

use std::collections::BTreeMap;
use std::process::Command;

use polypack::record::synthetic::{Synthetic, write_run};
use polypack::record::{Compression, Frame, Recorder, Recording, RecordingInfo, WriterOptions};

const SCRIPT: &str = r#"
import sys
from mcap.reader import make_reader, NonSeekingReader
from mcap_protobuf.decoder import DecoderFactory

path, mode = sys.argv[1], sys.argv[2]
f = open(path, "rb")
if mode == "full":
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    items = reader.iter_decoded_messages()
else:
    # An unfinished file has no summary: stream it, in file order, up to the cut.
    reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
    items = reader.iter_decoded_messages(log_time_order=False)
counts = {}
x_sum = 0.0
try:
    for schema, channel, message, decoded in items:
        key = (channel.topic, schema.name, type(decoded).__name__)
        counts[key] = counts.get(key, 0) + 1
        if channel.topic == "/particles":
            x_sum += sum(decoded.x)
except Exception as e:
    if mode == "full":
        raise
    print("stopped:", type(e).__name__)
for (topic, schema, name), n in sorted(counts.items()):
    print(f"{topic} {schema} {name} {n}")
print(f"x_sum {x_sum!r}")
if mode == "full":
    for m in reader.iter_metadata():
        print("metadata", m.name, m.metadata["seed"], m.metadata["schema_version"])
    for a in reader.iter_attachments():
        print("attachment", a.name, a.data.decode())
"#;

fn python() -> Option<String> {
    let python = std::env::var("POLYPACK_PYTHON").unwrap_or_else(|_| "python3".to_owned());
    let ok = Command::new(&python)
        .args(["-c", "import mcap, mcap_protobuf"])
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        return Some(python);
    }
    assert!(
        std::env::var_os("POLYPACK_REQUIRE_PYTHON_MCAP").is_none(),
        "{python} lacks the mcap and mcap-protobuf-support packages"
    );
    eprintln!(
        "SKIPPED: {python} lacks mcap + mcap-protobuf-support (pip install mcap==1.6.0 \
         mcap-protobuf-support==0.6.0; set POLYPACK_REQUIRE_PYTHON_MCAP=1 to make this fatal)"
    );
    None
}

fn run(python: &str, path: &std::path::Path, mode: &str) -> String {
    let out = Command::new(python)
        .args(["-c", SCRIPT])
        .arg(path)
        .arg(mode)
        .output()
        .expect("python runs");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "python failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// A synthetic recording written with `compression`, and what was logged.
fn synthetic(
    dir: &std::path::Path,
    compression: Compression,
) -> (std::path::PathBuf, polypack::record::synthetic::Logged) {
    let path = dir.join(format!("{}.mcap", compression.spelling().replace(' ', "")));
    let info = RecordingInfo {
        scene_name: "py.toml".to_owned(),
        scene_toml: "[sample]\nnx = 3\n".to_owned(),
        resolved_config: "nx = 3".to_owned(),
        seed: 5,
        extra: BTreeMap::new(),
    };
    let options = WriterOptions {
        compression,
        ..WriterOptions::default()
    };
    let mut recorder = Recorder::create(&path, &info, options).expect("create");
    let logged = write_run(&mut recorder, &mut Synthetic::new(3, 4, 2), 8, 2).expect("log");
    recorder.finish().expect("finish");
    (path, logged)
}

#[test]
#[ignore = "needs Python with mcap==1.6.0 and mcap-protobuf-support==0.6.0; .ci/run runs it"]
fn python_mcap_decodes_every_topic() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().expect("temp dir");
    let (path, logged) = synthetic(dir.path(), Compression::DEFAULT);
    check_full(&python, &path, &logged);

    // Cut in the middle: the stream reader recovers a prefix and stops at the cut.
    let bytes = std::fs::read(&path).expect("read");
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    let stdout = run(&python, &cut, "cut");
    assert!(stdout.contains("stopped:"), "{stdout}");
    assert!(
        stdout.contains("/particles polypack.v1.Particles"),
        "{stdout}"
    );
}

#[test]
#[ignore = "needs Python with mcap==1.6.0 and mcap-protobuf-support==0.6.0; .ci/run runs it"]
fn every_compression_setting_decodes_in_python() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().expect("temp dir");
    for text in [
        "zstd -7", "zstd -3", "zstd 1", "zstd 3", "zstd 19", "lz4", "none",
    ] {
        let compression = Compression::parse(text).expect("a scene spelling");
        let (path, logged) = synthetic(dir.path(), compression);
        let scan = Recording::open(&path).expect("open").scan().expect("scan");
        assert_eq!(scan.compression, [compression.mcap_name()], "{text}");
        check_full(&python, &path, &logged);
    }
}

/// Python's indexed reader decodes every topic, the metadata and the attachment.
fn check_full(python: &str, path: &std::path::Path, logged: &polypack::record::synthetic::Logged) {
    let stdout = run(python, path, "full");
    let mut want: BTreeMap<&str, usize> = BTreeMap::new();
    let mut x_sum = 0.0;
    for (topic, _, frame) in logged {
        *want.entry(topic).or_default() += 1;
        if let Frame::Particles(p) = frame {
            x_sum += p.x.iter().sum::<f64>();
        }
    }
    for (topic, kind) in polypack::record::topic::ALL {
        let schema = kind.schema_name();
        let name = schema.rsplit('.').next().expect("a dotted name");
        let line = format!("{topic} {schema} {name} {}", want[topic]);
        assert!(stdout.contains(&line), "missing {line:?} in:\n{stdout}");
    }
    let py_sum: f64 = stdout
        .lines()
        .find_map(|l| l.strip_prefix("x_sum "))
        .expect("x_sum")
        .parse()
        .expect("a float");
    assert!(
        (py_sum - x_sum).abs() <= 1e-9 * x_sum.abs(),
        "{py_sum} vs {x_sum}"
    );
    assert!(
        stdout.contains("metadata polypack 5 polypack.v1"),
        "{stdout}"
    );
    assert!(stdout.contains("attachment py.toml [sample]"), "{stdout}");
}

/// Every topic every step on the bundled 10 × 10 scene, in small chunks.
const KILLED_SCENE: &str = r#"
[sample]
nx = 10
ny = 10
seed = 3

[[stages]]
kind = "isotropic"
pressure = 0.5

[[stages]]
kind = "axial"
sigma1 = 1.5

[recording]
particles = "every step"
contacts = "every step"
membrane = "every step"
state = "every step"
chunk_kib = 256
"#;

/// Counts per topic, from the lines `topic schema name count` of the script.
fn python_counts(stdout: &str) -> BTreeMap<String, u64> {
    stdout
        .lines()
        .filter(|l| l.starts_with('/'))
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            (f[0].to_owned(), f[3].parse().expect("a count"))
        })
        .collect()
}

#[test]
#[ignore = "needs Python with mcap==1.6.0 and mcap-protobuf-support==0.6.0; .ci/run runs it"]
fn a_run_killed_mid_chunk_reads_back_in_python_and_info() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = dir.path().join("killed.toml");
    std::fs::write(&scene, KILLED_SCENE).expect("write the scene");
    let out = dir.path().join("out");
    let path = out.join("run.mcap");
    let mut child = Command::new(env!("CARGO_BIN_EXE_polypack"))
        .args(["--quiet", "run"])
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("polypack starts");
    // Kill it (SIGKILL) once several chunks are on disk, in the middle of the first stage.
    let started = std::time::Instant::now();
    loop {
        std::thread::sleep(std::time::Duration::from_millis(20));
        if std::fs::metadata(&path).is_ok_and(|m| m.len() > 3 << 20) {
            break;
        }
        assert!(
            child.try_wait().expect("wait").is_none(),
            "the run ended before it was killed"
        );
        assert!(
            started.elapsed().as_secs() < 120,
            "no recording after 2 minutes"
        );
    }
    child.kill().expect("kill");
    child.wait().expect("reap");
    let bytes = std::fs::read(&path).expect("the recording");

    // The mcap crate's stream reader, independently of polypack's: everything up to the first
    // incomplete record.
    let mut want: BTreeMap<String, u64> = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let Ok(message) = message else { break };
        *want.entry(message.channel.topic.clone()).or_default() += 1;
    }

    let rec = Recording::open(&path).expect("open");
    assert!(!rec.is_complete(), "a killed run has no footer");
    assert!(rec.truncation().is_some());
    let scan = rec.scan().expect("scan");
    assert!(scan.damage.is_empty(), "{:?}", scan.damage);
    assert!(
        scan.statistics.chunks >= 3,
        "{} chunks",
        scan.statistics.chunks
    );
    let got: BTreeMap<String, u64> = scan
        .topics
        .iter()
        .filter(|t| t.messages > 0)
        .map(|t| (t.topic.clone(), t.messages))
        .collect();
    assert_eq!(got, want, "polypack's reader against mcap's");
    assert!(want[polypack::record::topic::CONTACTS] > 10);
    let topics: Vec<&str> = want.keys().map(String::as_str).collect();
    let frames = rec
        .frames(&topics)
        .collect::<Result<Vec<_>, _>>()
        .expect("every message of a finished chunk decodes");
    assert_eq!(frames.len() as u64, want.values().sum::<u64>());

    // `polypack info` describes it, warns, and succeeds.
    let info = Command::new(env!("CARGO_BIN_EXE_polypack"))
        .arg("info")
        .arg(&path)
        .output()
        .expect("polypack info runs");
    let stdout = String::from_utf8_lossy(&info.stdout);
    let stderr = String::from_utf8_lossy(&info.stderr);
    assert!(info.status.success(), "{stderr}");
    assert!(stderr.contains("warning:"), "{stderr}");
    assert!(stdout.contains("NOT finished"), "{stdout}");
    for (topic, n) in &want {
        let row = stdout
            .lines()
            .find(|l| l.starts_with(topic.as_str()))
            .unwrap_or_else(|| panic!("no {topic} row in:\n{stdout}"));
        assert!(
            row.split_whitespace().nth(2) == Some(n.to_string().as_str()),
            "{row}: {n} messages expected"
        );
    }

    // Python's stream reader gets the same messages.
    let Some(python) = python() else { return };
    let stdout = run(&python, &path, "cut");
    assert_eq!(python_counts(&stdout), want, "{stdout}");
}
