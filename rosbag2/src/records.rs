//! The MCAP records the reader needs, parsed with every length checked against the bytes that
//! are there before anything is allocated. The `mcap` crate's parsers allocate a string's
//! declared length first (a corrupt 32-bit length asks for up to 4 GiB; found by fuzzing), so
//! the records that hold strings or maps are parsed here; `mcap` is used for decompression and
//! CRCs of chunks whose header has been checked here.

use std::collections::BTreeMap;

/// Reads little-endian fields from a record body; every read fails past the end.
pub(crate) struct Fields<'a> {
    rest: &'a [u8],
}

type Parsed<T> = Result<T, String>;

impl<'a> Fields<'a> {
    pub fn new(body: &'a [u8]) -> Fields<'a> {
        Fields { rest: body }
    }

    fn take(&mut self, n: usize, what: &str) -> Parsed<&'a [u8]> {
        if n > self.rest.len() {
            return Err(format!("{what}: {n} bytes declared, {} left in the record", self.rest.len()));
        }
        let (head, tail) = self.rest.split_at(n);
        self.rest = tail;
        Ok(head)
    }

    pub fn u16(&mut self) -> Parsed<u16> {
        Ok(u16::from_le_bytes(self.take(2, "u16")?.try_into().expect("2 bytes")))
    }

    pub fn u32(&mut self) -> Parsed<u32> {
        Ok(u32::from_le_bytes(self.take(4, "u32")?.try_into().expect("4 bytes")))
    }

    pub fn u64(&mut self) -> Parsed<u64> {
        Ok(u64::from_le_bytes(self.take(8, "u64")?.try_into().expect("8 bytes")))
    }

    /// A u32-length-prefixed byte string.
    pub fn bytes32(&mut self, what: &str) -> Parsed<&'a [u8]> {
        let n = self.u32()? as usize;
        self.take(n, what)
    }

    pub fn string(&mut self, what: &str) -> Parsed<String> {
        String::from_utf8(self.bytes32(what)?.to_vec()).map_err(|_| format!("{what}: not UTF-8"))
    }

    /// A map: a u32 byte length, then entries read by `entry` until those bytes are used up.
    fn map<K: Ord, V>(&mut self, what: &str, entry: impl Fn(&mut Fields<'a>) -> Parsed<(K, V)>) -> Parsed<BTreeMap<K, V>> {
        let mut inner = Fields::new(self.bytes32(what)?);
        let mut out = BTreeMap::new();
        while !inner.rest.is_empty() {
            let (k, v) = entry(&mut inner)?;
            out.insert(k, v);
        }
        Ok(out)
    }

    pub fn rest(self) -> &'a [u8] {
        self.rest
    }
}

pub(crate) struct SchemaRecord {
    pub id: u16,
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

pub(crate) fn schema(body: &[u8]) -> Parsed<SchemaRecord> {
    let mut f = Fields::new(body);
    Ok(SchemaRecord { id: f.u16()?, name: f.string("schema name")?, encoding: f.string("schema encoding")?, data: f.bytes32("schema data")?.to_vec() })
}

pub(crate) struct ChannelRecord {
    pub id: u16,
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

pub(crate) fn channel(body: &[u8]) -> Parsed<ChannelRecord> {
    let mut f = Fields::new(body);
    Ok(ChannelRecord {
        id: f.u16()?,
        schema_id: f.u16()?,
        topic: f.string("topic")?,
        message_encoding: f.string("message encoding")?,
        metadata: f.map("channel metadata", |e| Ok((e.string("metadata key")?, e.string("metadata value")?)))?,
    })
}

/// A message record: its header fields and its data.
pub(crate) fn message(body: &[u8]) -> Parsed<(mcap::records::MessageHeader, &[u8])> {
    let mut f = Fields::new(body);
    let header = mcap::records::MessageHeader { channel_id: f.u16()?, sequence: f.u32()?, log_time: f.u64()?, publish_time: f.u64()? };
    Ok((header, f.rest()))
}

pub(crate) struct ChunkHeader {
    pub uncompressed_size: u64,
    pub compression: String,
    pub compressed_size: u64,
}

/// The header of a chunk record; its compressed records must fit in the body.
pub(crate) fn chunk_header(body: &[u8]) -> Parsed<ChunkHeader> {
    let mut f = Fields::new(body);
    let (_start, _end) = (f.u64()?, f.u64()?);
    let uncompressed_size = f.u64()?;
    let _crc = f.u32()?;
    let compression = f.string("chunk compression")?;
    let compressed_size = f.u64()?;
    if compressed_size > f.rest.len() as u64 {
        return Err(format!("chunk: {compressed_size} compressed bytes declared, {} in the record", f.rest.len()));
    }
    Ok(ChunkHeader { uncompressed_size, compression, compressed_size })
}

pub(crate) struct StatisticsRecord {
    pub message_count: u64,
    pub message_start_time: u64,
    pub message_end_time: u64,
    pub channel_message_counts: BTreeMap<u16, u64>,
}

pub(crate) fn statistics(body: &[u8]) -> Parsed<StatisticsRecord> {
    let mut f = Fields::new(body);
    let message_count = f.u64()?;
    let (_schemas, _channels, _attachments, _metadata, _chunks) = (f.u16()?, f.u32()?, f.u32()?, f.u32()?, f.u32()?);
    Ok(StatisticsRecord { message_count, message_start_time: f.u64()?, message_end_time: f.u64()?, channel_message_counts: f.map("channel message counts", |e| Ok((e.u16()?, e.u64()?)))? })
}

/// The summary section's schemas, channels and statistics.
pub(crate) struct Summary {
    pub schemas: BTreeMap<u16, SchemaRecord>,
    /// By id; a repeated id keeps the first.
    pub channels: BTreeMap<u16, ChannelRecord>,
    pub statistics: Option<StatisticsRecord>,
}

impl Summary {
    /// The type name of a channel's schema (empty without one).
    pub fn type_name(&self, channel: &ChannelRecord) -> String {
        self.schemas.get(&channel.schema_id).map(|s| s.name.clone()).unwrap_or_default()
    }
}

/// Opcode and length in front of every record; the footer's body is 20 bytes.
const RECORD_HEADER: usize = 1 + 8;
const FOOTER_LEN: usize = RECORD_HEADER + 20;

/// The summary of a complete MCAP file (`None` for a file whose footer says it has none), or
/// why there is no readable one (no footer at the end: an interrupted recording). The summary
/// CRC is not checked; every record in it is parsed with its lengths checked.
pub(crate) fn summary(buf: &[u8]) -> Parsed<Option<Summary>> {
    let magic = mcap::MAGIC;
    if buf.len() < 2 * magic.len() + FOOTER_LEN || !buf.ends_with(magic) {
        return Err("no footer and end magic at the end of the file".into());
    }
    let footer_at = buf.len() - magic.len() - FOOTER_LEN;
    let footer = &buf[footer_at..footer_at + FOOTER_LEN];
    if footer[0] != mcap::records::op::FOOTER || footer[1..RECORD_HEADER] != 20u64.to_le_bytes() {
        return Err("no footer record before the end magic".into());
    }
    let mut f = Fields::new(&footer[RECORD_HEADER..]);
    let summary_start = f.u64()?;
    if summary_start == 0 {
        return Ok(None);
    }
    if summary_start < magic.len() as u64 || summary_start > footer_at as u64 {
        return Err(format!("the footer puts the summary at offset {summary_start}, outside the file"));
    }
    let mut out = Summary { schemas: BTreeMap::new(), channels: BTreeMap::new(), statistics: None };
    let section = &buf[summary_start as usize..footer_at];
    let mut pos = 0;
    while pos < section.len() {
        let mut f = Fields::new(&section[pos..]);
        let opcode = f.take(1, "opcode")?[0];
        let len = f.u64()?.try_into().unwrap_or(usize::MAX);
        let body = f.take(len, "summary record")?;
        match opcode {
            mcap::records::op::SCHEMA => {
                let s = schema(body)?;
                out.schemas.entry(s.id).or_insert(s);
            }
            mcap::records::op::CHANNEL => {
                let c = channel(body)?;
                out.channels.entry(c.id).or_insert(c);
            }
            mcap::records::op::STATISTICS => out.statistics = Some(statistics(body)?),
            _ => {}
        }
        pos += RECORD_HEADER + body.len();
    }
    Ok(Some(out))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_string_longer_than_its_record_is_an_error_not_an_allocation() {
        // Channel id 1, schema 1, topic declared 0xF000_0000 bytes long with 3 there.
        let mut body = vec![1, 0, 1, 0];
        body.extend_from_slice(&0xF000_0000u32.to_le_bytes());
        body.extend_from_slice(b"/ab");
        let e = channel(&body).err().expect("rejected");
        assert!(e.contains("topic") && e.contains("4026531840 bytes declared, 3 left"), "{e}");
    }

    #[test]
    fn a_channel_reads_back() {
        // id 3, schema 2, "/t", "cdr", {"k": "v"}: the map is 4 + 1 + 4 + 1 = 10 bytes.
        let mut body = vec![3, 0, 2, 0, 2, 0, 0, 0, b'/', b't', 3, 0, 0, 0, b'c', b'd', b'r', 10, 0, 0, 0];
        body.extend_from_slice(&[1, 0, 0, 0, b'k', 1, 0, 0, 0, b'v']);
        let c = channel(&body).unwrap();
        assert_eq!((c.id, c.schema_id, c.topic.as_str(), c.message_encoding.as_str()), (3, 2, "/t", "cdr"));
        assert_eq!(c.metadata.get("k").map(String::as_str), Some("v"));
    }
}
