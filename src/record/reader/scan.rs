//! One pass over the data section: per-topic counts and sizes, damage, and for a file without a
//! summary everything `open` needs.

use std::collections::{BTreeMap, HashMap};

use mcap::records::{Record, op};

use super::{
    AttachmentRecord, ChannelInfo, MetadataRecord, Recording, Scan, Statistics, TopicScan,
};
use crate::record::chunk::{
    ChunkDecoder, HEAD_LEN, MAGIC, RecordReader, Step, inner_records, message,
};
use crate::record::error::{Corruption, RecordError, Truncation};

impl Recording {
    /// One pass over the data section. With `fill`, also takes the header, schemas, channels,
    /// metadata, attachments and truncation into `self` (an `open` without summary).
    pub(super) fn run_scan(&mut self, fill: bool) -> Result<Scan, RecordError> {
        let mut reader = RecordReader::open(&self.path, MAGIC.len() as u64, self.len)?;
        let mut decoder = ChunkDecoder::default();
        let mut records = Vec::new();
        let mut scan = Scan::default();
        let mut schemas: HashMap<u16, (String, String)> = HashMap::new();
        let mut channels: BTreeMap<u16, mcap::records::Channel> = BTreeMap::new();
        let mut topics: BTreeMap<u16, TopicScan> = BTreeMap::new();
        let mut chunk_share: BTreeMap<u16, u64> = BTreeMap::new();
        let mut data_end = false;
        loop {
            let head = match reader.next_head() {
                Ok(Step::Record(head)) => head,
                Ok(Step::End) => {
                    if !self.complete {
                        scan.truncation = Some(Truncation::at(self.len, self.len));
                    }
                    break;
                }
                Ok(Step::Incomplete { offset }) => {
                    if self.complete {
                        scan.damage.push(Corruption {
                            offset,
                            length: None,
                            what: "a record runs past the end of a finished file".to_owned(),
                        });
                        scan.stopped = true;
                    } else {
                        scan.truncation = Some(Truncation::at(offset, self.len));
                    }
                    break;
                }
                Err(RecordError::Corrupt { corruption, .. }) => {
                    scan.damage.push(corruption);
                    scan.stopped = true;
                    break;
                }
                Err(err) => return Err(err),
            };
            if data_end {
                // Summary records of an unfinished file: only their extent matters.
                continue;
            }
            let damaged = |what: String| Corruption {
                offset: head.offset,
                length: Some(HEAD_LEN + head.len),
                what,
            };
            match head.opcode {
                op::CHUNK => {
                    let header = match reader.read_chunk_header(&head) {
                        Ok(h) => h,
                        Err(RecordError::Corrupt { corruption, .. }) => {
                            scan.damage.push(corruption);
                            continue;
                        }
                        Err(err) => return Err(err),
                    };
                    match reader.read_chunk_records(&head, &header, &mut decoder, &mut records) {
                        Ok(()) => {}
                        Err(RecordError::Corrupt { corruption, .. }) => {
                            scan.damage.push(corruption);
                            continue;
                        }
                        Err(err) => return Err(err),
                    }
                    scan.statistics.chunks += 1;
                    scan.chunk_bytes += header.compressed_size;
                    scan.uncompressed_bytes += header.uncompressed_size;
                    if !scan.compression.contains(&header.compression) {
                        scan.compression.push(header.compression.clone());
                    }
                    chunk_share.clear();
                    let mut failed = None;
                    for inner in inner_records(&records) {
                        let inner = match inner {
                            Ok(inner) => inner,
                            Err(what) => {
                                failed = Some(what);
                                break;
                            }
                        };
                        let outcome = take_record(
                            inner.opcode,
                            inner.body,
                            &mut schemas,
                            &mut channels,
                            &mut topics,
                            &mut scan.statistics,
                            Some(&mut chunk_share),
                        );
                        if let Err(what) = outcome {
                            failed =
                                Some(format!("record at byte {} of the chunk: {what}", inner.at));
                            break;
                        }
                    }
                    if let Some(what) = failed {
                        scan.damage.push(damaged(what));
                        continue;
                    }
                    let total: u64 = chunk_share.values().sum();
                    if total > 0 {
                        for (id, bytes) in &chunk_share {
                            if let Some(t) = topics.get_mut(id) {
                                t.compressed_bytes += (header.compressed_size as u128
                                    * u128::from(*bytes)
                                    / u128::from(total))
                                    as u64;
                            }
                        }
                    }
                }
                op::MESSAGE
                | op::SCHEMA
                | op::CHANNEL
                | op::HEADER
                | op::METADATA
                | op::ATTACHMENT => {
                    let body = match reader.read_body(&head) {
                        Ok(body) => body,
                        Err(RecordError::Corrupt { corruption, .. }) => {
                            scan.damage.push(corruption);
                            continue;
                        }
                        Err(err) => return Err(err),
                    };
                    let outcome = match head.opcode {
                        op::HEADER => match mcap::parse_record(op::HEADER, body) {
                            Ok(Record::Header(h)) => {
                                if fill {
                                    self.profile = h.profile;
                                    self.library = h.library;
                                }
                                Ok(())
                            }
                            Ok(_) => Ok(()),
                            Err(e) => Err(format!("header record: {e}")),
                        },
                        op::METADATA => match mcap::parse_record(op::METADATA, body) {
                            Ok(Record::Metadata(m)) => {
                                if fill {
                                    self.metadata.push(MetadataRecord {
                                        name: m.name,
                                        entries: m.metadata,
                                    });
                                }
                                Ok(())
                            }
                            Ok(_) => Ok(()),
                            Err(e) => Err(format!("metadata record: {e}")),
                        },
                        op::ATTACHMENT => match parse_attachment(body) {
                            Ok(attachment) => {
                                if fill {
                                    self.attachments.push(attachment);
                                }
                                Ok(())
                            }
                            Err(what) => Err(format!("attachment record: {what}")),
                        },
                        opcode => {
                            let body = body.to_vec();
                            take_record(
                                opcode,
                                &body,
                                &mut schemas,
                                &mut channels,
                                &mut topics,
                                &mut scan.statistics,
                                None,
                            )
                        }
                    };
                    if let Err(what) = outcome {
                        scan.damage.push(damaged(what));
                    }
                }
                op::DATA_END => {
                    if self.complete {
                        break;
                    }
                    data_end = true;
                }
                _ => {}
            }
        }
        for (id, t) in topics.iter_mut() {
            if let Some(c) = channels.get(id) {
                t.topic = c.topic.clone();
                t.schema_name = schemas
                    .get(&c.schema_id)
                    .map(|s| s.0.clone())
                    .unwrap_or_default();
            }
        }
        // Channels without messages are topics too.
        for (id, c) in &channels {
            topics.entry(*id).or_insert_with(|| TopicScan {
                topic: c.topic.clone(),
                schema_name: schemas
                    .get(&c.schema_id)
                    .map(|s| s.0.clone())
                    .unwrap_or_default(),
                ..TopicScan::default()
            });
        }
        if fill {
            self.channels = channels
                .values()
                .map(|c| {
                    let (schema_name, schema_encoding) =
                        schemas.get(&c.schema_id).cloned().unwrap_or_default();
                    ChannelInfo {
                        id: c.id,
                        topic: c.topic.clone(),
                        schema_name,
                        schema_encoding,
                        message_encoding: c.message_encoding.clone(),
                        message_count: Some(topics.get(&c.id).map_or(0, |t| t.messages)),
                    }
                })
                .collect();
            self.schemas = schemas;
            self.truncation = scan.truncation;
        }
        scan.topics = topics.into_values().collect();
        Ok(scan)
    }
}

/// Takes one schema, channel or message record into the scan's tables.
fn take_record(
    opcode: u8,
    body: &[u8],
    schemas: &mut HashMap<u16, (String, String)>,
    channels: &mut BTreeMap<u16, mcap::records::Channel>,
    topics: &mut BTreeMap<u16, TopicScan>,
    stats: &mut Statistics,
    chunk_share: Option<&mut BTreeMap<u16, u64>>,
) -> Result<(), String> {
    match opcode {
        op::MESSAGE => {
            let (header, data) = message(body).ok_or("message record too short")?;
            let t = topics.entry(header.channel_id).or_default();
            t.messages += 1;
            t.message_bytes += data.len() as u64;
            t.time_span = Some(widen(t.time_span, header.log_time));
            stats.messages += 1;
            stats.time_span = Some(widen(stats.time_span, header.log_time));
            match chunk_share {
                Some(share) => *share.entry(header.channel_id).or_default() += data.len() as u64,
                None => t.compressed_bytes += data.len() as u64,
            }
        }
        op::SCHEMA => match mcap::parse_record(opcode, body) {
            Ok(Record::Schema { header, .. }) => {
                schemas.insert(header.id, (header.name, header.encoding));
            }
            Ok(_) => {}
            Err(e) => return Err(format!("schema record: {e}")),
        },
        op::CHANNEL => match mcap::parse_record(opcode, body) {
            Ok(Record::Channel(c)) => {
                channels.insert(c.id, c);
            }
            Ok(_) => {}
            Err(e) => return Err(format!("channel record: {e}")),
        },
        _ => {}
    }
    Ok(())
}

fn widen(span: Option<(u64, u64)>, t: u64) -> (u64, u64) {
    match span {
        None => (t, t),
        Some((a, b)) => (a.min(t), b.max(t)),
    }
}

/// An attachment record's body, CRC-checked. (`mcap::parse_record` slices the body before
/// checking its length, so a damaged attachment could make it panic.)
pub(super) fn parse_attachment(body: &[u8]) -> Result<AttachmentRecord, String> {
    struct Fields<'a> {
        body: &'a [u8],
        at: usize,
    }
    impl<'a> Fields<'a> {
        fn take(&mut self, n: u64) -> Result<&'a [u8], String> {
            let end = usize::try_from(n)
                .ok()
                .and_then(|n| self.at.checked_add(n))
                .filter(|&end| end <= self.body.len())
                .ok_or_else(|| format!("ends after {} bytes, inside a field", self.body.len()))?;
            let field = &self.body[self.at..end];
            self.at = end;
            Ok(field)
        }
        fn u64(&mut self) -> Result<u64, String> {
            Ok(u64::from_le_bytes(
                self.take(8)?.try_into().expect("8 bytes"),
            ))
        }
        fn u32(&mut self) -> Result<u32, String> {
            Ok(u32::from_le_bytes(
                self.take(4)?.try_into().expect("4 bytes"),
            ))
        }
        fn string(&mut self) -> Result<String, String> {
            let len = self.u32()?;
            String::from_utf8(self.take(u64::from(len))?.to_vec())
                .map_err(|_| "a name is not UTF-8".to_owned())
        }
    }
    let mut f = Fields { body, at: 0 };
    let log_time = f.u64()?;
    let create_time = f.u64()?;
    let name = f.string()?;
    let media_type = f.string()?;
    let len = f.u64()?;
    let data = f.take(len)?.to_vec();
    let covered = f.at;
    let crc = f.u32()?;
    if crc != 0 {
        let computed = crc32fast::hash(&body[..covered]);
        if computed != crc {
            return Err(format!(
                "CRC mismatch (stored {crc:08X}, computed {computed:08X})"
            ));
        }
    }
    Ok(AttachmentRecord {
        name,
        media_type,
        log_time,
        create_time,
        data,
    })
}
