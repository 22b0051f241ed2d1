//! The records the reader interprets beyond their framing: schemas and channels, which name
//! what the messages on a channel are, and attachments.

use std::collections::HashMap;

use mcap::records::{Channel, Record, SchemaHeader, op};

use super::{AttachmentRecord, ChannelInfo};

/// Schema id → (name, encoding): the name is the protobuf message's full name.
pub(super) type Schemas = HashMap<u16, (String, String)>;

/// A schema or a channel record.
pub(super) enum Naming {
    Schema(SchemaHeader),
    Channel(Channel),
}

/// The schema or channel a record of `opcode` holds; `None` for any other record. The one place
/// the reader parses them: in the data section, in chunks and in the summary.
pub(super) fn naming(opcode: u8, body: &[u8]) -> Result<Option<Naming>, String> {
    let what = match opcode {
        op::SCHEMA => "schema",
        op::CHANNEL => "channel",
        _ => return Ok(None),
    };
    match mcap::parse_record(opcode, body) {
        Ok(Record::Schema { header, .. }) => Ok(Some(Naming::Schema(header))),
        Ok(Record::Channel(c)) => Ok(Some(Naming::Channel(c))),
        Ok(_) => Ok(None),
        Err(e) => Err(format!("{what} record: {e}")),
    }
}

impl ChannelInfo {
    /// A channel with its schema's name and encoding (empty when the schema is unknown).
    pub(super) fn new(c: Channel, schemas: &Schemas, message_count: Option<u64>) -> ChannelInfo {
        let (schema_name, schema_encoding) = schemas.get(&c.schema_id).cloned().unwrap_or_default();
        ChannelInfo {
            id: c.id,
            topic: c.topic,
            schema_name,
            schema_encoding,
            message_encoding: c.message_encoding,
            message_count,
        }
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
