//! The reader Foxglove uses opens what polypack writes: TypeScript's `@mcap/core`, with
//! Foxglove's WebAssembly zstd and lz4, and `protobufjs` built from each channel's embedded
//! FileDescriptorSet (tools/ts-reader/read.mjs) decode every topic, with every chunk
//! compression a scene can choose, indexed and as a stream, and a cut file up to the cut.
//!
//! Needs Node.js (`$POLYPACK_NODE` or `node`) and `npm ci --prefix tools/ts-reader`. Without
//! them the test says so and passes, unless `POLYPACK_REQUIRE_TS_READER` is set (`.ci/run` sets
//! it after installing them), then it fails.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use polypack::record::synthetic::{Logged, Synthetic, write_run};
use polypack::record::{Compression, Frame, Recorder, Recording, RecordingInfo, WriterOptions};

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/ts-reader/read.mjs")
}

fn node() -> Option<String> {
    let node = std::env::var("POLYPACK_NODE").unwrap_or_else(|_| "node".to_owned());
    let modules = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/ts-reader/node_modules");
    let problem = if !Command::new(&node)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
    {
        format!("{node} does not run")
    } else if !modules.join("@mcap/core").exists() {
        format!("{} lacks @mcap/core", modules.display())
    } else {
        return Some(node);
    };
    assert!(
        std::env::var_os("POLYPACK_REQUIRE_TS_READER").is_none(),
        "POLYPACK_REQUIRE_TS_READER is set but {problem}; install with: npm ci --prefix tools/ts-reader"
    );
    eprintln!(
        "SKIPPED (the TypeScript reader is not tested: {problem}; install with: npm ci --prefix \
         tools/ts-reader; set POLYPACK_REQUIRE_TS_READER=1 to make this fatal)"
    );
    None
}

/// Messages per topic, the /particles x sum and why a stream stopped, as the script reports.
fn read(node: &str, path: &Path, mode: &str) -> (BTreeMap<String, u64>, f64, Option<String>) {
    let out = Command::new(node)
        .arg(script())
        .arg(path)
        .arg(mode)
        .output()
        .expect("node runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "read.mjs {mode} failed on {}:\n{stdout}\n{}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_str(&stdout).expect("one JSON object");
    let counts = json["counts"]
        .as_object()
        .expect("counts")
        .iter()
        .map(|(k, v)| (k.clone(), v.as_u64().expect("a count")))
        .collect();
    let x_sum = json["x_sum"].as_f64().expect("x_sum");
    let stopped = json["stopped"].as_str().map(str::to_owned);
    (counts, x_sum, stopped)
}

fn synthetic(dir: &Path, compression: Compression) -> (PathBuf, Logged) {
    let path = dir.join(format!("{}.mcap", compression.spelling().replace(' ', "")));
    let options = WriterOptions {
        compression,
        ..WriterOptions::default()
    };
    let mut recorder = Recorder::create(&path, &RecordingInfo::default(), options).expect("create");
    let logged = write_run(&mut recorder, &mut Synthetic::new(4, 3, 6), 6, 2).expect("log");
    recorder.finish().expect("finish");
    (path, logged)
}

#[test]
#[ignore = "needs Node.js and `npm ci --prefix tools/ts-reader`; .ci/run runs it"]
fn the_typescript_reader_decodes_every_topic_with_every_compression() {
    let Some(node) = node() else { return };
    let dir = tempfile::tempdir().expect("temp dir");
    // The decoders do not see the level: one zstd setting stands for all.
    for text in ["zstd 1", "lz4", "none"] {
        let compression = Compression::parse(text).expect("a setting");
        let (path, logged) = synthetic(dir.path(), compression);
        let mut want: BTreeMap<String, u64> = BTreeMap::new();
        let mut x_sum = 0.0;
        for (topic, _, frame) in &logged {
            *want.entry((*topic).to_owned()).or_default() += 1;
            if let Frame::Particles(p) = frame {
                x_sum += p.x.iter().sum::<f64>();
            }
        }
        assert_eq!(
            want.len(),
            polypack::record::topic::ALL.len(),
            "every topic logged"
        );
        for mode in ["indexed", "stream"] {
            let (counts, sum, stopped) = read(&node, &path, mode);
            assert_eq!(counts, want, "{text}, {mode}");
            assert!(
                (sum - x_sum).abs() <= 1e-9 * x_sum.abs(),
                "{text}: {sum} vs {x_sum}"
            );
            assert_eq!(stopped, None, "{text}, {mode}");
        }

        // Cut inside the data: the stream reader gets exactly the complete chunks before it.
        let bytes = std::fs::read(&path).expect("read");
        let cut = dir.path().join("cut.mcap");
        std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).expect("write");
        let scan = Recording::open(&cut).expect("open").scan().expect("scan");
        let rust: BTreeMap<String, u64> = scan
            .topics
            .iter()
            .filter(|t| t.messages > 0)
            .map(|t| (t.topic.clone(), t.messages))
            .collect();
        let (counts, _, stopped) = read(&node, &cut, "stream");
        assert!(stopped.is_some(), "{text}: the cut is noticed");
        assert_eq!(counts, rust, "{text}: the cut file");
    }
}
