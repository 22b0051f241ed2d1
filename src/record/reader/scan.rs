//! One pass over the data section: per-topic counts and sizes, damage, and for a file without a
//! summary everything `open` needs.
//!
//! Damage is handled in one place ([`confined`]): a record whose contents fail their check is
//! noted and the pass goes on with the next record; damage to the record framing ends the pass;
//! an I/O error is returned.

use std::collections::BTreeMap;

use mcap::records::{Channel, Record, op};

use super::records::{Naming, Schemas, naming, parse_attachment};
use super::{AttachmentRecord, ChannelInfo, MetadataRecord, Recording, Scan, TopicScan};
use crate::record::chunk::{
    ChunkDecoder, HEAD_LEN, Head, MAGIC, RecordReader, Step, message, take_records,
};
use crate::record::error::{Corruption, RecordError, Truncation};

impl Recording {
    /// One pass over the data section. With `fill`, also takes the header, schemas, channels,
    /// metadata, attachments and truncation into `self` (an `open` without summary).
    pub(super) fn run_scan(&mut self, fill: bool) -> Result<Scan, RecordError> {
        let mut reader = RecordReader::open(&self.path, MAGIC.len() as u64, self.len)?;
        let mut pass = Pass::default();
        let mut data_end = false;
        loop {
            let Some(step) = confined(&mut pass.scan.damage, reader.next_head())? else {
                // The record framing is broken: no later record can be found.
                pass.scan.stopped = true;
                break;
            };
            let head = match step {
                Step::Record(head) => head,
                Step::End => {
                    if !self.complete {
                        pass.scan.truncation = Some(Truncation::at(self.len, self.len));
                    }
                    break;
                }
                Step::Incomplete { offset } => {
                    if self.complete {
                        pass.scan.damage.push(Corruption {
                            offset,
                            length: None,
                            what: "a record runs past the end of a finished file".to_owned(),
                        });
                        pass.scan.stopped = true;
                    } else {
                        pass.scan.truncation = Some(Truncation::at(offset, self.len));
                    }
                    break;
                }
            };
            if data_end {
                // Summary records of an unfinished file: only their extent matters.
                continue;
            }
            let read = match head.opcode {
                op::CHUNK => pass.chunk(&mut reader, &head),
                op::MESSAGE
                | op::SCHEMA
                | op::CHANNEL
                | op::HEADER
                | op::METADATA
                | op::ATTACHMENT => pass.record(&mut reader, &head),
                op::DATA_END if self.complete => break,
                op::DATA_END => {
                    data_end = true;
                    Ok(())
                }
                _ => Ok(()),
            };
            confined(&mut pass.scan.damage, read)?;
        }
        Ok(pass.finish(self, fill))
    }
}

/// The value of a read, or `None` after damage confined to what was read, which is noted in
/// `damage`; any other error (I/O) ends the pass.
fn confined<T>(
    damage: &mut Vec<Corruption>,
    read: Result<T, RecordError>,
) -> Result<Option<T>, RecordError> {
    match read {
        Ok(value) => Ok(Some(value)),
        Err(RecordError::Corrupt { corruption, .. }) => {
            damage.push(corruption);
            Ok(None)
        }
        Err(err) => Err(err),
    }
}

/// What the pass has read so far.
#[derive(Default)]
struct Pass {
    decoder: ChunkDecoder,
    /// The current chunk, decompressed.
    records: Vec<u8>,
    schemas: Schemas,
    channels: BTreeMap<u16, Channel>,
    topics: BTreeMap<u16, TopicScan>,
    /// Uncompressed message bytes of each channel in the current chunk.
    chunk_share: BTreeMap<u16, u64>,
    /// The header's profile and library.
    header: Option<(String, String)>,
    metadata: Vec<MetadataRecord>,
    attachments: Vec<AttachmentRecord>,
    scan: Scan,
}

impl Pass {
    /// A chunk record: its records into the tables, and its compressed size shared among its
    /// topics.
    fn chunk(&mut self, reader: &mut RecordReader, head: &Head) -> Result<(), RecordError> {
        let header = reader.read_chunk_header(head)?;
        reader.read_chunk_records(head, &header, &mut self.decoder, &mut self.records)?;
        let scan = &mut self.scan;
        scan.statistics.chunks += 1;
        scan.chunk_bytes += header.compressed_size;
        scan.uncompressed_bytes += header.uncompressed_size;
        if !scan.compression.contains(&header.compression) {
            scan.compression.push(header.compression.clone());
        }
        self.chunk_share.clear();
        let records = std::mem::take(&mut self.records);
        let taken = take_records(&records, |inner| self.take(inner.opcode, inner.body, true));
        self.records = records;
        taken.map_err(|what| reader.corrupt(head.offset, Some(HEAD_LEN + head.len), what))?;
        let total: u64 = self.chunk_share.values().sum();
        if total > 0 {
            for (id, bytes) in &self.chunk_share {
                if let Some(t) = self.topics.get_mut(id) {
                    t.compressed_bytes += (header.compressed_size as u128 * u128::from(*bytes)
                        / u128::from(total)) as u64;
                }
            }
        }
        Ok(())
    }

    /// A record outside the chunks: the header, metadata, an attachment, or a schema, channel
    /// or message.
    fn record(&mut self, reader: &mut RecordReader, head: &Head) -> Result<(), RecordError> {
        let body = reader.read_body(head)?;
        let taken = match head.opcode {
            op::HEADER => match mcap::parse_record(op::HEADER, body) {
                Ok(Record::Header(h)) => {
                    self.header = Some((h.profile, h.library));
                    Ok(())
                }
                Ok(_) => Ok(()),
                Err(e) => Err(format!("header record: {e}")),
            },
            op::METADATA => match mcap::parse_record(op::METADATA, body) {
                Ok(Record::Metadata(m)) => {
                    self.metadata.push(MetadataRecord {
                        name: m.name,
                        entries: m.metadata,
                    });
                    Ok(())
                }
                Ok(_) => Ok(()),
                Err(e) => Err(format!("metadata record: {e}")),
            },
            op::ATTACHMENT => parse_attachment(body)
                .map(|attachment| self.attachments.push(attachment))
                .map_err(|what| format!("attachment record: {what}")),
            opcode => self.take(opcode, body, false),
        };
        taken.map_err(|what| reader.corrupt(head.offset, Some(HEAD_LEN + head.len), what))
    }

    /// One schema, channel or message record, from a chunk or on its own.
    fn take(&mut self, opcode: u8, body: &[u8], in_chunk: bool) -> Result<(), String> {
        if opcode == op::MESSAGE {
            let (header, data) = message(body).ok_or("message record too short")?;
            let bytes = data.len() as u64;
            let t = self.topics.entry(header.channel_id).or_default();
            t.messages += 1;
            t.message_bytes += bytes;
            t.time_span = Some(widen(t.time_span, header.log_time));
            let stats = &mut self.scan.statistics;
            stats.messages += 1;
            stats.time_span = Some(widen(stats.time_span, header.log_time));
            if in_chunk {
                *self.chunk_share.entry(header.channel_id).or_default() += bytes;
            } else {
                t.compressed_bytes += bytes;
            }
            return Ok(());
        }
        match naming(opcode, body)? {
            Some(Naming::Schema(schema)) => {
                self.schemas
                    .insert(schema.id, (schema.name, schema.encoding));
            }
            Some(Naming::Channel(c)) => {
                self.channels.insert(c.id, c);
            }
            None => {}
        }
        Ok(())
    }

    /// The scan, each topic named by its channel (channels without messages are topics too);
    /// with `fill`, what `open` takes from the pass goes into `recording`.
    fn finish(mut self, recording: &mut Recording, fill: bool) -> Scan {
        for (id, c) in &self.channels {
            let t = self.topics.entry(*id).or_default();
            t.topic = c.topic.clone();
            t.schema_name = self
                .schemas
                .get(&c.schema_id)
                .map(|s| s.0.clone())
                .unwrap_or_default();
        }
        if fill {
            recording.channels = self
                .channels
                .into_values()
                .map(|c| {
                    let messages = self.topics.get(&c.id).map_or(0, |t| t.messages);
                    ChannelInfo::new(c, &self.schemas, Some(messages))
                })
                .collect();
            recording.schemas = self.schemas;
            recording.truncation = self.scan.truncation;
            if let Some((profile, library)) = self.header {
                recording.profile = profile;
                recording.library = library;
            }
            recording.metadata.extend(self.metadata);
            recording.attachments.extend(self.attachments);
        }
        self.scan.topics = self.topics.into_values().collect();
        self.scan
    }
}

fn widen(span: Option<(u64, u64)>, t: u64) -> (u64, u64) {
    match span {
        None => (t, t),
        Some((a, b)) => (a.min(t), b.max(t)),
    }
}
