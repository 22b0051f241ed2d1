//! The data-section CRC of a recording (MCAP `DataEnd.data_section_crc`) is the CRC-32 of every
//! byte before the DataEnd record, whatever the compression and whether chunks carry their own
//! CRC: the writer combines each chunk's CRC, computed on the pool's thread, instead of reading
//! the chunk again (record::pipeline). Checked two ways that do not use polypack's code: a direct
//! CRC of the file's bytes, and mcap's LinearReader with its data-section check on.

use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use polypack::record::synthetic::{Synthetic, write_run};
use polypack::record::{Compression, Recorder, RecordingInfo, WriterOptions};

/// A finished recording of 12 stages in chunks of at most 16 KiB (so dozens of chunks, built
/// on two pool threads), its bytes.
fn record(compression: Compression, chunk_crcs: bool) -> Vec<u8> {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("crc.mcap");
    let info = RecordingInfo {
        scene_name: "crc.toml".to_owned(),
        ..RecordingInfo::default()
    };
    let options = WriterOptions {
        compression,
        chunk_crcs,
        chunk_size: 16 << 10,
        workers: 2,
        ..WriterOptions::default()
    };
    let mut recorder = Recorder::create(&path, &info, options).expect("create");
    write_run(&mut recorder, &mut Synthetic::new(6, 5, 11), 12, 3).expect("log");
    recorder.finish().expect("finish");
    std::fs::read(&path).expect("read back")
}

/// Where the DataEnd record starts and the CRC it holds: it is the 13-byte record just before
/// the summary section (the footer's `summary_start`).
fn data_end(bytes: &[u8]) -> (usize, u32) {
    let footer = &bytes[bytes.len() - 8 - 29..bytes.len() - 8];
    assert_eq!(footer[0], mcap::records::op::FOOTER, "footer opcode");
    let summary_start = u64::from_le_bytes(footer[9..17].try_into().expect("8 bytes")) as usize;
    let at = summary_start - 13;
    assert_eq!(bytes[at], mcap::records::op::DATA_END, "DataEnd opcode");
    assert_eq!(
        &bytes[at + 1..at + 9],
        &4u64.to_le_bytes(),
        "DataEnd length"
    );
    let crc = u32::from_le_bytes(bytes[at + 9..at + 13].try_into().expect("4 bytes"));
    (at, crc)
}

/// Messages read and errors met by LinearReader checking the data-section and chunk CRCs.
fn linear_pass(bytes: &[u8]) -> (usize, Vec<String>) {
    let mut reader = LinearReader::new_with_options(LinearReaderOptions {
        validate_data_section_crc: true,
        validate_chunk_crcs: true,
        ..LinearReaderOptions::default()
    });
    let (mut messages, mut errors, mut fed) = (0, Vec::new(), 0);
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(bytes.len() - fed);
                reader.insert(n).copy_from_slice(&bytes[fed..fed + n]);
                reader.notify_read(n);
                fed += n;
            }
            Ok(LinearReadEvent::Record { opcode, .. }) => {
                messages += usize::from(opcode == mcap::records::op::MESSAGE);
            }
            Err(err) => {
                errors.push(err.to_string());
                if errors.len() > 3 {
                    break;
                }
            }
        }
    }
    (messages, errors)
}

const SETTINGS: [Compression; 4] = [
    Compression::None,
    Compression::Zstd { level: -3 },
    Compression::Zstd { level: 3 },
    Compression::Lz4,
];

#[test]
fn the_data_section_crc_is_the_crc_of_the_bytes_before_data_end() {
    for compression in SETTINGS {
        for chunk_crcs in [true, false] {
            let bytes = record(compression, chunk_crcs);
            let summary = mcap::Summary::read(&bytes)
                .expect("summary")
                .expect("a summary section");
            assert!(
                summary.chunk_indexes.len() > 10,
                "{compression:?}: only {} chunks",
                summary.chunk_indexes.len()
            );
            let (at, stored) = data_end(&bytes);
            assert_ne!(
                stored, 0,
                "{compression:?}: the data-section CRC was written"
            );
            assert_eq!(
                stored,
                crc32fast::hash(&bytes[..at]),
                "{compression:?}, chunk CRCs {chunk_crcs}: the CRC of the data section"
            );
            let (messages, errors) = linear_pass(&bytes);
            assert!(errors.is_empty(), "{compression:?}: {errors:?}");
            let expected: u64 = summary.stats.as_ref().expect("statistics").message_count;
            assert_eq!(messages as u64, expected, "{compression:?}: messages read");
        }
    }
}

#[test]
fn a_changed_byte_in_a_chunk_fails_the_data_section_check() {
    // Uncompressed, without chunk CRCs: only the data-section CRC can notice a changed byte of
    // a message, so this shows that LinearReader's check above is live.
    let mut bytes = record(Compression::None, false);
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("a summary section");
    let chunk = &summary.chunk_indexes[summary.chunk_indexes.len() / 2];
    // The last byte of the chunk's records: inside a message's data, not its framing.
    let at = (chunk.chunk_start_offset + chunk.chunk_length - 1) as usize;
    bytes[at] ^= 0x01;
    let (_, errors) = linear_pass(&bytes);
    assert!(
        errors.iter().any(|e| e.to_lowercase().contains("crc")),
        "no CRC error for a changed byte: {errors:?}"
    );
}
