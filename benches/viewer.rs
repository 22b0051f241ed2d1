//! `polypack view` conversion speed, in recorded steps per second (criterion's "elements"), on
//! synthetic recordings where every step records particles, contacts, membrane and state:
//! 2000 steps of a 10 × 10 sample and 100 steps of a 50 × 50 one.
//!
//! - `items`: the conversion alone (`viz::convert` into a sink that drops every item).
//! - `rrd` (with `--features viewer`): the whole `polypack view --save`, Rerun encoding and the
//!   file writer's thread included.
//!
//! `cargo bench --bench viewer --features viewer`; files go to `$POLYPACK_BENCH_DIR` or the temp
//! directory. Peak memory is measured on the real command instead (README, "Viewer").

use std::path::Path;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};

use polypack::record::synthetic::{Synthetic, write_run};
use polypack::record::{Recorder, Recording, RecordingInfo, WriterOptions};
use polypack::viz::{self, Item, Options, Stamp};

fn bench_dir() -> tempfile::TempDir {
    match std::env::var_os("POLYPACK_BENCH_DIR") {
        Some(dir) => tempfile::tempdir_in(dir),
        None => tempfile::tempdir(),
    }
    .expect("a directory for the benchmark recordings")
}

/// A recording of `stages × frames` recorded steps; returns their number.
fn record(path: &Path, side: u32, stages: u32, frames: u32) -> u64 {
    let info = RecordingInfo {
        scene_name: "bench.toml".to_owned(),
        ..RecordingInfo::default()
    };
    let mut recorder = Recorder::create(path, &info, WriterOptions::default()).expect("create");
    write_run(
        &mut recorder,
        &mut Synthetic::new(side, side, 1),
        stages,
        frames,
    )
    .expect("log");
    recorder.finish().expect("finish");
    u64::from(stages * frames)
}

fn viewer(c: &mut Criterion) {
    let dir = bench_dir();
    for (side, stages, frames) in [(10u32, 4u32, 500u32), (50, 2, 50)] {
        let mcap = dir.path().join(format!("run-{side}x{side}.mcap"));
        let steps = record(&mcap, side, stages, frames);
        let recording = Recording::open(&mcap).expect("opens");
        let mut group = c.benchmark_group(format!("viewer/{side}x{side}"));
        group.sample_size(10);
        group.measurement_time(Duration::from_secs(8));
        group.throughput(Throughput::Elements(steps));
        group.bench_function("items", |b| {
            b.iter(|| {
                let mut count = 0u64;
                let mut sink = |_: Stamp, _: Item| count += 1;
                viz::convert(&recording, &Options::default(), &mut sink, &mut |_| {})
                    .expect("converts");
                count
            })
        });
        #[cfg(feature = "viewer")]
        {
            let rrd = dir.path().join(format!("run-{side}x{side}.rrd"));
            group.bench_function("rrd", |b| {
                b.iter(|| {
                    let target = viz::Target::Save(rrd.clone());
                    let mut sink = viz::RerunSink::new(&target, "bench", None).expect("sink");
                    viz::convert(&recording, &Options::default(), &mut sink, &mut |_| {})
                        .expect("converts");
                    sink.finish().expect("writes");
                })
            });
        }
        group.finish();
    }
}

criterion_group!(benches, viewer);
criterion_main!(benches);
