//! A study on Slurm: `polypack study slurm` writes a job array over the manifest and a merge job
//! after it; submitted to a real (one-node) cluster, the array's report equals the local
//! runner's on the same plan.
//!
//! The cluster test needs Slurm's client commands and a cluster that runs jobs: `.ci/run` starts
//! one with `.ci/slurm-up.sh` and sets POLYPACK_REQUIRE_SLURM=1, under which a missing or dead
//! Slurm fails the test. Without that variable the test says SKIPPED.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{ok, polypack};

/// The small study of tests/study_run.rs (10 tasks).
const STUDY: &str = common::SMALL_STUDY;
const TASKS: usize = 10;

fn planned() -> tempfile::TempDir {
    let tmp = tempfile::tempdir().expect("temp dir");
    std::fs::write(tmp.path().join("study.toml"), STUDY).expect("write");
    ok(&polypack(
        &["--quiet", "study", "plan", "study.toml", "--out", "s"],
        tmp.path(),
    ));
    tmp
}

#[test]
fn the_scripts_run_every_task_of_the_plan_with_this_binary_and_the_resources() {
    let tmp = planned();
    let out = ok(&polypack(
        &[
            "study",
            "slurm",
            "s",
            "--partition",
            "short",
            "--time",
            "00:05:00",
            "--cpus-per-task",
            "2",
            "--mem",
            "500M",
        ],
        tmp.path(),
    ));
    assert!(out.contains("a job array over 10 tasks"), "{out}");
    let dir = std::fs::canonicalize(tmp.path().join("s")).expect("dir");
    let exe = std::fs::canonicalize(env!("CARGO_BIN_EXE_polypack")).expect("exe");
    let array = std::fs::read_to_string(dir.join("slurm/study.sbatch")).expect("study.sbatch");
    for line in [
        "#!/bin/bash\n".to_string(),
        format!("#SBATCH --array=0-{}\n", TASKS - 1),
        "#SBATCH --partition=short\n".into(),
        "#SBATCH --time=00:05:00\n".into(),
        "#SBATCH --cpus-per-task=2\n".into(),
        "#SBATCH --mem=500M\n".into(),
        format!(
            "#SBATCH --output=\"{}/slurm/logs/task-%A_%a.out\"\n",
            dir.display()
        ),
        "export RAYON_NUM_THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"\n".into(),
        format!(
            "exec '{}' --quiet study task '{}' --index \"$SLURM_ARRAY_TASK_ID\"\n",
            exe.display(),
            dir.display()
        ),
    ] {
        assert!(array.contains(&line), "{line:?} missing from\n{array}");
    }
    let merge = std::fs::read_to_string(dir.join("slurm/merge.sbatch")).expect("merge.sbatch");
    for line in [
        "#SBATCH --kill-on-invalid-dep=yes\n".to_string(),
        "#SBATCH --time=00:05:00\n".into(),
        format!(
            "exec '{}' --quiet study merge '{}'\n",
            exe.display(),
            dir.display()
        ),
    ] {
        assert!(merge.contains(&line), "{line:?} missing from\n{merge}");
    }
    assert!(dir.join("slurm/logs").is_dir(), "Slurm does not create it");
}

#[test]
fn submitting_without_sbatch_or_with_bad_resources_says_what_is_wrong() {
    let tmp = planned();
    let empty = tempfile::tempdir().expect("temp dir");
    let out = Command::new(env!("CARGO_BIN_EXE_polypack"))
        .args(["study", "slurm", "s", "--submit"])
        .current_dir(tmp.path())
        .env("PATH", empty.path())
        .output()
        .expect("runs");
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success()
            && msg.contains("the `sbatch` command was not found on PATH")
            && msg.contains("slurm/study.sbatch"),
        "{msg}"
    );
    assert!(tmp.path().join("s/slurm/study.sbatch").is_file());

    for (flag, value, allowed) in [
        ("--time", "1h", "a Slurm time limit"),
        ("--mem", "2GB", "memory per node"),
        ("--partition", "a b", "a partition name"),
    ] {
        let out = polypack(&["study", "slurm", "s", flag, value], tmp.path());
        let msg = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && msg.contains(&format!("{flag} {value:?}: allowed {allowed}")),
            "{msg}"
        );
    }
    let out = polypack(&["study", "slurm", "s", "--cpus-per-task", "0"], tmp.path());
    assert!(!out.status.success());
}

/// Runs a Slurm client command; its stdout, or why it failed.
fn slurm(cmd: &str, args: &[&str]) -> Result<String, String> {
    match Command::new(cmd).args(args).output() {
        Err(e) => Err(format!("`{cmd}` cannot be run ({e})")),
        Ok(o) if !o.status.success() => Err(format!(
            "`{cmd} {}` failed ({}): {}",
            args.join(" "),
            o.status,
            String::from_utf8_lossy(&o.stderr).trim()
        )),
        Ok(o) => Ok(String::from_utf8_lossy(&o.stdout).into_owned()),
    }
}

/// Why Slurm cannot run jobs here, or None when it can.
fn slurm_unavailable() -> Option<String> {
    let conf = std::env::var("SLURM_CONF").ok();
    for cmd in ["sbatch", "squeue", "sinfo", "scontrol"] {
        match Command::new(cmd).arg("--version").output() {
            Err(e) => {
                return Some(format!(
                    "`{cmd}` cannot be run ({e}): Slurm's client commands are not installed"
                ));
            }
            Ok(o) if !o.status.success() => {
                return Some(format!(
                    "`{cmd} --version` failed: Slurm is not configured here (SLURM_CONF = \
                     {conf:?}): {}",
                    String::from_utf8_lossy(&o.stderr).trim()
                ));
            }
            Ok(_) => {}
        }
    }
    let states = match slurm("sinfo", &["-h", "-N", "-o", "%T"]) {
        Ok(s) => s,
        Err(why) => {
            return Some(format!(
                "{why}: no Slurm controller answers (SLURM_CONF = {conf:?})"
            ));
        }
    };
    let up = states.lines().any(|s| {
        let s = s
            .trim()
            .trim_end_matches(['*', '~', '#', '!', '%', '$', '@', '^', '-']);
        matches!(s, "idle" | "mixed" | "allocated" | "completing")
    });
    (!up).then(|| format!("no Slurm node is up (sinfo: {:?})", states.trim()))
}

/// A job's state from `scontrol show job` (None once Slurm has forgotten the job).
fn job_state(id: &str) -> Option<String> {
    let text = slurm("scontrol", &["show", "job", "-o", id]).ok()?;
    text.split_whitespace()
        .find_map(|w| w.strip_prefix("JobState="))
        .map(str::to_string)
}

fn job_id(stdout: &str, label: &str) -> String {
    stdout
        .lines()
        .find_map(|l| l.strip_prefix(label))
        .and_then(|rest| rest.split_whitespace().next())
        .filter(|id| id.bytes().all(|b| b.is_ascii_digit()))
        .unwrap_or_else(|| panic!("no {label:?} line in\n{stdout}"))
        .to_string()
}

/// Everything the jobs wrote, for a failure message.
fn logs(dir: &Path) -> String {
    let mut text = String::new();
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .filter_map(Result::ok)
        .map(|e| e.path())
        .collect();
    files.sort();
    for f in files {
        let body = std::fs::read_to_string(&f).unwrap_or_default();
        text.push_str(&format!("--- {}\n{body}", f.display()));
    }
    text
}

#[test]
#[ignore = "needs a Slurm cluster (.ci/slurm-up.sh); .ci/run runs it"]
fn a_study_submitted_as_a_slurm_job_array_reports_as_the_local_runner() {
    if let Some(why) = slurm_unavailable() {
        let required =
            std::env::var("POLYPACK_REQUIRE_SLURM").is_ok_and(|v| !v.is_empty() && v != "0");
        assert!(
            !required,
            "POLYPACK_REQUIRE_SLURM is set, but Slurm cannot run jobs here: {why}. `.ci/run` \
             starts a one-node cluster with `.ci/slurm-up.sh` (as root; it installs slurm-wlm and \
             munge with apt-get) and exports SLURM_CONF=target/ci-slurm/slurm.conf; see its output \
             and target/ci-slurm/*.log"
        );
        eprintln!("SKIPPED: {why} (POLYPACK_REQUIRE_SLURM=1 makes this a failure)");
        return;
    }
    let started = Instant::now();
    let tmp = planned();
    let out = ok(&polypack(
        &[
            "study",
            "slurm",
            "s",
            "--time",
            "00:20:00",
            "--cpus-per-task",
            "1",
            "--submit",
        ],
        tmp.path(),
    ));
    let array = job_id(&out, "submitted job array ");
    let merge = job_id(&out, "submitted merge job ");
    assert!(
        out.contains(&format!("after every task of job {array} succeeded")),
        "{out}"
    );

    // The local runner on the same scene, while the cluster works.
    ok(&polypack(
        &["--quiet", "study", "run", "study.toml", "--out", "local"],
        tmp.path(),
    ));

    let s = tmp.path().join("s");
    let log_dir = s.join("slurm/logs");
    let limit = Duration::from_secs(900);
    let state = loop {
        match job_state(&merge) {
            Some(state)
                if !matches!(
                    state.as_str(),
                    "PENDING" | "RUNNING" | "CONFIGURING" | "COMPLETING" | "SUSPENDED"
                ) =>
            {
                break state;
            }
            None => break "FORGOTTEN".to_string(),
            Some(_) => {}
        }
        if started.elapsed() > limit {
            let _ = slurm("scancel", &[&array, &merge]);
            panic!(
                "the study's jobs did not finish within {limit:?} (squeue: {:?})\n{}",
                slurm("squeue", &[]),
                logs(&log_dir)
            );
        }
        std::thread::sleep(Duration::from_millis(500));
    };
    assert!(
        state == "COMPLETED" || (state == "FORGOTTEN" && s.join("report.md").is_file()),
        "merge job {merge} ended {state}\n{}",
        logs(&log_dir)
    );
    let wall = started.elapsed();

    // Every index ran under Slurm as its own job, and the merge ran after them.
    for index in 0..TASKS {
        let log = log_dir.join(format!("task-{array}_{index}.out"));
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        assert!(
            text.contains(&format!("task {index} ")) && text.contains(": done"),
            "{}: {text:?}",
            log.display()
        );
    }
    let merge_log =
        std::fs::read_to_string(log_dir.join(format!("merge-{merge}.out"))).expect("merge log");
    assert!(merge_log.contains("fitted parameters"), "{merge_log}");

    assert_eq!(
        common::study_report(&s),
        common::study_report(&tmp.path().join("local"))
    );
    eprintln!(
        "Slurm study of {TASKS} tasks: submitted, run and merged in {:.1} s (with the local run \
         beside it)",
        wall.as_secs_f64()
    );
}
