//! What recording costs a whole run: wall time of `polypack run` with the recording off, with
//! the default policy, and with every topic every step, on the bundled scene (10 × 10, 51 401
//! steps) and on a 32 × 32 sample (two 0.1 t0 ramps, 5001 steps), with 1 and 2 threads
//! (`RAYON_NUM_THREADS`), and every step through the page cache (`direct_io = false`) with 2
//! threads; then every step with each chunk compression on the bundled scene. Each line: wall
//! time (least and median of the repeats), CPU time (user + system, median), the machine's CPU
//! time over the run (Linux, `/proc/stat`: it counts the kernel's write-back threads, and any
//! other job), peak resident memory (largest), file size and MB per t0 of simulated time. The
//! numbers in docs/recording.md come from here.
//!
//! `cargo bench --bench recording` (about 10 minutes on 2 idle cores). Environment:
//! `POLYPACK_BENCH_REPEAT` (runs per line, default 1), `POLYPACK_BENCH_DIR` (where the
//! recordings go, default the temp directory; they are deleted after each line),
//! `POLYPACK_BENCH_ONLY` (a substring: only the lines whose label contains it),
//! `POLYPACK_BENCH_NO_COMPRESSION` (set: leave out the lines per compression, keeping the 12
//! of off, default and every step), `POLYPACK_BENCH_BASELINE` (the path of another build's
//! `polypack`, such as main's: it runs the bundled scene with 2 threads off and every step too,
//! in the same rounds, so that a loaded machine slows both alike).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const EVERY_STEP: &str = "particles = \"every step\"\ncontacts = \"every step\"\n\
                          membrane = \"every step\"\nstate = \"every step\"\n";

const BIG: &str = r#"
[sample]
nx = 32
ny = 32
seed = 3

[[stages]]
name = "isotropic compression"
kind = "isotropic"
pressure = 0.5
ramp_time = 0.1
relax = false

[[stages]]
name = "axial loading"
kind = "axial"
sigma1 = 1.5
ramp_time = 0.1
relax = false
"#;

/// The bundled scene without its `[output]` table (the bench chooses where the file goes).
fn bundled() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/biaxial.toml");
    let text = std::fs::read_to_string(path).expect("scenes/biaxial.toml");
    match text.find("[output]") {
        Some(at) => text[..at].to_owned(),
        None => text,
    }
}

struct Line {
    label: String,
    /// The `polypack` that runs.
    binary: PathBuf,
    scene: String,
    threads: &'static str,
    /// Write a recording (`--out`); without it nothing is recorded.
    record: bool,
}

struct Measured {
    wall: f64,
    cpu: Option<f64>,
    /// Busy CPU seconds of the whole machine during the run.
    machine_cpu: Option<f64>,
    /// Peak resident memory, MiB.
    rss: Option<f64>,
    file_bytes: u64,
    sim_time: f64,
}

fn run(line: &Line, dir: &Path) -> Measured {
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, &line.scene).expect("write the scene");
    let out = dir.join("out");
    let _ = std::fs::remove_dir_all(&out);
    // /usr/bin/time reports the CPU time and the peak resident set of the run; without it only
    // the wall time is known.
    let timed = Path::new("/usr/bin/time").exists();
    let mut command = if timed {
        let mut c = Command::new("/usr/bin/time");
        c.args(["-f", "CPU %U %S %M"]).arg(&line.binary);
        c
    } else {
        Command::new(&line.binary)
    };
    command
        .args(["--quiet", "run"])
        .arg(&scene)
        .env("RAYON_NUM_THREADS", line.threads);
    if line.record {
        command.arg("--out").arg(&out);
    }
    let busy_before = machine_busy();
    let started = Instant::now();
    let output = command.output().expect("polypack runs");
    let wall = started.elapsed().as_secs_f64();
    // What the kernel still writes back after the run counts too: `sync` waits for it.
    let _ = Command::new("sync").status();
    let machine_cpu = busy_before.zip(machine_busy()).map(|(a, b)| b - a);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{}: {stderr}", line.label);
    let (cpu, rss) = stderr
        .lines()
        .find_map(|l| {
            let f: Vec<f64> = l
                .strip_prefix("CPU ")?
                .split_whitespace()
                .map(|x| x.parse().ok())
                .collect::<Option<_>>()?;
            // User and system seconds, and the peak resident set in KiB.
            Some((Some(f[0] + f[1]), f.get(2).map(|k| k / 1024.0)))
        })
        .unwrap_or((None, None));
    let stdout = String::from_utf8_lossy(&output.stdout);
    let steps_line = stdout
        .lines()
        .find(|l| l.contains(" steps in "))
        .unwrap_or("");
    let mut measured = Measured {
        wall,
        cpu,
        machine_cpu,
        rss,
        file_bytes: 0,
        sim_time: 0.0,
    };
    let path = out.join("run.mcap");
    if let Ok(meta) = std::fs::metadata(&path) {
        measured.file_bytes = meta.len();
        let rec = polypack::record::Recording::open(&path).expect("the recording");
        if let Some((a, b)) = rec.statistics().and_then(|s| s.time_span) {
            measured.sim_time = polypack::record::sim_time(b - a);
        }
    }
    let _ = std::fs::remove_dir_all(&out);
    if steps_line.is_empty() {
        eprintln!("{}: no summary line", line.label);
    }
    measured
}

/// Busy CPU seconds of the machine since boot (user, nice, system, irq and softirq of the
/// `cpu` line of `/proc/stat`, in the kernel's 100 Hz ticks).
fn machine_busy() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    let ticks: Vec<f64> = stat
        .lines()
        .next()?
        .split_whitespace()
        .skip(1)
        .map(|x| x.parse().ok())
        .collect::<Option<_>>()?;
    Some(
        [0, 1, 2, 5, 6]
            .iter()
            .map(|&i| ticks.get(i).copied().unwrap_or(0.0))
            .sum::<f64>()
            / 100.0,
    )
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

fn main() {
    // `cargo bench` passes `--bench`; a filter argument is not supported (use the variable).
    let repeat: usize = std::env::var("POLYPACK_BENCH_REPEAT")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(1)
        .max(1);
    let only = std::env::var("POLYPACK_BENCH_ONLY").unwrap_or_default();
    let base_dir: PathBuf = std::env::var_os("POLYPACK_BENCH_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(std::env::temp_dir);
    let dir = tempfile::tempdir_in(base_dir).expect("a bench directory");

    let polypack = PathBuf::from(env!("CARGO_BIN_EXE_polypack"));
    let compressions = std::env::var_os("POLYPACK_BENCH_NO_COMPRESSION").is_none();
    let mut lines = Vec::new();
    if let Some(baseline) = std::env::var_os("POLYPACK_BENCH_BASELINE") {
        for (what, scene, record) in [
            ("recording off", bundled(), false),
            (
                "every step",
                format!("{}\n[recording]\n{EVERY_STEP}", bundled()),
                true,
            ),
        ] {
            lines.push(Line {
                binary: PathBuf::from(&baseline),
                label: format!("baseline: bundled 10×10, 2 thread(s), {what}"),
                scene,
                threads: "2",
                record,
            });
        }
    }
    for (name, scene) in [("bundled 10×10", bundled()), ("32×32", BIG.to_owned())] {
        for threads in ["1", "2"] {
            lines.push(Line {
                binary: polypack.clone(),
                label: format!("{name}, {threads} thread(s), recording off"),
                scene: scene.clone(),
                threads,
                record: false,
            });
            lines.push(Line {
                binary: polypack.clone(),
                label: format!("{name}, {threads} thread(s), default policy"),
                scene: scene.clone(),
                threads,
                record: true,
            });
            lines.push(Line {
                binary: polypack.clone(),
                label: format!("{name}, {threads} thread(s), every step"),
                scene: format!("{scene}\n[recording]\n{EVERY_STEP}"),
                threads,
                record: true,
            });
        }
        lines.push(Line {
            binary: polypack.clone(),
            label: format!("{name}, 2 thread(s), every step, through the page cache"),
            scene: format!("{scene}\n[recording]\n{EVERY_STEP}direct_io = false\n"),
            threads: "2",
            record: true,
        });
    }
    for compression in [
        "none", "lz4", "zstd -5", "zstd -1", "zstd 1", "zstd 3", "zstd 9", "zstd 19",
    ]
    .into_iter()
    .filter(|_| compressions)
    {
        lines.push(Line {
            binary: polypack.clone(),
            label: format!("bundled 10×10, 2 thread(s), default policy, {compression}"),
            scene: format!(
                "{}\n[recording]\ncompression = \"{compression}\"\n",
                bundled()
            ),
            threads: "2",
            record: true,
        });
    }
    for compression in [
        "none", "lz4", "zstd -5", "zstd -3", "zstd -1", "zstd 1", "zstd 3", "zstd 6",
    ]
    .into_iter()
    .filter(|_| compressions)
    {
        lines.push(Line {
            binary: polypack.clone(),
            label: format!("bundled 10×10, 2 thread(s), every step, {compression}"),
            scene: format!(
                "{}\n[recording]\n{EVERY_STEP}compression = \"{compression}\"\n",
                bundled()
            ),
            threads: "2",
            record: true,
        });
    }

    let load = || std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!("load average before: {}", load().trim());
    let lines: Vec<&Line> = lines.iter().filter(|l| l.label.contains(&only)).collect();
    // The repeats go round all lines in turn, so that a machine busy for a while slows every
    // line a little rather than one line a lot.
    let mut runs: Vec<Vec<Measured>> = lines.iter().map(|_| Vec::new()).collect();
    for _ in 0..repeat {
        for (line, runs) in lines.iter().zip(&mut runs) {
            runs.push(run(line, dir.path()));
        }
    }
    println!(
        "| run | wall s, min | wall s, median | CPU s, median | machine CPU s, median | peak memory MiB | file MB | MB per t0 |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    for (line, runs) in lines.iter().zip(&runs) {
        let walls: Vec<f64> = runs.iter().map(|m| m.wall).collect();
        let min = walls.iter().copied().fold(f64::INFINITY, f64::min);
        let wall = median(walls);
        let cpu = runs
            .iter()
            .map(|m| m.cpu)
            .collect::<Option<Vec<f64>>>()
            .map(median);
        let machine_cpu = runs
            .iter()
            .map(|m| m.machine_cpu)
            .collect::<Option<Vec<f64>>>()
            .map(median);
        let rss = runs
            .iter()
            .map(|m| m.rss)
            .collect::<Option<Vec<f64>>>()
            .map(|r| r.into_iter().fold(0.0, f64::max));
        let last = runs.last().expect("one run at least");
        let mb = last.file_bytes as f64 / 1e6;
        println!(
            "| {} | {min:.2} | {wall:.2} | {} | {} | {} | {} | {} |",
            line.label,
            cpu.map_or("?".to_owned(), |c| format!("{c:.2}")),
            machine_cpu.map_or("?".to_owned(), |c| format!("{c:.2}")),
            rss.map_or("?".to_owned(), |r| format!("{r:.0}")),
            if line.record {
                format!("{mb:.1}")
            } else {
                "-".to_owned()
            },
            if last.sim_time > 0.0 {
                format!("{:.1}", mb / last.sim_time)
            } else {
                "-".to_owned()
            },
        );
    }
    println!("load average after: {}", load().trim());
}
