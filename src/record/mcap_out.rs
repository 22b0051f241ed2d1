//! MCAP records as bytes, for the writer that builds and compresses chunks on several threads
//! ([`super::pipeline`]). The `mcap` crate's `Writer` builds and compresses each chunk on the
//! thread that logs, one at a time; here the chunks are built apart and written in order. The
//! record bodies are the crate's own types ([`mcap::records`]), serialised by binrw as the crate
//! does, so the layout is the crate's; only the framing (opcode, length) and the summary section
//! are put together here, after the MCAP specification.

use std::io::Cursor;

use binrw::BinWrite;
use mcap::records::{self, op};

/// Opcode and length in front of every record.
pub(crate) const HEAD_LEN: usize = 9;
/// Channel id, sequence, log time and publish time in front of a message's data.
pub(crate) const MESSAGE_HEADER_LEN: usize = 2 + 4 + 8 + 8;
/// What a message record adds to its data.
pub(crate) const MESSAGE_OVERHEAD: u64 = (HEAD_LEN + MESSAGE_HEADER_LEN) as u64;

/// Appends the record `opcode` with body `body` (any binrw record of `mcap::records`).
pub(crate) fn record<T>(out: &mut Vec<u8>, opcode: u8, body: &T)
where
    T: for<'a> BinWrite<Args<'a> = ()>,
{
    let start = out.len();
    out.push(opcode);
    out.extend_from_slice(&[0; 8]);
    let mut cursor = Cursor::new(&mut *out);
    cursor.set_position((start + HEAD_LEN) as u64);
    body.write_le(&mut cursor)
        .expect("a record serialises into memory");
    set_len(out, start);
}

/// Writes the body length of the record that starts at `start` and runs to the end of `out`.
fn set_len(out: &mut [u8], start: usize) {
    let len = (out.len() - start - HEAD_LEN) as u64;
    out[start + 1..start + HEAD_LEN].copy_from_slice(&len.to_le_bytes());
}

/// A schema record: its header, then the length-prefixed schema data.
pub(crate) fn schema(out: &mut Vec<u8>, id: u16, name: &str, encoding: &str, data: &[u8]) {
    let start = out.len();
    record(
        out,
        op::SCHEMA,
        &records::SchemaHeader {
            id,
            name: name.to_owned(),
            encoding: encoding.to_owned(),
        },
    );
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(data);
    set_len(out, start);
}

/// The head of a message record whose data, `data_len` bytes, the caller appends next.
pub(crate) fn message_head(out: &mut Vec<u8>, header: &records::MessageHeader, data_len: u64) {
    out.push(op::MESSAGE);
    out.extend_from_slice(&(MESSAGE_HEADER_LEN as u64 + data_len).to_le_bytes());
    out.extend_from_slice(&header.channel_id.to_le_bytes());
    out.extend_from_slice(&header.sequence.to_le_bytes());
    out.extend_from_slice(&header.log_time.to_le_bytes());
    out.extend_from_slice(&header.publish_time.to_le_bytes());
}

/// The head of a chunk record (opcode, length, chunk header) for compressed data of
/// `header.compressed_size` bytes, which follow it in the file.
pub(crate) fn chunk_head(header: &records::ChunkHeader) -> Vec<u8> {
    let mut out = Vec::with_capacity(64);
    record(&mut out, op::CHUNK, header);
    let len = (out.len() - HEAD_LEN) as u64 + header.compressed_size;
    out[1..HEAD_LEN].copy_from_slice(&len.to_le_bytes());
    out
}

/// An attachment record; its CRC covers everything before it.
pub(crate) fn attachment(out: &mut Vec<u8>, header: &records::AttachmentHeader, data: &[u8]) {
    let start = out.len();
    record(out, op::ATTACHMENT, header);
    out.extend_from_slice(&(data.len() as u64).to_le_bytes());
    out.extend_from_slice(data);
    let crc = crc32fast::hash(&out[start + HEAD_LEN..]);
    out.extend_from_slice(&crc.to_le_bytes());
    set_len(out, start);
}

/// Everything the summary section lists.
#[derive(Debug, Default)]
pub(crate) struct SummaryParts {
    /// (id, name, encoding) of every schema, and its data (the same for all polypack schemas).
    pub schemas: Vec<(u16, String, String)>,
    pub schema_data: Vec<u8>,
    pub channels: Vec<records::Channel>,
    pub statistics: records::Statistics,
    pub chunk_indexes: Vec<records::ChunkIndex>,
    pub attachment_indexes: Vec<records::AttachmentIndex>,
    pub metadata_indexes: Vec<records::MetadataIndex>,
}

/// The data end record, the summary section (schemas, channels, statistics, chunk, attachment
/// and metadata indexes, then the summary offsets), the footer and the closing magic, for a file
/// whose data section ends at `data_end` (the offset of the data end record) with CRC
/// `data_crc`.
pub(crate) fn tail(parts: &SummaryParts, data_end: u64, data_crc: u32) -> Vec<u8> {
    let mut out = Vec::new();
    record(
        &mut out,
        op::DATA_END,
        &records::DataEnd {
            data_section_crc: data_crc,
        },
    );
    let summary_start = out.len();
    let mut offsets = Vec::new();
    let mut group = |out: &mut Vec<u8>, opcode: u8, write: &dyn Fn(&mut Vec<u8>)| {
        let start = out.len();
        write(out);
        if out.len() > start {
            offsets.push(records::SummaryOffset {
                group_opcode: opcode,
                group_start: data_end + start as u64,
                group_length: (out.len() - start) as u64,
            });
        }
    };
    group(&mut out, op::SCHEMA, &|out| {
        for (id, name, encoding) in &parts.schemas {
            schema(out, *id, name, encoding, &parts.schema_data);
        }
    });
    group(&mut out, op::CHANNEL, &|out| {
        for c in &parts.channels {
            record(out, op::CHANNEL, c);
        }
    });
    group(&mut out, op::STATISTICS, &|out| {
        record(out, op::STATISTICS, &parts.statistics)
    });
    group(&mut out, op::CHUNK_INDEX, &|out| {
        for index in &parts.chunk_indexes {
            record(out, op::CHUNK_INDEX, index);
        }
    });
    group(&mut out, op::ATTACHMENT_INDEX, &|out| {
        for index in &parts.attachment_indexes {
            record(out, op::ATTACHMENT_INDEX, index);
        }
    });
    group(&mut out, op::METADATA_INDEX, &|out| {
        for index in &parts.metadata_indexes {
            record(out, op::METADATA_INDEX, index);
        }
    });
    let summary_offset_start = out.len();
    for offset in &offsets {
        record(&mut out, op::SUMMARY_OFFSET, offset);
    }
    // The summary CRC covers the summary section and the footer up to the CRC itself.
    out.push(op::FOOTER);
    out.extend_from_slice(&20u64.to_le_bytes());
    out.extend_from_slice(&(data_end + summary_start as u64).to_le_bytes());
    out.extend_from_slice(&(data_end + summary_offset_start as u64).to_le_bytes());
    let crc = crc32fast::hash(&out[summary_start..]);
    out.extend_from_slice(&crc.to_le_bytes());
    out.extend_from_slice(mcap::MAGIC);
    out
}

/// The message index record of one channel in one chunk: (log time, offset in the
/// decompressed chunk) of each of its messages.
pub(crate) fn message_index(out: &mut Vec<u8>, channel_id: u16, entries: &[(u64, u64)]) {
    record(
        out,
        op::MESSAGE_INDEX,
        &records::MessageIndex {
            channel_id,
            records: entries
                .iter()
                .map(|&(log_time, offset)| records::MessageIndexEntry { log_time, offset })
                .collect(),
        },
    );
}
