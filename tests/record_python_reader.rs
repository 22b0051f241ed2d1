//! A third-party client opens what polypack writes (DESIGN §4, §6): Python `mcap` +
//! `mcap-protobuf-support` decode every topic of a recording from its embedded schema alone,
//! and recover the complete chunks of a truncated one.
//!
//! The interpreter is `$POLYPACK_PYTHON` or `python3`. Without those packages the test says so
//! and passes, unless `POLYPACK_REQUIRE_PYTHON_MCAP` is set (CI sets it after
//! `pip install mcap==1.6.0 mcap-protobuf-support==0.6.0`), then it fails.

use std::collections::BTreeMap;
use std::process::Command;

use polypack::record::synthetic::{Synthetic, write_run};
use polypack::record::{Frame, Recorder, RecordingInfo, WriterOptions};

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

#[test]
fn python_mcap_decodes_every_topic() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("run.mcap");
    let info = RecordingInfo {
        scene_name: "py.toml".to_owned(),
        scene_toml: "[sample]\nnx = 3\n".to_owned(),
        resolved_config: "nx = 3".to_owned(),
        seed: 5,
        extra: BTreeMap::new(),
    };
    let mut recorder = Recorder::create(&path, &info, WriterOptions::default()).expect("create");
    let logged = write_run(&mut recorder, &mut Synthetic::new(3, 4, 2), 8, 2).expect("log");
    recorder.finish().expect("finish");

    let stdout = run(&python, &path, "full");
    let mut want: BTreeMap<&str, usize> = BTreeMap::new();
    let mut x_sum = 0.0;
    for (topic, _, frame) in &logged {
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
