//! The recorder's threads (chunk pool, writer) run at a lower scheduling priority than the
//! thread that logs, so that on a machine whose cores the simulation fills they take a core
//! only when one is idle (docs/recording.md). Linux only: the niceness of each thread is read
//! from /proc/self/task/<tid>/stat.

#![cfg(target_os = "linux")]

use polypack::record::synthetic::Synthetic;
use polypack::record::{Recorder, RecordingInfo, WriterOptions, topic};

/// The niceness in a /proc/<pid>/task/<tid>/stat line: field 19 (proc(5)), counted after the
/// parenthesised name, which may itself hold spaces; state is field 3.
fn nice_of(stat: &str) -> i64 {
    let rest = &stat[stat.rfind(')').expect("stat has (comm)") + 2..];
    rest.split_whitespace()
        .nth(19 - 3)
        .expect("field 19")
        .parse()
        .expect("a number")
}

/// Name and niceness of every thread of this process.
fn threads() -> Vec<(String, i64)> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc/self/task").expect("/proc/self/task") {
        let dir = entry.expect("a task").path();
        let (Ok(comm), Ok(stat)) = (
            std::fs::read_to_string(dir.join("comm")),
            std::fs::read_to_string(dir.join("stat")),
        ) else {
            continue; // the thread ended meanwhile
        };
        out.push((comm.trim().to_owned(), nice_of(&stat)));
    }
    out
}

fn own_nice() -> i64 {
    nice_of(&std::fs::read_to_string("/proc/thread-self/stat").expect("/proc/thread-self/stat"))
}

#[test]
fn the_recorders_threads_run_at_nice_10_and_the_logging_thread_keeps_its_priority() {
    let dir = tempfile::tempdir().unwrap();
    let before = own_nice();
    let options = WriterOptions {
        workers: 2,
        ..WriterOptions::default()
    };
    let mut recorder = Recorder::create(
        &dir.path().join("run.mcap"),
        &RecordingInfo::default(),
        options,
    )
    .expect("create");
    let mut s = Synthetic::new(4, 4, 3);
    recorder
        .log(topic::SAMPLE, 0.0, s.sample(1))
        .expect("log the sample");
    recorder.end_chunk().expect("a chunk to the pool");

    // The writer, the flusher and two chunk threads; the kernel cuts their names to 15 bytes,
    // "polypack-record". A new thread takes its name and its priority as it starts, so wait
    // for all four.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    loop {
        let all = threads();
        let ours: Vec<_> = all
            .iter()
            .filter(|(name, _)| name.starts_with("polypack-record"))
            .collect();
        // Nice 10 is set, not added: a thread that was already above 10 may stay there.
        if ours.len() == 4 && ours.iter().all(|(_, nice)| *nice >= 10) {
            break;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "after 10 s, not four recorder threads at nice 10 or more: {all:?} (the logging \
             thread is at {before})"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert_eq!(own_nice(), before, "the logging thread's priority changed");
    recorder.finish().expect("finish");
}
