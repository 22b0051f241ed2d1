//! Helpers shared by the viewer tests: the golden recordings and where a file's chunks are.

use std::ops::Range;
use std::path::{Path, PathBuf};

/// Every recordings/*.mcap, sorted.
pub fn golden() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("recordings/")
        .map(|e| e.expect("a directory entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    paths.sort();
    assert!(
        !paths.is_empty(),
        "no golden recording in {}",
        dir.display()
    );
    paths
}

/// Byte ranges of the chunk records of an MCAP file (record = opcode, u64 length, body), up to
/// the data end.
pub fn chunks(bytes: &[u8]) -> Vec<Range<usize>> {
    const CHUNK: u8 = 0x06;
    const DATA_END: u8 = 0x0f;
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().expect("8 bytes")) as usize;
        match bytes[at] {
            CHUNK => out.push(at..at + 9 + len),
            DATA_END => break,
            _ => {}
        }
        at += 9 + len;
    }
    out
}
