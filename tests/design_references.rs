//! Every "docs/design.md §n" the code and the docs cite names a section that docs/design.md has,
//! so a reader who follows a reference from a fresh clone finds it.

use std::path::Path;

fn sources(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, out);
        } else if matches!(
            path.extension().and_then(|e| e.to_str()),
            Some("rs" | "md" | "toml" | "py")
        ) {
            out.push(path);
        }
    }
}

#[test]
fn every_design_reference_names_a_section_of_docs_design_md() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let design = std::fs::read_to_string(root.join("docs/design.md")).expect("docs/design.md");
    let sections: Vec<String> = design
        .lines()
        .filter_map(|l| l.strip_prefix("## "))
        .filter_map(|h| h.split('.').next())
        .map(str::to_owned)
        .collect();
    assert!(sections.len() >= 6, "sections found: {sections:?}");

    let mut files = vec![root.join("README.md"), root.join("Cargo.toml")];
    for dir in ["src", "tests", "docs", "benches", "tools", "python"] {
        if root.join(dir).is_dir() {
            sources(&root.join(dir), &mut files);
        }
    }
    let mut references = 0;
    let mut dangling = Vec::new();
    for file in &files {
        if file.file_name() == Some("design_references.rs".as_ref()) {
            continue; // this test spells the patterns it looks for
        }
        let text = std::fs::read_to_string(file).unwrap_or_default();
        for (at, _) in text.match_indices("docs/design.md §") {
            let rest = &text[at + "docs/design.md §".len()..];
            let number: String = rest.chars().take_while(char::is_ascii_digit).collect();
            references += 1;
            if !sections.contains(&number) {
                dangling.push(format!("{}: §{number}", file.display()));
            }
        }
        // The old name, a file outside the repository.
        if text.contains("DESIGN.md §") || text.contains("DESIGN §") {
            dangling.push(format!("{}: cites DESIGN.md", file.display()));
        }
    }
    assert!(references >= 20, "only {references} references found");
    assert!(dangling.is_empty(), "dangling references: {dangling:#?}");
}
