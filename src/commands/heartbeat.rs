//! Progress for logs. When stderr is not a terminal (a Slurm log, a pipe, `2> run.log`) the
//! spinners draw nothing, so a long command would be silent until it ends. There, a heartbeat
//! thread prints the command's latest progress as one plain line at a steady interval:
//!
//! ```text
//! [  30 s] stage 1/2 isotropic compression (relaxing): t = 0.7412 t0, step 18530, 9120 steps/s
//! ```
//!
//! The interval is 30 s, or `POLYPACK_PROGRESS_INTERVAL` seconds.

use std::io::IsTerminal;
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use polypack::protocol::Progress;

/// The environment variable that sets the interval, in seconds.
pub const INTERVAL_VAR: &str = "POLYPACK_PROGRESS_INTERVAL";
const DEFAULT_INTERVAL: Duration = Duration::from_secs(30);

/// Prints the latest line given to [`set`](Self::set) every interval, while it lives. Inert
/// (prints nothing, starts no thread) when quiet or when stderr is a terminal.
pub struct Heartbeat {
    line: Arc<Mutex<String>>,
    stop: Option<mpsc::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl Heartbeat {
    /// A heartbeat for this process's stderr.
    pub fn start(quiet: bool) -> Heartbeat {
        let line = Arc::new(Mutex::new(String::new()));
        if quiet || std::io::stderr().is_terminal() {
            return Heartbeat {
                line,
                stop: None,
                thread: None,
            };
        }
        let every = interval();
        let (stop, stopped) = mpsc::channel::<()>();
        let shared = Arc::clone(&line);
        let started = Instant::now();
        let thread = std::thread::spawn(move || {
            while let Err(RecvTimeoutError::Timeout) = stopped.recv_timeout(every) {
                let text = shared.lock().map(|l| l.clone()).unwrap_or_default();
                if !text.is_empty() {
                    eprintln!("[{:>4.0} s] {text}", started.elapsed().as_secs_f64());
                }
            }
        });
        Heartbeat {
            line,
            stop: Some(stop),
            thread: Some(thread),
        }
    }

    /// What the next lines say.
    pub fn set(&self, text: String) {
        if self.thread.is_some()
            && let Ok(mut line) = self.line.lock()
        {
            *line = text;
        }
    }
}

impl Drop for Heartbeat {
    fn drop(&mut self) {
        drop(self.stop.take());
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// A run's progress as the lines say it: stage, phase, simulated time, step, steps/s.
pub fn describe(p: &Progress<'_>) -> String {
    format!(
        "stage {}/{} {} ({}): t = {:.4} t0, step {}, {:.0} steps/s",
        p.index + 1,
        p.stages,
        p.stage.name,
        p.phase,
        p.time,
        p.steps,
        p.steps_per_second
    )
}

/// The interval from [`INTERVAL_VAR`]; a value that is not a positive number of seconds is
/// reported once and the default used.
fn interval() -> Duration {
    let Some(raw) = std::env::var_os(INTERVAL_VAR) else {
        return DEFAULT_INTERVAL;
    };
    let text = raw.to_string_lossy();
    match text.trim().parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 && s < 1e9 => Duration::from_secs_f64(s),
        _ => {
            eprintln!(
                "warning: {INTERVAL_VAR} = {text:?} is not a number of seconds > 0; progress \
                 lines every {} s",
                DEFAULT_INTERVAL.as_secs()
            );
            DEFAULT_INTERVAL
        }
    }
}
