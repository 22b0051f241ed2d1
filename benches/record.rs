//! The recorder alone, on real frames: write speed and file size per chunk compression, with 1
//! and 2 chunk threads, and replay speed.
//!
//! The frames are those of the bundled scene's 10 × 10 sample recorded every step (particles,
//! contacts, membrane, state) through a 0.1 t0 isotropic ramp, 2 500 steps, taken from an
//! uncompressed recording made in-process first and held in memory. Write: `Recorder::create`
//! → `log` every frame → `finish` (summary, fsync), timed on the logging thread, so it includes
//! waiting whenever the buffer is full: the rate at which a simulation that produces frames
//! faster than that can go. MB/s are of encoded (protobuf) message bytes. Replay: a full pass
//! with `Recording::frames`, decoding every message.
//!
//! `cargo bench --bench record`; the files go to `$POLYPACK_BENCH_DIR` or the temp directory.
//! `POLYPACK_BENCH_REPEAT` sets the runs per line (median; default 3).

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use polypack::protocol::execute::{Options, execute};
use polypack::record::{
    Compression, FrameAt, Recorder, Recording, RecordingInfo, WriterOptions, topic,
};
use polypack::scene::Scene;

const SCENE: &str = r#"
[sample]
nx = 10
ny = 10
seed = 3

[[stages]]
kind = "isotropic"
pressure = 0.5
ramp_time = 0.1
relax = false

[recording]
particles = "every step"
contacts = "every step"
membrane = "every step"
state = "every step"
compression = "none"
"#;

const TOPICS: [&str; 4] = [
    topic::PARTICLES,
    topic::CONTACTS,
    topic::MEMBRANE,
    topic::STATE,
];

fn bench_dir() -> tempfile::TempDir {
    match std::env::var_os("POLYPACK_BENCH_DIR") {
        Some(dir) => tempfile::tempdir_in(dir),
        None => tempfile::tempdir(),
    }
    .expect("a directory for the benchmark recordings")
}

/// The frames of a real every-step run.
fn real_frames(dir: &Path) -> Vec<FrameAt> {
    let scene = Scene::from_toml_str(SCENE, "record-bench.toml").expect("the bench scene");
    let path = dir.join("source.mcap");
    execute(
        &scene,
        Options {
            recording: Some(path.clone()),
            ..Options::default()
        },
    )
    .expect("the run");
    let frames = Recording::open(&path)
        .expect("open")
        .frames(&TOPICS)
        .collect::<Result<Vec<_>, _>>()
        .expect("frames");
    std::fs::remove_file(&path).expect("remove the source");
    frames
}

fn write(path: &Path, frames: &[FrameAt], options: &WriterOptions) -> (f64, u64) {
    let info = RecordingInfo {
        scene_name: "bench.toml".to_owned(),
        ..RecordingInfo::default()
    };
    let frames = frames.to_vec();
    let started = Instant::now();
    let mut recorder = Recorder::create(path, &info, options.clone()).expect("create");
    for f in frames {
        recorder
            .log(
                TOPICS[f.topic],
                polypack::record::sim_time(f.log_time),
                f.frame,
            )
            .expect("log");
    }
    let stats = recorder.finish().expect("finish");
    (started.elapsed().as_secs_f64(), stats.file_bytes)
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

fn main() {
    let repeat: usize = std::env::var("POLYPACK_BENCH_REPEAT")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(3)
        .max(1);
    let dir = bench_dir();
    let frames = real_frames(dir.path());
    let bytes: u64 = frames.iter().map(|f| f.frame.encoded_len() as u64).sum();
    let mb = bytes as f64 / 1e6;
    println!(
        "{} frames of a 10 × 10 every-step run, {mb:.1} MB encoded; load average {}",
        frames.len(),
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim()
    );
    println!("| compression | file / encoded | write MB/s, 1 thread | write MB/s, 2 threads |");
    println!("|---|---:|---:|---:|");
    let path = dir.path().join("bench.mcap");
    for text in [
        "none", "lz4", "zstd -7", "zstd -5", "zstd -4", "zstd -3", "zstd -2", "zstd -1", "zstd 1",
        "zstd 2", "zstd 3", "zstd 6", "zstd 9",
    ] {
        let compression = Compression::parse(text).expect("a setting");
        let mut file = 0;
        let mut rates = Vec::new();
        for workers in [1, 2] {
            let options = WriterOptions {
                compression,
                workers,
                flush_interval: None,
                ..WriterOptions::default()
            };
            let walls: Vec<f64> = (0..repeat)
                .map(|_| {
                    let (wall, size) = write(&path, &frames, &options);
                    file = size;
                    wall
                })
                .collect();
            rates.push(mb / median(walls));
        }
        println!(
            "| {text} | {:.3} | {:.0} | {:.0} |",
            file as f64 / bytes as f64,
            rates[0],
            rates[1]
        );
    }

    let options = WriterOptions::default();
    write(&path, &frames, &options);
    let walls: Vec<f64> = (0..repeat)
        .map(|_| {
            let started = Instant::now();
            let recording = Recording::open(&path).expect("open");
            let mut n = 0;
            for item in recording.frames(&TOPICS) {
                black_box(item.expect("frame"));
                n += 1;
            }
            assert_eq!(n, frames.len());
            started.elapsed().as_secs_f64()
        })
        .collect();
    println!(
        "replay ({}): {:.0} MB/s",
        options.compression.spelling(),
        mb / median(walls)
    );
}
