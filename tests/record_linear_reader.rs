//! What `mcap::sans_io::LinearReader` (mcap 0.26) does with the damaged files of
//! tests/record_truncation.rs, measured against what polypack's reader reports for the same
//! files: the reason the reader keeps its own framing (src/record/reader/mod.rs, "Why not
//! mcap's LinearReader").
//!
//! Each test asserts what LinearReader does today. One that starts failing after an mcap
//! upgrade means LinearReader may now carry that part of the damage reporting, and the reader's
//! choice should be measured again.

use mcap::McapError;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use polypack::record::synthetic::{Synthetic, write_run};
use polypack::record::{
    Compression, RecordError, Recorder, Recording, RecordingInfo, WriterOptions, topic,
};

/// A finished zstd recording of 20 stages, and the (start, end) of each chunk record from the
/// summary.
fn fixture() -> (tempfile::TempDir, Vec<u8>, Vec<(u64, u64)>) {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("full.mcap");
    let info = RecordingInfo {
        scene_name: "linear.toml".to_owned(),
        ..RecordingInfo::default()
    };
    let options = WriterOptions {
        compression: Compression::Zstd { level: -3 },
        ..WriterOptions::default()
    };
    let mut recorder = Recorder::create(&path, &info, options).expect("create");
    write_run(&mut recorder, &mut Synthetic::new(4, 3, 9), 20, 2).expect("log");
    recorder.finish().expect("finish");
    let bytes = std::fs::read(&path).expect("read back");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("a summary section");
    let chunks = summary
        .chunk_indexes
        .iter()
        .map(|c| (c.chunk_start_offset, c.chunk_start_offset + c.chunk_length))
        .collect();
    (dir, bytes, chunks)
}

/// What one pass of LinearReader over `bytes` yields: the messages and errors in order, and
/// whether it stopped by itself. At most `max_errors` errors are taken (the reader may repeat
/// one forever); every read request is answered from `bytes`, so no bytes are lost.
#[derive(Debug, Default)]
struct Pass {
    messages: usize,
    /// The error, and how many messages came before it.
    errors: Vec<(McapError, usize)>,
    /// The largest read the reader asked for at once.
    largest_request: usize,
    ended: bool,
}

fn linear_pass(bytes: &[u8], options: LinearReaderOptions, max_errors: usize) -> Pass {
    let mut reader = LinearReader::new_with_options(options);
    let mut pass = Pass::default();
    let mut fed = 0;
    loop {
        let Some(event) = reader.next_event() else {
            pass.ended = true;
            return pass;
        };
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                pass.largest_request = pass.largest_request.max(need);
                // A request past what a polypack file can hold would make insert() allocate it.
                let n = need.min(bytes.len() - fed).min(1 << 30);
                reader.insert(n).copy_from_slice(&bytes[fed..fed + n]);
                reader.notify_read(n);
                fed += n;
            }
            Ok(LinearReadEvent::Record { opcode, .. }) => {
                pass.messages += usize::from(opcode == mcap::records::op::MESSAGE);
            }
            Err(err) => {
                pass.errors.push((err, pass.messages));
                if pass.errors.len() == max_errors {
                    return pass;
                }
            }
        }
    }
}

fn checked() -> LinearReaderOptions {
    LinearReaderOptions::default()
        .with_validate_chunk_crcs(true)
        .with_record_length_limit(1 << 30)
}

/// What polypack's reader yields: the number of messages read, and the errors.
fn polypack_frames(rec: &Recording) -> (usize, Vec<RecordError>) {
    let topics: Vec<&str> = topic::ALL.iter().map(|(t, _)| *t).collect();
    let (good, errors): (Vec<_>, Vec<_>) = rec.frames(&topics).partition(Result::is_ok);
    (
        good.len(),
        errors.into_iter().filter_map(Result::err).collect(),
    )
}

#[test]
fn an_intact_file_reads_the_same() {
    let (dir, bytes, _) = fixture();
    let pass = linear_pass(&bytes, checked(), 1);
    assert!(pass.ended && pass.errors.is_empty(), "{pass:?}");
    let path = dir.path().join("full.mcap");
    let rec = Recording::open(&path).expect("open");
    assert_eq!(
        Some(pass.messages as u64),
        rec.statistics().map(|s| s.messages)
    );
}

/// A flipped byte in the compressed data of one chunk. polypack's reader reports the chunk's
/// byte offset once and goes on with the next chunk, dropping that chunk's messages.
/// LinearReader's errors carry no offset, and:
/// - where zstd refuses the data, it returns the same error on every call, at the same place:
///   nothing after the damaged chunk is ever read;
/// - where zstd decodes it and only the CRC catches the flip, it first yields the damaged
///   chunk's messages and reports the mismatch after them (`validate_chunk_crcs`), or returns
///   the mismatch on every call (`prevalidate_chunk_crcs`).
#[test]
fn a_damaged_chunk_is_repeated_or_read_by_linear_reader_without_an_offset() {
    let (dir, bytes, chunks) = fixture();
    let (start, end) = chunks[5];
    let summary = mcap::Summary::read(&bytes).expect("summary").expect("one");
    let data = summary.chunk_indexes[5]
        .compressed_data_offset()
        .expect("offset");
    let size = summary.chunk_indexes[5].compressed_size;
    let path = dir.path().join("flipped.mcap");
    let total = Recording::open(dir.path().join("full.mcap"))
        .expect("open")
        .statistics()
        .expect("statistics")
        .messages as usize;
    let before: usize = linear_pass(&bytes[..start as usize], checked(), 1).messages;

    // The zstd frame's magic (zstd refuses it) and the middle of the data (zstd decodes it to
    // other bytes; only the CRC differs).
    for (at, zstd_refuses) in [(data, true), (data + size / 2, false)] {
        let mut bytes = bytes.clone();
        bytes[at as usize] ^= 0x5A;
        std::fs::write(&path, &bytes).expect("write");
        let rec = Recording::open(&path).expect("open");
        let (good, errors) = polypack_frames(&rec);
        assert_eq!(errors.len(), 1);
        assert_eq!(errors[0].offset(), Some(start), "{}", errors[0]);
        let in_chunk = total - good;
        assert!(in_chunk > 0);

        for options in [checked(), checked().with_prevalidate_chunk_crcs(true)] {
            let pass = linear_pass(&bytes, options.clone(), 3);
            let offsets = |pass: &Pass| {
                pass.errors.iter().any(|(e, _)| {
                    let text = e.to_string();
                    text.contains(&start.to_string()) || text.contains(&end.to_string())
                })
            };
            assert!(!offsets(&pass), "{pass:?}");
            if zstd_refuses || options.prevalidate_chunk_crcs {
                // Stuck: three calls, three times the same error before the damaged chunk.
                assert!(!pass.ended, "{pass:?}");
                assert_eq!(pass.errors.len(), 3, "{pass:?}");
                assert!(
                    pass.errors.iter().all(|(_, seen)| *seen == before),
                    "{pass:?}"
                );
            } else {
                // Goes on, but only after it has yielded the damaged chunk's messages.
                assert!(pass.ended, "{pass:?}");
                assert!(
                    matches!(pass.errors[..], [(McapError::BadChunkCrc { .. }, seen)]
                    if seen == before + in_chunk),
                    "{pass:?}"
                );
                assert_eq!(pass.messages, total);
            }
        }
    }
}

/// A file cut inside a chunk (a killed run): polypack's reader reports the end of the last
/// complete record as the valid bytes. LinearReader ends with `UnexpectedEof`, which says
/// neither where nor how much was lost, and repeats it on every later call.
#[test]
fn a_cut_file_ends_linear_reader_with_a_bare_eof() {
    let (dir, bytes, chunks) = fixture();
    let (start, end) = chunks[7];
    let cut = ((start + end) / 2) as usize;
    let path = dir.path().join("cut.mcap");
    std::fs::write(&path, &bytes[..cut]).expect("write");

    let rec = Recording::open(&path).expect("open");
    let truncation = rec.truncation().expect("a truncation report");
    assert_eq!(truncation.valid_bytes, start);

    let pass = linear_pass(&bytes[..cut], checked(), 3);
    assert_eq!(pass.errors.len(), 3, "{pass:?}");
    for (err, _) in &pass.errors {
        assert!(matches!(err, McapError::UnexpectedEof), "{err}");
    }
}

/// A record whose length field is damaged so that it claims more than the file holds (the
/// framing is broken). polypack's reader checks every length against the file before it reads,
/// and stops with the record's offset. Without `record_length_limit` LinearReader asks the
/// caller for the whole claimed length (`insert` would allocate it); with it, it returns
/// `RecordTooLarge`, without an offset, on every call.
#[test]
fn a_huge_record_length_is_asked_for_or_repeated() {
    let (dir, mut bytes, chunks) = fixture();
    let (start, _) = chunks[2];
    bytes[start as usize + 1..start as usize + 9].copy_from_slice(&(1u64 << 40).to_le_bytes());
    // Make it a non-chunk record so the length is checked as a record's, not a chunk's.
    bytes[start as usize] = mcap::records::op::ATTACHMENT;
    let path = dir.path().join("huge.mcap");
    std::fs::write(&path, &bytes).expect("write");
    let rec = Recording::open(&path).expect("the summary is intact");
    let (_, errors) = polypack_frames(&rec);
    assert_eq!(errors.len(), 1);
    assert_eq!(errors[0].offset(), Some(start), "{}", errors[0]);
    let scan = rec.scan().expect("scan");
    assert!(scan.stopped);
    assert_eq!(scan.damage.last().map(|d| d.offset), Some(start));

    let unbounded = linear_pass(&bytes, LinearReaderOptions::default(), 3);
    assert!(unbounded.largest_request >= 1 << 40, "{unbounded:?}");

    let bounded = linear_pass(&bytes, checked(), 3);
    assert_eq!(bounded.errors.len(), 3, "{bounded:?}");
    for (err, seen) in &bounded.errors {
        assert!(matches!(err, McapError::RecordTooLarge { .. }), "{err}");
        assert_eq!(*seen, bounded.errors[0].1);
    }
}
