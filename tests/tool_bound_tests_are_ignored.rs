//! Every test that needs a tool beyond cargo (the Python MCAP reader, Node.js, the Rerun viewer,
//! Slurm) is `#[ignore = "needs …"]`, so that on a fresh clone the README's test command counts
//! it as not run instead of passing it after a SKIPPED line nobody sees; `.ci/run` installs the
//! tools and runs them with `--include-ignored`.

use std::path::Path;

/// The calls by which a test looks for its tool.
const PROBES: [&str; 4] = ["python()", "node()", "rerun()", "slurm_unavailable()"];

/// `(file, test name, its attributes, its body)` of every `#[test]` function of a test file.
fn tests_of(path: &Path) -> Vec<(String, String, String, String)> {
    let text = std::fs::read_to_string(path).expect("a readable test file");
    let file = path.file_name().unwrap().to_string_lossy().into_owned();
    let mut out = Vec::new();
    for part in text.split("#[test]\n").skip(1) {
        let Some(fn_at) = part.find("fn ") else {
            continue;
        };
        let attributes = part[..fn_at].to_string();
        let rest = &part[fn_at + 3..];
        let name: String = rest
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        // The body ends at the first line that closes a top-level item.
        let body = rest
            .find("\n}\n")
            .map_or(rest, |end| &rest[..end])
            .to_string();
        out.push((file.clone(), name, attributes, body));
    }
    out
}

#[test]
fn tests_that_need_a_tool_are_marked_as_not_run_without_it() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("tests/")
        .map(|e| e.expect("an entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "rs"))
        .collect();
    files.sort();
    let mut bound = 0;
    let mut unmarked = Vec::new();
    for path in files {
        for (file, name, attributes, body) in tests_of(&path) {
            if PROBES.iter().any(|p| body.contains(p)) {
                bound += 1;
                if !attributes.contains("#[ignore = \"needs ") {
                    unmarked.push(format!("{file}: {name}"));
                }
            }
        }
    }
    // 3 Python reader, 3 tools/read_recording.py, 1 TypeScript reader, 5 viewer, 1 Slurm.
    assert!(
        bound >= 13,
        "only {bound} tool-bound tests found: is the scan broken?"
    );
    assert!(
        unmarked.is_empty(),
        "tests that need a tool but would pass silently without it (add \
         #[ignore = \"needs …; .ci/run runs it\"]): {unmarked:?}"
    );
}
