//! The users' example `tools/read_recording.py` (docs/design.md §1) reads the golden recording
//! `recordings/small_biaxial.mcap` with Python `mcap` + `mcap-protobuf-support` + numpy, and its
//! `--json` numbers are the Rust reader's: frame and particle counts, every time, the sum of all x
//! positions, per /contacts frame the count, mean |n_y| and relaxed flag, the event kinds. A copy
//! cut in the middle reads up to the cut and says so.
//!
//! Exactness: times are `log_time / 1e9` on both sides, one correctly rounded IEEE division, so
//! they compare exactly; Python prints floats with `repr` (shortest round trip), which Rust parses
//! back to the same bits. The x sum is a running sum in the same order on both sides (frames in
//! file order, particles in index order; the script uses `np.cumsum`, not the pairwise `np.sum`),
//! so it compares exactly too. mean |n_y| is numpy's pairwise mean against a plain loop here:
//! compared to 1e-12 relative.
//!
//! The interpreter is `$POLYPACK_PYTHON` or `python3`. Without the packages the test prints
//! "SKIPPED (…)" and passes, unless `POLYPACK_REQUIRE_PYTHON_MCAP` is set (`.ci/run` sets it after
//! installing them into a venv), then it fails naming what is missing.

use std::collections::HashSet;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use polypack::record::proto::{Contacts, Event, EventKind, Particles, SampleState};
use polypack::record::{Recording, sim_time, topic};

const PACKAGES: [(&str, &str); 3] = [
    ("mcap.reader", "mcap==1.6.0"),
    ("mcap_protobuf.decoder", "mcap-protobuf-support==0.6.0"),
    ("numpy", "numpy"),
];

fn golden() -> PathBuf {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/small_biaxial.mcap");
    assert!(
        path.is_file(),
        "{} is missing: regenerate it with recordings/make.sh",
        path.display()
    );
    path
}

/// The interpreter, or `None` (after a loud SKIPPED line) when it or a package is missing and
/// `POLYPACK_REQUIRE_PYTHON_MCAP` is not set.
fn python() -> Option<String> {
    let python = std::env::var("POLYPACK_PYTHON").unwrap_or_else(|_| "python3".to_owned());
    let pip = format!(
        "{python} -m pip install {}",
        PACKAGES.map(|(_, pip)| pip).join(" ")
    );
    let probe = "import importlib, sys\n\
                 for m in sys.argv[1:]:\n\
                 \x20   try: importlib.import_module(m)\n\
                 \x20   except Exception as e: print(m, '->', f'{type(e).__name__}: {e}')\n";
    let problem = match Command::new(&python)
        .args(["-c", probe])
        .args(PACKAGES.map(|(module, _)| module))
        .output()
    {
        Err(e) => format!("cannot run the interpreter {python:?} ({e}); set POLYPACK_PYTHON"),
        Ok(out) if !out.status.success() => format!(
            "{python} failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        ),
        Ok(out) => {
            let stdout = String::from_utf8_lossy(&out.stdout);
            let missing: Vec<String> = stdout
                .lines()
                .map(|line| {
                    let module = line.split(' ').next().unwrap_or(line);
                    let package = PACKAGES.iter().find(|(m, _)| *m == module).map(|p| p.1);
                    format!("{} ({line})", package.unwrap_or(module))
                })
                .collect();
            if missing.is_empty() {
                return Some(python);
            }
            format!("{python} lacks {}", missing.join(", "))
        }
    };
    assert!(
        std::env::var_os("POLYPACK_REQUIRE_PYTHON_MCAP").is_none(),
        "POLYPACK_REQUIRE_PYTHON_MCAP is set but {problem}; install with: {pip}"
    );
    // Straight to stderr, not eprintln!: the test harness swallows a passing test's eprintln!.
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED (tools/read_recording.py not tested: {problem}; install with: {pip}; \
         set POLYPACK_REQUIRE_PYTHON_MCAP=1 to make this fatal)"
    );
    None
}

/// Runs the script with `--json` and parses what it prints.
fn read_with_python(python: &str, path: &Path) -> Json {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/read_recording.py");
    let out = Command::new(python)
        .arg(&script)
        .arg(path)
        .arg("--json")
        .output()
        .expect("python runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{} failed:\n{stdout}\n{}",
        script.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    Json::parse(&stdout).unwrap_or_else(|e| panic!("the script's JSON: {e}\n{stdout}"))
}

/// The numbers the script reports, computed with polypack's own reader.
struct Expected {
    times: Vec<f64>,
    particles: usize,
    x_sum: f64,
    /// Per /contacts frame: time, relaxed, count, mean |n_y|.
    contacts: Vec<(f64, bool, usize, Option<f64>)>,
    events: Vec<&'static str>,
    /// Per /gaps message: topic, frames, first and last step.
    gaps: Vec<(String, u64, u64, u64)>,
}

fn read_with_rust(path: &Path) -> Expected {
    let rec = Recording::open(path).expect("the Rust reader opens it");
    let mut times = Vec::new();
    let mut particles = None;
    let mut x_sum = 0.0;
    for item in rec.messages::<Particles>(topic::PARTICLES) {
        let (log_time, p) = item.expect("a /particles message");
        times.push(sim_time(log_time));
        assert_eq!(
            *particles.get_or_insert(p.x.len()),
            p.x.len(),
            "particle count"
        );
        // The running sum the script's np.cumsum makes: frame by frame, particle by particle.
        for x in &p.x {
            x_sum += x;
        }
    }
    let mut relaxed = HashSet::new();
    for item in rec.messages::<SampleState>(topic::STATE) {
        let (log_time, s) = item.expect("a /state message");
        if s.relaxed {
            relaxed.insert(log_time);
        }
    }
    let mut contacts = Vec::new();
    for item in rec.messages::<Contacts>(topic::CONTACTS) {
        let (log_time, c) = item.expect("a /contacts message");
        assert_eq!(c.nx.len(), c.ny.len());
        let n = c.ny.len();
        let mean = (n > 0).then(|| c.ny.iter().map(|ny| ny.abs()).sum::<f64>() / n as f64);
        contacts.push((sim_time(log_time), relaxed.contains(&log_time), n, mean));
    }
    let events = rec
        .messages::<Event>(topic::EVENTS)
        .map(|item| {
            let (_, e) = item.expect("an /events message");
            EventKind::try_from(e.kind)
                .expect("a known kind")
                .as_str_name()
        })
        .collect();
    let gaps = rec
        .gaps()
        .expect("the /gaps messages")
        .into_iter()
        .map(|(_, g)| (g.topic, g.frames, g.first_step, g.last_step))
        .collect();
    Expected {
        times,
        particles: particles.unwrap_or(0),
        x_sum,
        contacts,
        events,
        gaps,
    }
}

fn check(py: &Json, want: &Expected) {
    assert_eq!(py["particle_frames"].num() as usize, want.times.len());
    assert_eq!(py["particles"].num() as usize, want.particles);
    let times: Vec<f64> = py["times"].arr().iter().map(Json::num).collect();
    assert_eq!(times, want.times, "times, exactly");
    assert_eq!(
        py["x_sum"].num(),
        want.x_sum,
        "x sum, exactly (same order of additions)"
    );
    let contacts = py["contacts"].arr();
    assert_eq!(contacts.len(), want.contacts.len(), "/contacts frames");
    for (c, &(time, relaxed, count, mean)) in contacts.iter().zip(&want.contacts) {
        assert_eq!(c["time"].num(), time, "contacts time");
        assert_eq!(c["relaxed"], Json::Bool(relaxed), "relaxed at t = {time}");
        assert_eq!(c["count"].num() as usize, count, "contacts at t = {time}");
        match (&c["mean_abs_ny"], mean) {
            (Json::Null, None) => {}
            (got, Some(mean)) => {
                let got = got.num();
                assert!(
                    (got - mean).abs() <= 1e-12 * mean.abs(),
                    "mean |n_y| at t = {time}: python {got:?}, rust {mean:?}"
                );
            }
            (got, None) => panic!("mean |n_y| of no contacts: {got:?}"),
        }
    }
    let events: Vec<&str> = py["events"].arr().iter().map(Json::str).collect();
    assert_eq!(events, want.events, "event kinds in order");
    let gaps: Vec<(String, u64, u64, u64)> = py["gaps"]
        .arr()
        .iter()
        .map(|g| {
            (
                g["topic"].str().to_owned(),
                g["frames"].num() as u64,
                g["first_step"].num() as u64,
                g["last_step"].num() as u64,
            )
        })
        .collect();
    assert_eq!(gaps, want.gaps, "gaps");
}

#[test]
#[ignore = "needs Python with mcap==1.6.0, mcap-protobuf-support==0.6.0 and numpy; .ci/run runs it"]
fn python_example_reads_the_golden_recording() {
    let Some(python) = python() else { return };
    let path = golden();
    let want = read_with_rust(&path);
    // The golden run has every topic: a check of nothing would pass vacuously.
    assert!(
        want.times.len() > 1 && want.particles > 0,
        "particles recorded"
    );
    assert!(
        want.contacts.iter().any(|c| c.1),
        "a relaxed /contacts frame"
    );
    assert!(!want.events.is_empty(), "events recorded");

    let py = read_with_python(&python, &path);
    assert_eq!(py["complete"], Json::Bool(true), "{py:?}");
    assert_eq!(py["stopped"], Json::Null);
    check(&py, &want);
}

#[test]
#[ignore = "needs Python with mcap==1.6.0, mcap-protobuf-support==0.6.0 and numpy; .ci/run runs it"]
fn python_example_reads_a_truncated_recording_up_to_the_cut() {
    let Some(python) = python() else { return };
    let bytes = std::fs::read(golden()).expect("read the golden recording");
    let dir = tempfile::tempdir().expect("temp dir");
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write the cut copy");

    // Both readers recover the complete chunks before the cut, and nothing after it.
    let rec = Recording::open(&cut).expect("the Rust reader opens a cut file");
    assert!(rec.truncation().is_some(), "a cut file is truncated");
    let want = read_with_rust(&cut);
    let full = read_with_rust(&golden());
    assert!(
        !want.times.is_empty() && want.times.len() < full.times.len(),
        "the cut keeps some frames and loses some: {} of {}",
        want.times.len(),
        full.times.len()
    );

    let py = read_with_python(&python, &cut);
    assert_eq!(py["complete"], Json::Bool(false), "{py:?}");
    assert!(!py["stopped"].str().is_empty(), "says why it stopped");
    assert_eq!(py["last_time"].num(), *want.times.last().unwrap());
    check(&py, &want);
}

#[test]
#[ignore = "needs Python with mcap==1.6.0, mcap-protobuf-support==0.6.0 and numpy; .ci/run runs it"]
fn python_example_reports_the_gaps() {
    use polypack::record::synthetic::{Synthetic, write_run};
    use polypack::record::{Recorder, RecordingInfo, WriterOptions};
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("gaps.mcap");
    let info = RecordingInfo::default();
    let mut recorder = Recorder::create(&path, &info, WriterOptions::default()).expect("create");
    // A synthetic run ends with a gap message, as a recorder that dropped frames writes it.
    write_run(&mut recorder, &mut Synthetic::new(3, 3, 8), 3, 2).expect("log");
    recorder.finish().expect("finish");
    let want = read_with_rust(&path);
    assert_eq!(want.gaps.len(), 1, "the synthetic gap");
    check(&read_with_python(&python, &path), &want);
}

/// Just enough JSON for what `json.dumps` prints.
#[derive(Debug, Clone, PartialEq)]
enum Json {
    Null,
    Bool(bool),
    Num(f64),
    Str(String),
    Arr(Vec<Json>),
    Obj(Vec<(String, Json)>),
}

impl std::ops::Index<&str> for Json {
    type Output = Json;
    fn index(&self, key: &str) -> &Json {
        let Json::Obj(entries) = self else {
            panic!("not an object: {self:?}")
        };
        entries
            .iter()
            .find_map(|(k, v)| (k == key).then_some(v))
            .unwrap_or_else(|| panic!("no key {key:?} in the script's JSON"))
    }
}

impl Json {
    fn num(&self) -> f64 {
        match self {
            Json::Num(x) => *x,
            other => panic!("not a number: {other:?}"),
        }
    }

    fn str(&self) -> &str {
        match self {
            Json::Str(s) => s,
            other => panic!("not a string: {other:?}"),
        }
    }

    fn arr(&self) -> &[Json] {
        match self {
            Json::Arr(items) => items,
            other => panic!("not an array: {other:?}"),
        }
    }

    fn parse(text: &str) -> Result<Json, String> {
        let mut p = Parser {
            s: text.trim().as_bytes(),
            at: 0,
        };
        let value = p.value()?;
        match p.at == p.s.len() {
            true => Ok(value),
            false => Err(format!("trailing text at byte {}", p.at)),
        }
    }
}

struct Parser<'a> {
    s: &'a [u8],
    at: usize,
}

impl Parser<'_> {
    fn skip_ws(&mut self) {
        while self.s.get(self.at).is_some_and(u8::is_ascii_whitespace) {
            self.at += 1;
        }
    }

    fn eat(&mut self, c: u8) -> bool {
        self.skip_ws();
        let hit = self.s.get(self.at) == Some(&c);
        self.at += usize::from(hit);
        hit
    }

    fn expect(&mut self, c: u8) -> Result<(), String> {
        match self.eat(c) {
            true => Ok(()),
            false => Err(format!("expected {:?} at byte {}", c as char, self.at)),
        }
    }

    fn value(&mut self) -> Result<Json, String> {
        self.skip_ws();
        let rest = &self.s[self.at..];
        for (word, value) in [
            ("null", Json::Null),
            ("true", Json::Bool(true)),
            ("false", Json::Bool(false)),
        ] {
            if rest.starts_with(word.as_bytes()) {
                self.at += word.len();
                return Ok(value);
            }
        }
        match rest.first() {
            Some(b'"') => self.string().map(Json::Str),
            Some(b'[') => {
                self.at += 1;
                let mut items = Vec::new();
                if !self.eat(b']') {
                    loop {
                        items.push(self.value()?);
                        if self.eat(b']') {
                            break;
                        }
                        self.expect(b',')?;
                    }
                }
                Ok(Json::Arr(items))
            }
            Some(b'{') => {
                self.at += 1;
                let mut entries = Vec::new();
                if !self.eat(b'}') {
                    loop {
                        self.skip_ws();
                        let key = self.string()?;
                        self.expect(b':')?;
                        entries.push((key, self.value()?));
                        if self.eat(b'}') {
                            break;
                        }
                        self.expect(b',')?;
                    }
                }
                Ok(Json::Obj(entries))
            }
            _ => {
                let len = rest
                    .iter()
                    .take_while(|c| c.is_ascii_digit() || b"+-.eE".contains(c))
                    .count();
                let text = std::str::from_utf8(&rest[..len]).expect("ASCII");
                self.at += len;
                // Rust's parse is correctly rounded: Python's repr comes back bit for bit.
                text.parse()
                    .map(Json::Num)
                    .map_err(|e| format!("bad number {text:?} at byte {}: {e}", self.at))
            }
        }
    }

    fn string(&mut self) -> Result<String, String> {
        self.expect(b'"')?;
        let mut units = Vec::new(); // UTF-16, as \u escapes come
        let mut out = String::new();
        loop {
            let Some(&c) = self.s.get(self.at) else {
                return Err("unterminated string".to_owned());
            };
            self.at += 1;
            if c != b'\\' && !units.is_empty() {
                out.push_str(&String::from_utf16_lossy(&units));
                units.clear();
            }
            match c {
                b'"' => return Ok(out),
                b'\\' => {
                    let e = *self.s.get(self.at).ok_or("unterminated escape")?;
                    self.at += 1;
                    if e == b'u' {
                        let hex = self.s.get(self.at..self.at + 4).ok_or("short \\u")?;
                        let hex = std::str::from_utf8(hex).map_err(|e| e.to_string())?;
                        units.push(u16::from_str_radix(hex, 16).map_err(|e| e.to_string())?);
                        self.at += 4;
                        continue;
                    }
                    out.push_str(&String::from_utf16_lossy(&units));
                    units.clear();
                    out.push(match e {
                        b'n' => '\n',
                        b't' => '\t',
                        b'r' => '\r',
                        b'b' => '\u{8}',
                        b'f' => '\u{c}',
                        other => other as char, // \" \\ \/
                    });
                }
                _ => {
                    // Raw UTF-8 (json.dumps escapes non-ASCII by default, but be lenient).
                    let start = self.at - 1;
                    let mut end = self.at;
                    while end < self.s.len() && (self.s[end] & 0xC0) == 0x80 {
                        end += 1;
                    }
                    out.push_str(&String::from_utf8_lossy(&self.s[start..end]));
                    self.at = end;
                }
            }
        }
    }
}
