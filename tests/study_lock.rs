//! One copy of a study task at a time (issue 14): while a task runs, a second `study task` on it
//! (a Slurm requeue of a job whose first copy still runs) is refused with a message naming the
//! task, the lock file, its holder and how to clear a stale lock; a lock left by a copy that was
//! killed on this host is taken over with a warning, and the task then runs to done.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use polypack::study::lock::{Holder, LOCK_FILE, hostname};

use common::{ok, polypack};

/// One 5 × 5 sample, one probe at q = 0 (a few seconds), nothing else.
fn study() -> String {
    common::SMALL_STUDY
        .replace("seeds = [1, 2]", "seeds = [1]")
        .replace("q_over_p = [0.0, 0.3]", "q_over_p = [0.0]")
        .replace("failure_pressures = [0.25, 0.5, 0.75]\n", "")
}

fn planned() -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().expect("temp dir");
    std::fs::write(tmp.path().join("study.toml"), study()).expect("write");
    ok(&polypack(
        &["--quiet", "study", "plan", "study.toml", "--out", "s"],
        tmp.path(),
    ));
    let dir = tmp.path().join("s");
    (tmp, dir)
}

fn task_dir(study: &Path) -> PathBuf {
    std::fs::read_dir(study.join("tasks"))
        .expect("tasks/")
        .map(|e| e.expect("entry").path())
        .find(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("0000-")
        })
        .expect("the directory of task 0")
}

#[test]
fn a_second_copy_of_a_running_task_is_refused_and_the_first_finishes() {
    let (_tmp, dir) = planned();
    let mut first = Command::new(env!("CARGO_BIN_EXE_polypack"))
        .args(["--quiet", "study", "task"])
        .arg(&dir)
        .args(["--index", "0"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let started = Instant::now();
    let lock = loop {
        let found = std::fs::read_dir(dir.join("tasks"))
            .into_iter()
            .flatten()
            .filter_map(Result::ok)
            .map(|e| e.path().join(LOCK_FILE))
            .find(|p| p.is_file());
        if let Some(lock) = found {
            break lock;
        }
        if let Some(status) = first.try_wait().expect("wait") {
            panic!("the first copy ended ({status}) before its lock was seen");
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no lock file appeared"
        );
        std::thread::sleep(Duration::from_millis(2));
    };
    let holder: Holder =
        serde_json::from_str(&std::fs::read_to_string(&lock).expect("lock")).expect("json");
    assert_eq!(holder.pid, first.id());
    assert_eq!(holder.host, hostname());

    let second = polypack(
        &["study", "task", dir.to_str().unwrap(), "--index", "0"],
        dir.parent().unwrap(),
    );
    let still_running = first.try_wait().expect("wait").is_none();
    assert!(!second.status.success(), "the second copy ran");
    let msg = String::from_utf8_lossy(&second.stderr);
    let name = task_dir(&dir)
        .file_name()
        .unwrap()
        .to_string_lossy()
        .into_owned();
    for part in [
        format!("task {name} is already running"),
        lock.display().to_string(),
        format!("pid {}", first.id()),
        format!("host {}", hostname()),
        format!("remove {}", lock.display()),
    ] {
        assert!(msg.contains(&part), "{part:?} missing from: {msg}");
    }
    assert!(
        still_running || task_dir(&dir).join("done.json").is_file(),
        "the refusal must not disturb the first copy"
    );

    let out = first.wait_with_output().expect("the first copy ends");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let tdir = task_dir(&dir);
    assert!(tdir.join("done.json").is_file());
    assert!(!tdir.join(LOCK_FILE).exists(), "the lock outlived its task");
    // Only the first copy's recording: the refused one renamed nothing.
    assert!(tdir.join("run.mcap").is_file());
    assert!(!tdir.join("run.partial-1.mcap").exists());
}

#[test]
fn a_stale_lock_of_a_killed_copy_is_taken_over_with_a_warning() {
    let (_tmp, dir) = planned();
    let tdir = dir.join("tasks").join(
        polypack::study::Plan::read(&dir).expect("manifest").tasks[0]
            .name
            .clone(),
    );
    std::fs::create_dir_all(&tdir).expect("task dir");
    // As a copy killed on this host leaves it: its pid no longer runs (above the kernel's
    // pid_max, so certainly not).
    let stale = Holder {
        pid: 4_194_305,
        ..Holder::this_process()
    };
    if !Path::new("/proc/self/stat").exists() {
        eprintln!("SKIPPED: no /proc, so a pid cannot be checked here");
        return;
    }
    std::fs::write(
        tdir.join(LOCK_FILE),
        serde_json::to_string(&stale).expect("json"),
    )
    .expect("write the stale lock");
    let out = polypack(
        &["study", "task", dir.to_str().unwrap(), "--index", "0"],
        dir.parent().unwrap(),
    );
    ok(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("took over the stale lock") && err.contains("pid 4194305"),
        "{err}"
    );
    assert!(tdir.join("done.json").is_file());
    assert!(!tdir.join(LOCK_FILE).exists());
    let done = std::fs::read_to_string(tdir.join("done.json")).expect("done.json");
    assert!(done.contains("lock_taken_over"), "{done}");

    // A lock held on another host cannot be checked from here: refused, not taken over.
    std::fs::remove_file(tdir.join("done.json")).expect("undo");
    let elsewhere = Holder {
        host: format!("{}-elsewhere", hostname()),
        ..stale
    };
    std::fs::write(
        tdir.join(LOCK_FILE),
        serde_json::to_string(&elsewhere).expect("json"),
    )
    .expect("write");
    let out = polypack(
        &["study", "task", dir.to_str().unwrap(), "--index", "0"],
        dir.parent().unwrap(),
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("-elsewhere") && err.contains("remove"),
        "{err}"
    );
    assert!(!tdir.join("done.json").exists());
}
