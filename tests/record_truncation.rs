//! A recording cut at any byte (crash, `kill -9`, full disk) still yields every message of every
//! complete chunk before the cut, reports the truncation, and never panics or loops; a damaged
//! byte inside a chunk's data is an error that names the chunk's byte offset.
//!
//! The chunk boundaries and per-chunk message counts come from the `mcap` crate's own reader,
//! independently of polypack's.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use polypack::record::synthetic::{Synthetic, write_run};
use polypack::record::{
    Compression, FrameAt, RecordError, Recorder, Recording, RecordingInfo, WriterOptions, topic,
};

const STAGES: u32 = 50;

struct Fixture {
    _dir: tempfile::TempDir,
    dir: PathBuf,
    bytes: Vec<u8>,
    /// Every message in file order.
    frames: Vec<FrameAt>,
    /// (start, end, messages) of every chunk, in file order.
    chunks: Vec<(u64, u64, usize)>,
    /// Offset of the compressed data of each chunk and its length.
    chunk_data: Vec<(u64, u64)>,
}

fn topics() -> Vec<&'static str> {
    topic::ALL.iter().map(|(t, _)| *t).collect()
}

fn fixture() -> Fixture {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("full.mcap");
    let info = RecordingInfo {
        scene_name: "cut.toml".to_owned(),
        scene_toml: "[sample]\nnx = 4\n".to_owned(),
        resolved_config: "nx = 4".to_owned(),
        seed: 3,
        extra: BTreeMap::new(),
    };
    // zstd chunks, as the default was when this test was written: a flip inside one is caught by
    // the decompressor or the CRC (uncompressed chunks only by the CRC).
    let options = WriterOptions {
        compression: Compression::Zstd { level: -3 },
        ..WriterOptions::default()
    };
    let mut recorder = Recorder::create(&path, &info, options).expect("create");
    write_run(&mut recorder, &mut Synthetic::new(4, 3, 9), STAGES, 2).expect("log");
    recorder.finish().expect("finish");
    let bytes = std::fs::read(&path).expect("read back");

    let rec = Recording::open(&path).expect("open");
    let frames: Vec<FrameAt> = rec
        .frames(&topics())
        .collect::<Result<_, _>>()
        .expect("the full file reads");

    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("a summary section");
    let mut chunks = Vec::new();
    let mut chunk_data = Vec::new();
    for index in &summary.chunk_indexes {
        let messages = summary.stream_chunk(&bytes, index).expect("chunk").count();
        chunks.push((
            index.chunk_start_offset,
            index.chunk_start_offset + index.chunk_length,
            messages,
        ));
        chunk_data.push((
            index.compressed_data_offset().expect("offset"),
            index.compressed_size,
        ));
    }
    assert!(chunks.len() >= STAGES as usize, "{} chunks", chunks.len());
    assert_eq!(chunks.iter().map(|c| c.2).sum::<usize>(), frames.len());
    Fixture {
        dir: dir.path().to_owned(),
        _dir: dir,
        bytes,
        frames,
        chunks,
        chunk_data,
    }
}

impl Fixture {
    fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let path = self.dir.join(name);
        std::fs::write(&path, bytes).expect("write the cut copy");
        path
    }

    /// Messages in the chunks that end at or before `cut`.
    fn complete_before(&self, cut: u64) -> usize {
        self.chunks.iter().filter(|c| c.1 <= cut).map(|c| c.2).sum()
    }

    /// End of the last chunk that ends at or before `cut`.
    fn last_chunk_end(&self, cut: u64) -> u64 {
        self.chunks
            .iter()
            .map(|c| c.1)
            .filter(|&end| end <= cut)
            .max()
            .unwrap_or(0)
    }

    fn check_cut(&self, cut: usize) {
        let path = self.write("cut.mcap", &self.bytes[..cut]);
        let total = self.bytes.len();
        match Recording::open(&path) {
            Err(err) => {
                assert!(cut < 8, "cut at {cut}: open failed: {err}");
                assert!(
                    matches!(
                        err,
                        RecordError::Empty { .. } | RecordError::TooShort { .. }
                    ),
                    "cut at {cut}: {err}"
                );
            }
            Ok(rec) => {
                let read: Vec<FrameAt> = rec
                    .frames(&topics())
                    .collect::<Result<_, _>>()
                    .unwrap_or_else(|e| panic!("cut at {cut}: {e}"));
                let want = self.complete_before(cut as u64);
                // Everything before the cut, in order, and nothing made up. The summary after
                // the data section is not needed for that: a cut inside it loses no message.
                assert!(read.len() >= want, "cut at {cut}: {} of {want}", read.len());
                assert!(
                    read[..] == self.frames[..read.len()],
                    "cut at {cut}: not a prefix"
                );
                if cut == total {
                    assert_eq!(rec.truncation(), None);
                    assert_eq!(read.len(), self.frames.len());
                } else {
                    let t = rec
                        .truncation()
                        .unwrap_or_else(|| panic!("cut at {cut}: no truncation report"));
                    assert_eq!(t.total_bytes, cut as u64);
                    assert_eq!(t.lost_bytes, t.total_bytes - t.valid_bytes);
                    assert!(t.valid_bytes <= cut as u64);
                    assert!(
                        t.valid_bytes >= self.last_chunk_end(cut as u64),
                        "cut at {cut}: valid up to {} but a chunk ends at {}",
                        t.valid_bytes,
                        self.last_chunk_end(cut as u64)
                    );
                    if cut as u64 <= self.chunks.last().expect("chunks").1 {
                        assert_eq!(read.len(), want, "cut at {cut}");
                    }
                }
                let scan = rec.scan().expect("scan");
                assert!(scan.damage.is_empty(), "cut at {cut}: {:?}", scan.damage);
                assert_eq!(
                    scan.statistics.messages as usize,
                    read.len(),
                    "cut at {cut}"
                );
            }
        }
    }
}

#[test]
fn every_complete_chunk_survives_a_cut_at_any_byte() {
    let f = fixture();
    let total = f.bytes.len();
    let mut cuts: Vec<usize> = vec![0, 1, 7, 8, 9, 20, total - 1, total];
    for &(start, end, _) in &f.chunks {
        for c in [start, end] {
            let c = c as usize;
            cuts.extend([c.saturating_sub(1), c, (c + 1).min(total)]);
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(2002);
    cuts.extend((0..200).map(|_| rng.random_range(0..=total)));
    cuts.sort_unstable();
    cuts.dedup();
    for cut in cuts {
        f.check_cut(cut);
    }
}

/// A writer past the page cache leaves its last block padded with zeros until the next chunk
/// (record::sink), so a killed run's file can end with complete chunks and then zeros: that is a
/// truncation (every chunk before the zeros read, no damage), and the mcap crate's stream reader
/// reads the same messages. Zeros followed by anything else stay damage.
#[test]
fn a_tail_of_zeros_is_a_truncation_not_damage() {
    let f = fixture();
    for (k, pad) in [(3, 1), (5, 9), (7, 18), (10, 4095), (12, 100_000)] {
        let cut = f.chunks[k].0 as usize;
        let mut bytes = f.bytes[..cut].to_vec();
        bytes.resize(cut + pad, 0);
        let path = f.write("zeros.mcap", &bytes);
        let rec = Recording::open(&path).expect("open");
        let t = rec
            .truncation()
            .unwrap_or_else(|| panic!("{pad} zeros after chunk {k}: no truncation"));
        assert_eq!(
            (t.valid_bytes, t.total_bytes),
            (cut as u64, (cut + pad) as u64),
            "{pad} zeros after chunk {k}"
        );
        let read: Vec<FrameAt> = rec
            .frames(&topics())
            .collect::<Result<_, _>>()
            .unwrap_or_else(|e| panic!("{pad} zeros after chunk {k}: {e}"));
        assert_eq!(read.len(), f.complete_before(cut as u64));
        assert!(read[..] == f.frames[..read.len()]);
        let scan = rec.scan().expect("scan");
        assert!(scan.damage.is_empty(), "{:?}", scan.damage);
        let mcap_read = mcap::MessageStream::new(&bytes)
            .expect("an MCAP file")
            .take_while(Result::is_ok)
            .count();
        assert_eq!(mcap_read, read.len(), "the mcap crate's stream reader");
    }
    // Zeros, then bytes that are not: the framing is broken there.
    let cut = f.chunks[4].0 as usize;
    let mut bytes = f.bytes[..cut].to_vec();
    bytes.resize(cut + 4096, 0);
    bytes.push(1);
    let path = f.write("zeros-then-one.mcap", &bytes);
    let scan = Recording::open(&path).expect("open").scan().expect("scan");
    assert_eq!(scan.damage.len(), 1, "{:?}", scan.damage);
    assert_eq!(scan.damage[0].offset, cut as u64);
}

#[test]
fn a_flipped_byte_in_a_chunk_names_the_chunk_offset() {
    let f = fixture();
    let victim = 10;
    let (start, end, _) = f.chunks[victim];
    let (data, len) = f.chunk_data[victim];
    let mut bytes = f.bytes.clone();
    let at = (data + len / 2) as usize;
    bytes[at] ^= 0x5A;
    let path = f.write("flipped.mcap", &bytes);

    let rec = Recording::open(&path).expect("the summary is intact");
    let items: Vec<Result<FrameAt, RecordError>> = rec.frames(&topics()).collect();
    let errors: Vec<&RecordError> = items.iter().filter_map(|i| i.as_ref().err()).collect();
    assert_eq!(errors.len(), 1, "{errors:?}");
    let err = errors[0];
    assert_eq!(err.offset(), Some(start), "{err}");
    let text = err.to_string();
    assert!(text.contains(&format!("byte offset {start}")), "{text}");
    assert!(text.contains(&path.display().to_string()), "{text}");
    assert!((start..end).contains(&(at as u64)));

    // The chunks before and after the damaged one are still read, in order.
    let good: Vec<&FrameAt> = items.iter().filter_map(|i| i.as_ref().ok()).collect();
    let before = f.complete_before(start);
    assert_eq!(good.len(), f.frames.len() - f.chunks[victim].2);
    assert!(good[..before].iter().copied().eq(f.frames[..before].iter()));
    assert!(
        good[before..]
            .iter()
            .copied()
            .eq(f.frames[before + f.chunks[victim].2..].iter())
    );

    let scan = rec.scan().expect("scan");
    assert_eq!(scan.damage.len(), 1);
    assert_eq!(scan.damage[0].offset, start);
    assert!(!scan.stopped);

    // The same damage in a truncated copy (no summary: found by the opening scan).
    let cut = f.chunks[victim + 5].1 as usize + 3;
    let path = f.write("flipped-cut.mcap", &bytes[..cut]);
    let rec = Recording::open(&path).expect("open");
    assert!(rec.truncation().is_some());
    let items: Vec<_> = rec.frames(&topics()).collect();
    let errors: Vec<_> = items.iter().filter_map(|i| i.as_ref().err()).collect();
    assert_eq!(errors.len(), 1);
    assert_eq!(errors[0].offset(), Some(start));
}

#[test]
fn a_flip_in_compressed_data_is_caught_or_harmless_and_no_flip_panics() {
    let f = fixture();
    let mut rng = ChaCha8Rng::seed_from_u64(66);
    let path = f.dir.join("flip.mcap");
    let len = f.bytes.len();
    for round in 0..400 {
        let mut bytes = f.bytes.clone();
        // Half the flips in some chunk's compressed data; the others anywhere, in the header,
        // metadata and attachment at the start, or in the summary and footer at the end.
        let (at, chunk) = match round % 4 {
            0 | 2 => {
                let k = rng.random_range(0..f.chunk_data.len());
                let (data, len) = f.chunk_data[k];
                (rng.random_range(data..data + len) as usize, Some(k))
            }
            1 => (rng.random_range(0..len), None),
            _ if round % 8 == 3 => (rng.random_range(0..1024.min(len)), None),
            _ => (rng.random_range(len.saturating_sub(4096)..len), None),
        };
        bytes[at] ^= 1 << rng.random_range(0..8);
        std::fs::write(&path, &bytes).expect("write");
        let Ok(rec) = Recording::open(&path) else {
            assert!(at < 8, "open failed for a flip at {at}");
            continue;
        };
        let items: Vec<_> = rec.frames(&topics()).collect();
        let _ = rec.scan().expect("scan");
        if let Some(k) = chunk {
            let errors: Vec<_> = items.iter().filter_map(|i| i.as_ref().err()).collect();
            if errors.is_empty() {
                // zstd ignores a few bits (e.g. a larger window size in the frame header); the
                // CRC proves the chunk decoded to the very same bytes.
                let good: Vec<&FrameAt> = items.iter().filter_map(|i| i.as_ref().ok()).collect();
                assert!(
                    good.into_iter().eq(f.frames.iter()),
                    "flip at {at}: silently different"
                );
            } else {
                assert_eq!(errors.len(), 1, "flip at {at}");
                assert_eq!(errors[0].offset(), Some(f.chunks[k].0), "flip at {at}");
            }
        }
    }
}

/// Bytes in a chunk record that no check covers: the chunk header's message start and end
/// times (MCAP puts them outside the CRC). A flip there is not detected; it only changes which
/// chunks `messages_from` may skip.
#[test]
fn chunk_header_times_are_outside_the_crc() {
    let f = fixture();
    let (start, _, _) = f.chunks[3];
    let mut bytes = f.bytes.clone();
    bytes[start as usize + 9] ^= 1; // message_start_time, lowest byte
    let path = f.write("times.mcap", &bytes);
    let rec = Recording::open(&path).expect("open");
    let read: Vec<FrameAt> = rec
        .frames(&topics())
        .collect::<Result<_, _>>()
        .expect("undetected, and harmless for a full replay");
    assert_eq!(read, f.frames);
}

#[test]
fn empty_and_foreign_files_are_refused_by_name() {
    let f = fixture();
    let empty = f.write("empty.mcap", b"");
    let err = Recording::open(&empty).expect_err("empty");
    assert!(err.to_string().contains("is empty"), "{err}");
    let text = f.write("notes.mcap", b"hello, this is not a recording\n");
    let err = Recording::open(&text).expect_err("text");
    assert!(err.to_string().contains("not an MCAP recording"), "{err}");
    let missing: &Path = &f.dir.join("missing.mcap");
    let err = Recording::open(missing).expect_err("missing");
    assert!(err.to_string().contains("missing.mcap"), "{err}");
}

const KILL_PATH_VAR: &str = "POLYPACK_KILL_PATH";

/// Runs in a child process that the next test kills with SIGKILL while it writes.
#[test]
#[ignore = "run by a_killed_writer_leaves_every_complete_chunk_readable"]
fn child_writes_until_killed() {
    let Some(path) = std::env::var_os(KILL_PATH_VAR) else {
        return;
    };
    let mut recorder = Recorder::create(&path, &RecordingInfo::default(), WriterOptions::default())
        .expect("create");
    let mut synthetic = Synthetic::new(8, 8, 21);
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    for k in 0u64.. {
        let t = k as f64 * 1e-3;
        recorder
            .log(topic::PARTICLES, t, synthetic.particles(k, t))
            .expect("log");
        if k % 7 == 6 {
            recorder.end_chunk().expect("end chunk");
        }
        assert!(
            std::time::Instant::now() < deadline,
            "nobody killed this writer"
        );
    }
}

#[test]
fn a_killed_writer_leaves_every_complete_chunk_readable() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("killed.mcap");
    let mut child = std::process::Command::new(std::env::current_exe().expect("this test"))
        .args([
            "child_writes_until_killed",
            "--exact",
            "--ignored",
            "--test-threads=1",
        ])
        .env(KILL_PATH_VAR, &path)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn the writer");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while std::fs::metadata(&path).map_or(0, |m| m.len()) < 2_000_000 {
        assert!(
            std::time::Instant::now() < deadline,
            "the writer wrote nothing"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().expect("SIGKILL");
    child.wait().expect("reap");

    let rec = Recording::open(&path).expect("open the killed file");
    let t = rec
        .truncation()
        .expect("a killed writer leaves an unfinished file");
    assert_eq!(t.total_bytes, std::fs::metadata(&path).expect("file").len());
    let read: Vec<(u64, polypack::record::proto::Particles)> = rec
        .messages(topic::PARTICLES)
        .collect::<Result<_, _>>()
        .expect("every complete chunk reads");
    assert!(read.len() >= 7, "{} frames", read.len());
    let mut synthetic = Synthetic::new(8, 8, 21);
    for (k, (log_time, frame)) in read.iter().enumerate() {
        let t = k as f64 * 1e-3;
        assert_eq!(*log_time, polypack::record::log_time(t).expect("valid"));
        assert!(
            *frame == synthetic.particles(k as u64, t),
            "frame {k} differs"
        );
    }
}
