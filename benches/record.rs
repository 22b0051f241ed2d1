//! Recorder write speed and replay read speed, in MB/s of encoded (protobuf) message bytes, for
//! /particles frames of a 10 × 10 and a 100 × 100 sample.
//!
//! Write: `Recorder::create` → `log` every frame → `finish` (summary, fsync), timed on the
//! engine's thread, so it includes waiting for the writer whenever the queue is full: the rate
//! a simulation producing frames faster than the disk takes would see. Read: a full replay with
//! `Recording::messages`, decoding every frame.
//!
//! `cargo bench --bench record`; the file goes to `$POLYPACK_BENCH_DIR` or the temp directory.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use prost::Message;

use polypack::record::proto::Particles;
use polypack::record::synthetic::Synthetic;
use polypack::record::{Recorder, Recording, RecordingInfo, WriterOptions, topic};

fn frames(side: u32, count: u64) -> Vec<Particles> {
    let mut synthetic = Synthetic::new(side, side, 1);
    (0..count)
        .map(|k| synthetic.particles(k, k as f64 * 1e-3))
        .collect()
}

fn bench_dir() -> tempfile::TempDir {
    match std::env::var_os("POLYPACK_BENCH_DIR") {
        Some(dir) => tempfile::tempdir_in(dir),
        None => tempfile::tempdir(),
    }
    .expect("a directory for the benchmark recordings")
}

fn write(path: &PathBuf, frames: Vec<Particles>, options: &WriterOptions) {
    let info = RecordingInfo {
        scene_name: "bench.toml".to_owned(),
        ..RecordingInfo::default()
    };
    let mut recorder = Recorder::create(path, &info, options.clone()).expect("create");
    for frame in frames {
        let t = frame.time;
        recorder.log(topic::PARTICLES, t, frame).expect("log");
    }
    recorder.finish().expect("finish");
}

fn record(c: &mut Criterion) {
    let dir = bench_dir();
    // About 10 MB (10 × 10) and 50 MB (100 × 100) of frames per recording.
    for (side, count) in [(10u32, 2000u64), (100, 100)] {
        let frames = frames(side, count);
        let bytes: u64 = frames.iter().map(|f| f.encoded_len() as u64).sum();
        let path = dir.path().join(format!("particles-{side}x{side}.mcap"));
        let mut group = c.benchmark_group(format!("record/particles {side}x{side}"));
        group.sample_size(10);
        group.measurement_time(Duration::from_secs(8));
        group.throughput(Throughput::Bytes(bytes));
        for (name, options) in [
            ("write zstd", WriterOptions::default()),
            (
                "write zstd, 1 worker",
                WriterOptions {
                    workers: 1,
                    ..WriterOptions::default()
                },
            ),
        ] {
            group.bench_function(name, |b| {
                b.iter_batched(
                    || frames.clone(),
                    |frames| write(&path, frames, &options),
                    BatchSize::PerIteration,
                )
            });
        }
        write(&path, frames.clone(), &WriterOptions::default());
        group.bench_function("replay", |b| {
            b.iter(|| {
                let recording = Recording::open(&path).expect("open");
                let mut n = 0;
                for item in recording.messages::<Particles>(topic::PARTICLES) {
                    let (_, frame) = item.expect("frame");
                    n += black_box(frame).x.len();
                }
                assert_eq!(n, (side * side) as usize * count as usize);
            })
        });
        group.finish();

        // One plain line per size for reports (criterion prints its own statistics above).
        let started = Instant::now();
        write(&path, frames.clone(), &WriterOptions::default());
        let written = started.elapsed();
        let file = std::fs::metadata(&path).expect("file").len();
        let started = Instant::now();
        let recording = Recording::open(&path).expect("open");
        let mut n = 0;
        for item in recording.messages::<Particles>(topic::PARTICLES) {
            black_box(item.expect("frame"));
            n += 1;
        }
        let read = started.elapsed();
        let mb = bytes as f64 / 1e6;
        println!(
            "particles {side}x{side}: {count} frames, {mb:.1} MB encoded, file {:.1} MB \
             (zstd ratio {:.2}); write {:.0} MB/s, replay {:.0} MB/s ({n} frames)",
            file as f64 / 1e6,
            file as f64 / bytes as f64,
            mb / written.as_secs_f64(),
            mb / read.as_secs_f64(),
        );
    }
}

criterion_group!(benches, record);
criterion_main!(benches);
