//! Reading an MCAP file's data section as it is on disk, record by record and chunk by chunk,
//! without its summary: what `bag info --verify` checks and `bag reindex` recovers from.
//!
//! A chunk is taken whole or not at all: it is decompressed and its CRC checked before any of
//! its records is used, so a damaged chunk is reported with its offset and skipped. A record
//! that runs past the end of the file, or bytes that are no record, end the readable data
//! unless a later chunk that checks out is found (a damaged length field); what is left is an
//! interrupted recording's unfinished last chunk.
//!
//! Memory is bounded by the file: a chunk may not claim more decompressed bytes than its
//! compressed size allows (`MAX_EXPANSION`) nor more than `MAX_CHUNK_BYTES`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mcap::records::{op, MessageHeader};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::MAGIC;

use crate::records;
use crate::{BagError, TopicInfo};

/// The largest decompressed chunk read: far above rosbag2's and our chunk sizes (4 MiB; a
/// chunk holding one large image is that image's size), far below a corrupt 64-bit size.
const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// Decompressed bytes per compressed byte, at most: a zstd block of 128 KiB can be a 4-byte RLE
/// block (3 header bytes + 1), so 32768; LZ4 reaches about 255.
const MAX_EXPANSION: u64 = 1 << 15;

/// Opcode and length in front of every record.
const RECORD_HEADER: usize = 1 + 8;

/// A part of a file that could not be read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    /// Byte offset of the chunk or record in the file.
    pub offset: u64,
    pub reason: String,
}

/// What a scan of one MCAP file found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileCheck {
    pub path: PathBuf,
    pub size_bytes: u64,
    /// Chunks read whole (CRC checked where the writer stored one).
    pub chunks: u64,
    /// The compression of the first chunk read (`zstd`, `lz4`; empty for none).
    pub compression: String,
    /// Messages read, on channels whose definition was read.
    pub messages: u64,
    /// Chunks and records that could not be read and were skipped.
    pub corrupt: Vec<Damage>,
    /// Where the readable data ends when the file does not run to its data end record: the
    /// start of an interrupted recording's unfinished chunk, or of unreadable bytes.
    pub unreadable_tail: Option<Damage>,
    /// Messages whose channel definition was lost (in a damaged chunk).
    pub messages_without_channel: u64,
    /// The summary's message count; `None` without a readable summary with statistics.
    pub summary_messages: Option<u64>,
    /// Why the summary could not be read, when there is a data end record but no summary.
    pub summary_problem: Option<String>,
    /// Per topic, sorted by name, with the messages counted here.
    pub topics: Vec<TopicInfo>,
    /// First and last message log times (0 without messages).
    pub start_ns: u64,
    pub end_ns: u64,
}

impl FileCheck {
    /// Every message readable and the summary agreeing with them.
    pub fn is_intact(&self) -> bool {
        self.corrupt.is_empty() && self.unreadable_tail.is_none() && self.messages_without_channel == 0 && self.summary_messages == Some(self.messages)
    }

    /// The lines `bag info --verify` prints for this file.
    pub fn report(&self) -> String {
        let name = self.path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
        let chunks = if self.chunks == 1 { "chunk" } else { "chunks" };
        let mut s = format!("{name}: {} messages in {} {chunks}, {} bytes\n", self.messages, self.chunks, self.size_bytes);
        for d in &self.corrupt {
            s.push_str(&format!("  corrupt at offset {}: {} (skipped)\n", d.offset, d.reason));
        }
        if let Some(d) = &self.unreadable_tail {
            s.push_str(&format!("  unreadable from offset {} to the end ({} bytes): {}\n", d.offset, self.size_bytes - d.offset, d.reason));
        }
        if self.messages_without_channel > 0 {
            s.push_str(&format!("  {} messages on channels whose definition is lost (dropped)\n", self.messages_without_channel));
        }
        match (self.summary_messages, &self.summary_problem) {
            (Some(n), _) if n == self.messages => s.push_str("  summary: agrees\n"),
            (Some(n), _) => s.push_str(&format!("  summary: says {n} messages, the data holds {}\n", self.messages)),
            (None, Some(p)) => s.push_str(&format!("  summary: unreadable: {p}\n")),
            (None, None) => s.push_str("  summary: none (an interrupted recording?)\n"),
        }
        s.push_str(if self.is_intact() { "  intact\n" } else { "  damaged: `robopack bag reindex` rebuilds a readable bag from what is left\n" });
        s
    }
}

/// A schema as read from the file.
#[derive(Debug, Clone)]
pub(crate) struct ScannedSchema {
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

/// A channel as read from the file, with its schema when that was read too.
#[derive(Debug, Clone)]
pub(crate) struct ScannedChannel {
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
    pub schema: Option<ScannedSchema>,
}

impl ScannedChannel {
    fn topic_info(&self, message_count: u64) -> TopicInfo {
        TopicInfo {
            name: self.topic.clone(),
            type_name: self.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
            serialization_format: self.message_encoding.clone(),
            message_count,
            offered_qos_profiles: self.metadata.get("offered_qos_profiles").cloned().unwrap_or_default(),
            type_hash: self.metadata.get("topic_type_hash").cloned().unwrap_or_default(),
        }
    }
}

/// The records a scan keeps (the others: headers, indexes, metadata, attachments, are not
/// needed to read messages).
enum Kept {
    Schema { id: u16, schema: ScannedSchema },
    Channel { id: u16, schema_id: u16, topic: String, message_encoding: String, metadata: BTreeMap<String, String> },
    Message { header: MessageHeader, data: Vec<u8> },
}

fn keep(opcode: u8, body: &[u8]) -> Result<Option<Kept>, String> {
    Ok(Some(match opcode {
        op::SCHEMA => {
            let r = records::schema(body)?;
            Kept::Schema { id: r.id, schema: ScannedSchema { name: r.name, encoding: r.encoding, data: r.data } }
        }
        op::CHANNEL => {
            let r = records::channel(body)?;
            Kept::Channel { id: r.id, schema_id: r.schema_id, topic: r.topic, message_encoding: r.message_encoding, metadata: r.metadata }
        }
        op::MESSAGE => {
            let (header, data) = records::message(body)?;
            Kept::Message { header, data: data.to_vec() }
        }
        _ => return Ok(None),
    }))
}

/// The kept records of one chunk record (`record` = opcode, length and body), or why the
/// chunk cannot be read.
fn read_chunk(record: &[u8]) -> Result<(String, Vec<Kept>), String> {
    // Checked here first: the sans-io reader parses the same header, allocating its string.
    let header = records::chunk_header(&record[RECORD_HEADER..])?;
    let limit = match header.compression.as_str() {
        "" => header.compressed_size,
        "zstd" | "lz4" => header.compressed_size.saturating_mul(MAX_EXPANSION).min(MAX_CHUNK_BYTES),
        other => return Err(format!("unknown compression '{other}'")),
    };
    if header.uncompressed_size > limit {
        return Err(format!("claims {} decompressed bytes from {} compressed ({})", header.uncompressed_size, header.compressed_size, header.compression));
    }
    // The sans-io reader checks the CRC over the whole decompressed chunk before it yields a
    // record, and bounds every buffer by the record length limit.
    let options = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_validate_chunk_crcs(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(limit.max(record.len() as u64) as usize);
    let mut reader = LinearReader::new_with_options(options);
    let mut input = record;
    let mut kept = Vec::new();
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| e.to_string())? {
            LinearReadEvent::ReadRequest(n) => {
                let n = n.min(input.len());
                reader.insert(n).copy_from_slice(&input[..n]);
                reader.notify_read(n);
                input = &input[n..];
            }
            LinearReadEvent::Record { opcode, data } => {
                if opcode == op::CHUNK {
                    return Err("a chunk inside a chunk".into());
                }
                kept.extend(keep(opcode, data)?);
            }
        }
    }
    Ok((header.compression, kept))
}

/// The length of the record at `pos` when one fits in the file there.
fn record_len(buf: &[u8], pos: usize) -> Option<usize> {
    let rest = buf.get(pos..)?;
    if rest.len() < RECORD_HEADER {
        return None;
    }
    let len = u64::from_le_bytes(rest[1..RECORD_HEADER].try_into().expect("8 bytes"));
    (len <= (rest.len() - RECORD_HEADER) as u64).then(|| RECORD_HEADER + len as usize)
}

/// The next offset after `from` where a chunk that reads whole starts, or a data end record.
fn resync(buf: &[u8], from: usize) -> Option<usize> {
    (from..buf.len()).find(|&p| match (buf[p], record_len(buf, p)) {
        (op::CHUNK, Some(len)) => read_chunk(&buf[p..p + len]).is_ok(),
        // A data end record holds one u32 (the data section CRC).
        (op::DATA_END, Some(len)) => len == RECORD_HEADER + 4,
        _ => false,
    })
}

/// What a scan accumulates.
struct Scan<'f> {
    on_message: &'f mut dyn FnMut(&ScannedChannel, &MessageHeader, &[u8]),
    schemas: BTreeMap<u16, ScannedSchema>,
    channels: BTreeMap<u16, ScannedChannel>,
    counts: BTreeMap<u16, u64>,
    messages: u64,
    without_channel: u64,
    bounds: Option<(u64, u64)>,
}

impl Scan<'_> {
    fn take(&mut self, k: Kept) {
        match k {
            Kept::Schema { id, schema } => {
                // Schema id 0 means "no schema"; a redefinition keeps the first.
                if id != 0 {
                    self.schemas.entry(id).or_insert(schema);
                }
            }
            Kept::Channel { id, schema_id, topic, message_encoding, metadata } => {
                let schema = self.schemas.get(&schema_id).cloned();
                self.channels.entry(id).or_insert(ScannedChannel { topic, message_encoding, metadata, schema });
            }
            Kept::Message { header, data } => match self.channels.get(&header.channel_id) {
                Some(c) => {
                    (self.on_message)(c, &header, &data);
                    *self.counts.entry(header.channel_id).or_insert(0) += 1;
                    self.messages += 1;
                    let t = header.log_time;
                    self.bounds = Some(self.bounds.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
                }
                None => self.without_channel += 1,
            },
        }
    }
}

/// Scans `buf`, the bytes of the MCAP file `path`, calling `on_message` for every message read
/// (in file order) with its channel. Fails only when `buf` is not an MCAP file at all.
pub(crate) fn scan(path: &Path, buf: &[u8], on_message: &mut dyn FnMut(&ScannedChannel, &MessageHeader, &[u8])) -> Result<FileCheck, BagError> {
    if !buf.starts_with(MAGIC) {
        return Err(BagError::Mcap { path: path.display().to_string(), reason: "not an MCAP file (no magic number at the start)".into() });
    }
    let mut s = Scan { on_message, schemas: BTreeMap::new(), channels: BTreeMap::new(), counts: BTreeMap::new(), messages: 0, without_channel: 0, bounds: None };
    let (mut chunks, mut corrupt, mut tail) = (0u64, Vec::new(), None);
    let mut compression: Option<String> = None;
    let mut data_end = false;
    let mut pos = MAGIC.len();
    while pos < buf.len() {
        let opcode = buf[pos];
        // Opcodes 0x01..=0x0F are the specification's; a record that does not fit, or an
        // unknown opcode where a record should start, is damage (or the unfinished end).
        let len = match record_len(buf, pos) {
            Some(len) if (op::HEADER..=op::DATA_END).contains(&opcode) => len,
            found => {
                let reason = match found {
                    None if buf.len() - pos < RECORD_HEADER => "an incomplete record header".to_string(),
                    None => "a record that runs past the end of the file".to_string(),
                    Some(_) => format!("no record here (opcode {opcode:#04x})"),
                };
                match resync(buf, pos + 1) {
                    Some(next) => {
                        corrupt.push(Damage { offset: pos as u64, reason: format!("{reason}; {} bytes skipped", next - pos) });
                        pos = next;
                        continue;
                    }
                    None => {
                        tail = Some(Damage { offset: pos as u64, reason });
                        break;
                    }
                }
            }
        };
        let record = &buf[pos..pos + len];
        match opcode {
            op::DATA_END => {
                data_end = true;
                break;
            }
            // A footer without a data end record: the data section ends here all the same.
            op::FOOTER => {
                data_end = true;
                break;
            }
            op::CHUNK => match read_chunk(record) {
                Ok((c, kept)) => {
                    chunks += 1;
                    compression.get_or_insert(c);
                    kept.into_iter().for_each(|k| s.take(k));
                }
                Err(reason) => corrupt.push(Damage { offset: pos as u64, reason: format!("chunk: {reason}") }),
            },
            _ => match keep(opcode, &record[RECORD_HEADER..]) {
                Ok(kept) => kept.into_iter().for_each(|k| s.take(k)),
                Err(reason) => corrupt.push(Damage { offset: pos as u64, reason: format!("record {opcode:#04x}: {reason}") }),
            },
        }
        pos += len;
    }
    if !data_end && tail.is_none() {
        tail = Some(Damage { offset: buf.len() as u64, reason: "the file ends before its data end record".into() });
    }
    let (summary_messages, summary_problem) = if data_end { read_summary_count(buf) } else { (None, None) };
    let mut topics: BTreeMap<String, TopicInfo> = BTreeMap::new();
    for (id, c) in &s.channels {
        let n = s.counts.get(id).copied().unwrap_or(0);
        topics.entry(c.topic.clone()).and_modify(|t| t.message_count += n).or_insert_with(|| c.topic_info(n));
    }
    let (start_ns, end_ns) = s.bounds.unwrap_or((0, 0));
    Ok(FileCheck {
        path: path.to_path_buf(),
        size_bytes: buf.len() as u64,
        chunks,
        compression: compression.unwrap_or_default(),
        messages: s.messages,
        corrupt,
        unreadable_tail: tail,
        messages_without_channel: s.without_channel,
        summary_messages,
        summary_problem,
        topics: topics.into_values().collect(),
        start_ns,
        end_ns,
    })
}

/// The summary's message count, or why there is none.
fn read_summary_count(buf: &[u8]) -> (Option<u64>, Option<String>) {
    match records::summary(buf) {
        Ok(Some(s)) => match s.statistics {
            Some(stats) => (Some(stats.message_count), None),
            None => (None, Some("no statistics record".into())),
        },
        Ok(None) => (None, Some("no summary section".into())),
        Err(e) => (None, Some(e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BagWriter, WriterOptions};
    use msgs::qos;
    use msgs::std_msgs::String as RosString;

    /// A bag of `n` strings on /chatter, one chunk per `per_chunk` messages (flushed), its MCAP
    /// bytes and the chunk offsets.
    fn bag(dir: &Path, n: usize, per_chunk: usize, compress: bool) -> Vec<u8> {
        let mut w = BagWriter::create(dir, WriterOptions { compress, ..Default::default() }).unwrap();
        for i in 0..n {
            w.write("/chatter", &qos::RELIABLE, 1_000 + i as u64, &RosString { data: format!("message {i}") }).unwrap();
            if (i + 1) % per_chunk == 0 {
                w.flush().unwrap();
            }
        }
        w.finish().unwrap();
        std::fs::read(dir.join(format!("{}_0.mcap", dir.file_name().unwrap().to_string_lossy()))).unwrap()
    }

    fn chunk_offsets(buf: &[u8]) -> Vec<usize> {
        let mut pos = MAGIC.len();
        let mut out = Vec::new();
        while let Some(len) = record_len(buf, pos) {
            if buf[pos] == op::CHUNK {
                out.push(pos);
            }
            pos += len;
        }
        out
    }

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rosbag2_scan_{name}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn check(buf: &[u8]) -> FileCheck {
        scan(Path::new("x.mcap"), buf, &mut |_, _, _| {}).unwrap()
    }

    #[test]
    fn an_intact_file_reads_whole_and_agrees_with_its_summary() {
        // 10 messages flushed every 4: chunks of 4, 4 and 2.
        let d = tmp("intact");
        let buf = bag(&d, 10, 4, true);
        let c = check(&buf);
        assert_eq!((c.messages, c.chunks, c.summary_messages), (10, 3, Some(10)));
        assert!(c.is_intact(), "{}", c.report());
        assert_eq!((c.start_ns, c.end_ns), (1_000, 1_009));
        assert_eq!(c.topics[0].message_count, 10);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_truncated_file_reads_up_to_its_last_complete_chunk() {
        // Cut in the middle of the third chunk: the first two (8 messages) remain.
        let d = tmp("truncated");
        let buf = bag(&d, 10, 4, true);
        let third = chunk_offsets(&buf)[2];
        let c = check(&buf[..third + 20]);
        assert_eq!((c.messages, c.chunks), (8, 2));
        assert_eq!(c.unreadable_tail.as_ref().map(|t| t.offset), Some(third as u64));
        assert!(!c.is_intact());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_corrupt_chunk_is_reported_by_offset_and_skipped() {
        // A byte of the second chunk's uncompressed records changed: its CRC fails; 4 + 2 remain.
        let d = tmp("corrupt");
        let mut buf = bag(&d, 10, 4, false);
        let second = chunk_offsets(&buf)[1];
        let last = record_len(&buf, second).unwrap() - 1;
        buf[second + last] ^= 0xff;
        let c = check(&buf);
        assert_eq!(c.messages, 6);
        assert_eq!(c.corrupt.len(), 1, "{}", c.report());
        assert_eq!(c.corrupt[0].offset, second as u64);
        assert!(c.corrupt[0].reason.contains("CRC"), "{}", c.corrupt[0].reason);
        assert_eq!(c.summary_messages, Some(10));
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_damaged_length_resynchronises_on_the_next_chunk() {
        // The second chunk's length set huge: it is skipped up to the third chunk (2 messages).
        let d = tmp("length");
        let mut buf = bag(&d, 10, 4, true);
        let offsets = chunk_offsets(&buf);
        buf[offsets[1] + 1..offsets[1] + 9].copy_from_slice(&u64::MAX.to_le_bytes());
        let c = check(&buf);
        assert_eq!(c.messages, 6, "{}", c.report());
        assert_eq!(c.corrupt[0].offset, offsets[1] as u64);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_chunk_claiming_a_huge_size_is_refused_before_allocating() {
        // 2^40 decompressed bytes from a few hundred compressed: more than MAX_EXPANSION allows.
        let d = tmp("huge");
        let mut buf = bag(&d, 4, 4, true);
        let first = chunk_offsets(&buf)[0];
        // Chunk body: message_start_time u64, message_end_time u64, uncompressed_size u64, ...
        let at = first + RECORD_HEADER + 16;
        buf[at..at + 8].copy_from_slice(&(1u64 << 40).to_le_bytes());
        let c = check(&buf);
        assert_eq!(c.messages, 0);
        assert!(c.corrupt[0].reason.contains("claims"), "{}", c.report());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
