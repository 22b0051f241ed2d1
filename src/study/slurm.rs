//! A study on a Slurm cluster: one job array over the manifest's tasks, whose index `I` runs
//! `polypack study task DIR --index I`, and the merge as a second job that starts once every
//! index has succeeded (`--dependency=afterok`). The scripts go to `DIR/slurm/`, the jobs' output
//! to `DIR/slurm/logs/`.
//!
//! Because a task is idempotent (done: nothing to do; interrupted: resumed from its last
//! checkpoint), the array, or any of its indices, can be submitted again at any time:
//! `sbatch --array=3,7 DIR/slurm/study.sbatch` reruns only tasks 3 and 7 (an `--array` on the
//! command line overrides the script's).

use std::path::{Path, PathBuf};
use std::process::Command;

use super::{Plan, StudyError, io};

/// The resources of each job (Slurm's defaults when None).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Resources {
    pub partition: Option<String>,
    /// Time limit, in one of Slurm's forms (`MM`, `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM`,
    /// `D-HH:MM:SS`).
    pub time: Option<String>,
    pub cpus_per_task: Option<u32>,
    /// Memory per node, e.g. `2G` or `500M` (a number with an optional K, M, G or T).
    pub mem: Option<String>,
}

/// Whether `text` is a Slurm time limit: `[D-]` followed by up to three `:`-separated numbers
/// (minutes, minutes:seconds, hours:minutes:seconds; after a day count, hours[:minutes[:seconds]]).
fn is_time_limit(text: &str) -> bool {
    if matches!(text.to_ascii_lowercase().as_str(), "infinite" | "unlimited") {
        return true;
    }
    let number = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    let rest = match text.split_once('-') {
        Some((days, rest)) if number(days) => rest,
        Some(_) => return false,
        None => text,
    };
    let parts: Vec<&str> = rest.split(':').collect();
    parts.len() <= 3 && parts.iter().all(|p| number(p))
}

fn is_memory(text: &str) -> bool {
    let digits = text.trim_end_matches(|c: char| "KMGTkmgt".contains(c));
    text.len() - digits.len() <= 1
        && !digits.is_empty()
        && digits.bytes().all(|b| b.is_ascii_digit())
}

impl Resources {
    /// Refuses values sbatch would refuse, before anything is written.
    pub fn validate(&self) -> Result<(), StudyError> {
        let bad = |flag: &str, value: &str, allowed: &str| {
            Err(StudyError::Slurm(format!(
                "--{flag} {value:?}: allowed {allowed}"
            )))
        };
        if let Some(p) = &self.partition
            && (p.is_empty() || p.contains(|c: char| c.is_whitespace() || c == '\'' || c == '"'))
        {
            return bad(
                "partition",
                p,
                "a partition name (or a comma-separated list)",
            );
        }
        if let Some(t) = &self.time
            && !is_time_limit(t)
        {
            return bad(
                "time",
                t,
                "a Slurm time limit: MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS",
            );
        }
        if self.cpus_per_task == Some(0) {
            return bad("cpus-per-task", "0", "1 or more");
        }
        if let Some(m) = &self.mem
            && !is_memory(m)
        {
            return bad(
                "mem",
                m,
                "memory per node: a number of megabytes, or a number with K, M, G or T (e.g. 2G)",
            );
        }
        Ok(())
    }

    fn directives(&self) -> String {
        let mut s = String::new();
        if let Some(p) = &self.partition {
            s.push_str(&format!("#SBATCH --partition={p}\n"));
        }
        if let Some(t) = &self.time {
            s.push_str(&format!("#SBATCH --time={t}\n"));
        }
        if let Some(n) = self.cpus_per_task {
            s.push_str(&format!("#SBATCH --cpus-per-task={n}\n"));
        }
        if let Some(m) = &self.mem {
            s.push_str(&format!("#SBATCH --mem={m}\n"));
        }
        s
    }
}

/// The scripts written for a study.
#[derive(Clone, Debug, PartialEq)]
pub struct Scripts {
    /// The study directory, absolute.
    pub dir: PathBuf,
    /// `DIR/slurm/study.sbatch`: the job array.
    pub array: PathBuf,
    /// `DIR/slurm/merge.sbatch`: the merge.
    pub merge: PathBuf,
    /// `DIR/slurm/logs/`: the jobs' output.
    pub logs: PathBuf,
    pub tasks: usize,
}

/// `text` as one word for the shell (single quotes).
fn shell_word(text: &str) -> String {
    format!("'{}'", text.replace('\'', r"'\''"))
}

/// An `#SBATCH --output=` value: the file `pattern` (with Slurm's `%A`, `%a`, `%j`) in the
/// directory `logs`, whose own `%` are doubled so Slurm keeps them; the whole in double quotes.
fn output_pattern(logs: &Path, pattern: &str) -> String {
    let dir = logs.display().to_string().replace('%', "%%");
    format!("\"{dir}/{pattern}\"")
}

/// A job name from the study directory's name: letters, digits, `-`, `_` and `.` only.
fn job_name(dir: &Path) -> String {
    let name: String = dir
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if name.is_empty() {
        "polypack-study".into()
    } else {
        format!("polypack-{name}")
    }
}

const THREADS: &str = "# A task's probe directions run in parallel on the CPUs Slurm gave the job, not on all of\n\
                       # the node's.\n\
                       export RAYON_NUM_THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"\n";

/// The job array's script: index `I` runs task `I` of the manifest in `dir` with `polypack` (both
/// absolute paths: the jobs run wherever Slurm puts them).
pub fn array_script(dir: &Path, tasks: usize, polypack: &Path, resources: &Resources) -> String {
    let logs = dir.join("slurm").join("logs");
    format!(
        "#!/bin/bash\n\
         # Written by `polypack study slurm`: the study {dir} as a Slurm job array, one index per\n\
         # task of its manifest.json ({tasks} tasks). Index I runs `polypack study task DIR --index I`,\n\
         # which does nothing for a task already done and resumes an interrupted one, so the whole\n\
         # array or some of its indices can be submitted again: `sbatch --array=3,7 {array}`.\n\
         #SBATCH --job-name={name}\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --output={output}\n\
         {resources}\
         set -euo pipefail\n\
         {THREADS}\
         exec {exe} --quiet study task {dir_word} --index \"$SLURM_ARRAY_TASK_ID\"\n",
        dir = dir.display(),
        array = dir.join("slurm").join("study.sbatch").display(),
        name = job_name(dir),
        last = tasks - 1,
        output = output_pattern(&logs, "task-%A_%a.out"),
        resources = resources.directives(),
        exe = shell_word(&polypack.display().to_string()),
        dir_word = shell_word(&dir.display().to_string()),
    )
}

/// The merge job's script: `polypack study merge DIR`, meant to run after the whole array.
pub fn merge_script(dir: &Path, polypack: &Path, resources: &Resources) -> String {
    let logs = dir.join("slurm").join("logs");
    format!(
        "#!/bin/bash\n\
         # Written by `polypack study slurm`: the merge of the study {dir} into its report.md, to run\n\
         # once every task of the array has succeeded: `polypack study slurm --submit` submits it\n\
         # with --dependency=afterok:ARRAY_JOB (by hand: sbatch --dependency=afterok:ARRAY_JOB {merge}).\n\
         # If a task fails, the dependency can never be met and Slurm cancels this job.\n\
         #SBATCH --job-name={name}-merge\n\
         #SBATCH --output={output}\n\
         #SBATCH --kill-on-invalid-dep=yes\n\
         {resources}\
         set -euo pipefail\n\
         {THREADS}\
         exec {exe} --quiet study merge {dir_word}\n",
        dir = dir.display(),
        merge = dir.join("slurm").join("merge.sbatch").display(),
        name = job_name(dir),
        output = output_pattern(&logs, "merge-%j.out"),
        resources = resources.directives(),
        exe = shell_word(&polypack.display().to_string()),
        dir_word = shell_word(&dir.display().to_string()),
    )
}

/// Writes `dir/slurm/study.sbatch` and `dir/slurm/merge.sbatch` for `plan`, run by the polypack
/// binary at `polypack`, and creates `dir/slurm/logs/` (Slurm does not create it).
pub fn write_scripts(
    dir: &Path,
    plan: &Plan,
    polypack: &Path,
    resources: &Resources,
) -> Result<Scripts, StudyError> {
    resources.validate()?;
    if plan.tasks.is_empty() {
        return Err(StudyError::Slurm(format!(
            "{}: the plan has no tasks, so there is no job array to write",
            dir.display()
        )));
    }
    let dir = std::fs::canonicalize(dir).map_err(|e| io(dir, e))?;
    let polypack = std::fs::canonicalize(polypack).map_err(|e| io(polypack, e))?;
    let slurm = dir.join("slurm");
    let logs = slurm.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| io(&logs, e))?;
    let array = slurm.join("study.sbatch");
    let merge = slurm.join("merge.sbatch");
    let text = array_script(&dir, plan.tasks.len(), &polypack, resources);
    std::fs::write(&array, text).map_err(|e| io(&array, e))?;
    let text = merge_script(&dir, &polypack, resources);
    std::fs::write(&merge, text).map_err(|e| io(&merge, e))?;
    Ok(Scripts {
        dir,
        array,
        merge,
        logs,
        tasks: plan.tasks.len(),
    })
}

/// The job ids of a submitted study.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Submitted {
    pub array_job: String,
    pub merge_job: String,
}

/// Runs `sbatch --parsable ARGS SCRIPT`; returns the job id.
fn sbatch(args: &[String], script: &Path, scripts: &Scripts) -> Result<String, StudyError> {
    let output = Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .arg(script)
        .output()
        .map_err(|e| {
            StudyError::Slurm(if e.kind() == std::io::ErrorKind::NotFound {
                format!(
                    "cannot submit: the `sbatch` command was not found on PATH (--submit needs \
                     Slurm's client commands; run it on a login node of the cluster). The scripts \
                     are written, to submit by hand: `sbatch {}`, then `sbatch \
                     --dependency=afterok:ARRAY_JOB {}`",
                    scripts.array.display(),
                    scripts.merge.display()
                )
            } else {
                format!("cannot run sbatch: {e}")
            })
        })?;
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    if !output.status.success() {
        return Err(StudyError::Slurm(format!(
            "`sbatch {}{}` failed ({}): {}",
            args.iter().map(|a| format!("{a} ")).collect::<String>(),
            script.display(),
            output.status,
            stderr.trim()
        )));
    }
    // --parsable prints `JOBID` or `JOBID;CLUSTER`.
    let id = stdout
        .lines()
        .next()
        .and_then(|l| l.split(';').next())
        .map(str::trim)
        .unwrap_or("");
    if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
        return Err(StudyError::Slurm(format!(
            "sbatch {} printed no job id: {:?}",
            script.display(),
            stdout.trim()
        )));
    }
    Ok(id.to_string())
}

/// Submits the array, then the merge with `--dependency=afterok:ARRAY_JOB`.
pub fn submit(scripts: &Scripts) -> Result<Submitted, StudyError> {
    let array_job = sbatch(&[], &scripts.array, scripts)?;
    let merge_job = sbatch(
        &[format!("--dependency=afterok:{array_job}")],
        &scripts.merge,
        scripts,
    )
    .map_err(|e| {
        StudyError::Slurm(format!(
            "the task array was submitted as job {array_job}, but not the merge: {e}; submit it \
             with `sbatch --dependency=afterok:{array_job} {}`",
            scripts.merge.display()
        ))
    })?;
    Ok(Submitted {
        array_job,
        merge_job,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_limits_in_slurm_forms_are_accepted_and_others_refused() {
        for ok in [
            "30",
            "30:00",
            "01:30:00",
            "2-12",
            "2-12:30",
            "2-12:30:00",
            "INFINITE",
        ] {
            assert!(is_time_limit(ok), "{ok}");
        }
        for bad in ["", "1h", "1:2:3:4", "-1", "a-1", "1::2", "2-", "1.5"] {
            assert!(!is_time_limit(bad), "{bad}");
        }
    }

    #[test]
    fn memory_takes_one_unit_suffix() {
        for ok in ["500", "500M", "2G", "1t", "64k"] {
            assert!(is_memory(ok), "{ok}");
        }
        for bad in ["", "G", "2GB", "1.5G", "-1"] {
            assert!(!is_memory(bad), "{bad}");
        }
    }

    #[test]
    fn shell_words_survive_quotes_and_output_patterns_percents() {
        assert_eq!(shell_word("/a b/it's"), r"'/a b/it'\''s'");
        assert_eq!(
            output_pattern(Path::new("/x%y"), "task-%A_%a.out"),
            "\"/x%%y/task-%A_%a.out\""
        );
    }

    #[test]
    fn the_array_covers_every_task_and_passes_the_resources() {
        let r = Resources {
            partition: Some("short".into()),
            time: Some("00:10:00".into()),
            cpus_per_task: Some(2),
            mem: Some("1G".into()),
        };
        let s = array_script(Path::new("/s/run 1"), 12, Path::new("/bin/polypack"), &r);
        for line in [
            "#SBATCH --array=0-11\n",
            "#SBATCH --partition=short\n",
            "#SBATCH --time=00:10:00\n",
            "#SBATCH --cpus-per-task=2\n",
            "#SBATCH --mem=1G\n",
            "exec '/bin/polypack' --quiet study task '/s/run 1' --index \"$SLURM_ARRAY_TASK_ID\"\n",
        ] {
            assert!(s.contains(line), "{line} missing from\n{s}");
        }
        let m = merge_script(Path::new("/s/run 1"), Path::new("/bin/polypack"), &r);
        assert!(m.contains("exec '/bin/polypack' --quiet study merge '/s/run 1'\n"));
        assert!(m.contains("#SBATCH --kill-on-invalid-dep=yes\n"));
    }
}
