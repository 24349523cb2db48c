//! Reading bags: a bag directory (files from `metadata.yaml`, else every `.mcap` in it) or a
//! single `.mcap` file. Counts and times come from the MCAP summary when there is one, and from
//! a scan of the messages otherwise.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;

use crate::metadata::MetadataFile;
use crate::records;
use crate::scan::ScannedChannel;
use crate::{BagError, BagInfo, FileCheck, TopicInfo};

/// One message as stored: the CDR payload with its encapsulation header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawMessage {
    pub topic: String,
    pub type_name: String,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    pub data: Vec<u8>,
}

/// An opened bag.
pub struct Bag {
    root: PathBuf,
    files: Vec<PathBuf>,
    metadata: Option<MetadataFile>,
}

impl Bag {
    pub fn open(path: &Path) -> Result<Bag, BagError> {
        let invalid = |reason: &str| BagError::Invalid { path: path.display().to_string(), reason: reason.into() };
        if path.is_file() {
            return Ok(Bag { root: path.to_path_buf(), files: vec![path.to_path_buf()], metadata: None });
        }
        if !path.is_dir() {
            return Err(invalid("no such bag (expected a bag directory or an .mcap file)"));
        }
        let meta_path = path.join("metadata.yaml");
        let metadata = match std::fs::read_to_string(&meta_path) {
            Ok(text) => Some(MetadataFile::from_yaml(&text).map_err(|e| BagError::Invalid { path: meta_path.display().to_string(), reason: e })?),
            Err(_) => None,
        };
        let mut files: Vec<PathBuf> = match &metadata {
            Some(m) if !m.rosbag2_bagfile_information.relative_file_paths.is_empty() => {
                m.rosbag2_bagfile_information.relative_file_paths.iter().map(|f| path.join(f)).collect()
            }
            _ => std::fs::read_dir(path)
                .map_err(|source| BagError::Io { path: path.display().to_string(), source })?
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.extension().and_then(|e| e.to_str()) == Some("mcap"))
                .collect(),
        };
        files.sort();
        if files.is_empty() {
            return Err(invalid("no .mcap file in the bag directory"));
        }
        if let Some(missing) = files.iter().find(|f| !f.is_file()) {
            return Err(BagError::Invalid { path: missing.display().to_string(), reason: "listed in metadata.yaml but missing".into() });
        }
        if files.iter().any(|f| f.extension().and_then(|e| e.to_str()) != Some("mcap")) {
            return Err(invalid("only the mcap storage is supported (this bag lists other files)"));
        }
        Ok(Bag { root: path.to_path_buf(), files, metadata })
    }

    fn read_file(path: &Path) -> Result<Vec<u8>, BagError> {
        std::fs::read(path).map_err(|source| BagError::Io { path: path.display().to_string(), source })
    }

    /// Topics, types, counts, times.
    pub fn info(&self) -> Result<BagInfo, BagError> {
        let mut topics: BTreeMap<String, TopicInfo> = BTreeMap::new();
        let (mut start, mut end, mut count, mut size) = (u64::MAX, 0u64, 0u64, 0u64);
        for f in &self.files {
            let buf = Self::read_file(f)?;
            size += buf.len() as u64;
            // An interrupted recording ends without a footer; say how to recover it.
            let summary = records::summary(&buf)
                .map_err(|e| BagError::Mcap { path: f.display().to_string(), reason: format!("{e} (no readable summary: an interrupted recording? `robopack bag reindex` rebuilds it)") })?;
            match summary {
                Some(s) if s.statistics.is_some() => {
                    let stats = s.statistics.as_ref().expect("checked above");
                    for ch in s.channels.values() {
                        let t = topics.entry(ch.topic.clone()).or_insert_with(|| TopicInfo {
                            name: ch.topic.clone(),
                            type_name: s.type_name(ch),
                            serialization_format: ch.message_encoding.clone(),
                            message_count: 0,
                            offered_qos_profiles: ch.metadata.get("offered_qos_profiles").cloned().unwrap_or_default(),
                            type_hash: ch.metadata.get("topic_type_hash").cloned().unwrap_or_default(),
                        });
                        t.message_count += stats.channel_message_counts.get(&ch.id).copied().unwrap_or(0);
                    }
                    if stats.message_count > 0 {
                        start = start.min(stats.message_start_time);
                        end = end.max(stats.message_end_time);
                    }
                    count += stats.message_count;
                }
                _ => {
                    // A complete file without a summary: count by reading every chunk.
                    let check = Self::read_whole(f, &buf, &mut |_, _, _| {})?;
                    for t in check.topics {
                        topics.entry(t.name.clone()).and_modify(|e| e.message_count += t.message_count).or_insert(t);
                    }
                    if check.messages > 0 {
                        start = start.min(check.start_ns);
                        end = end.max(check.end_ns);
                    }
                    count += check.messages;
                }
            }
        }
        if count == 0 {
            start = 0;
        }
        let meta = self.metadata.as_ref().map(|m| &m.rosbag2_bagfile_information);
        // Topics that rosbag2 declared but never saw a message on are listed in metadata.yaml.
        if let Some(m) = meta {
            for t in &m.topics_with_message_count {
                let tm = &t.topic_metadata;
                topics.entry(tm.name.clone()).or_insert_with(|| TopicInfo {
                    name: tm.name.clone(),
                    type_name: tm.type_name.clone(),
                    serialization_format: tm.serialization_format.clone(),
                    message_count: 0,
                    offered_qos_profiles: tm.offered_qos_profiles.clone(),
                    type_hash: tm.type_description_hash.clone(),
                });
            }
        }
        Ok(BagInfo {
            files: self.files.iter().map(|f| f.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default()).collect(),
            size_bytes: size,
            storage_identifier: meta.map(|m| m.storage_identifier.clone()).filter(|s| !s.is_empty()).unwrap_or_else(|| "mcap".into()),
            ros_distro: meta.map(|m| m.ros_distro.clone()).unwrap_or_default(),
            start_ns: start,
            end_ns: end,
            message_count: count,
            topics: topics.into_values().collect(),
        })
    }

    /// Every message, in log-time order (ties keep file order).
    pub fn messages(&self) -> Result<Vec<RawMessage>, BagError> {
        let mut out = Vec::new();
        for f in &self.files {
            let buf = Self::read_file(f)?;
            Self::read_whole(f, &buf, &mut |channel, header, data| {
                out.push(RawMessage {
                    topic: channel.topic.clone(),
                    type_name: channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
                    log_time_ns: header.log_time,
                    publish_time_ns: header.publish_time,
                    data: data.to_vec(),
                });
            })?;
        }
        out.sort_by_key(|m| m.log_time_ns);
        Ok(out)
    }

    /// Reads every message of the file `path` (its bytes `buf`) in file order, chunk by chunk
    /// with bounded memory (`scan`); any damage is an error naming where it is.
    fn read_whole(path: &Path, buf: &[u8], each: &mut dyn FnMut(&ScannedChannel, &MessageHeader, &[u8])) -> Result<FileCheck, BagError> {
        let check = crate::scan::scan(path, buf, each)?;
        let damage = check.corrupt.first().or(check.unreadable_tail.as_ref());
        let reason = match damage {
            Some(d) => format!("damaged at offset {}: {}", d.offset, d.reason),
            None if check.messages_without_channel > 0 => format!("{} messages on channels whose definition is lost", check.messages_without_channel),
            None => return Ok(check),
        };
        Err(BagError::Mcap { path: path.display().to_string(), reason: format!("{reason} (`robopack bag info --verify` lists the damage; `robopack bag reindex` recovers the rest)") })
    }

    /// Reads every chunk of every file (decompressed, CRC checked) without trusting the
    /// summary, and reports what is damaged, by offset.
    pub fn verify(&self) -> Result<Vec<FileCheck>, BagError> {
        self.files.iter().map(|f| crate::scan::scan(f, &Self::read_file(f)?, &mut |_, _, _| {})).collect()
    }

    /// The bag's path as opened.
    pub fn path(&self) -> &Path {
        &self.root
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BagWriter, WriterOptions};
    use msgs::qos;
    use msgs::std_msgs::String as RosString;

    #[test]
    fn a_summary_string_longer_than_the_file_is_an_error_not_an_allocation() {
        // The summary repeats the channel: its topic's u32 length (just before "/chatter", last
        // occurrence) set to 0xF000_0000. mcap's own parser allocated that (found by fuzzing).
        let d = std::env::temp_dir().join(format!("rosbag2_reader_summary_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        let mut w = BagWriter::create(&d, WriterOptions::default()).unwrap();
        w.write("/chatter", &qos::RELIABLE, 5, &RosString { data: "hi".into() }).unwrap();
        w.finish().unwrap();
        let file = d.join(format!("{}_0.mcap", d.file_name().unwrap().to_string_lossy()));
        let mut buf = std::fs::read(&file).unwrap();
        let at = buf.windows(8).rposition(|w| w == b"/chatter").unwrap();
        buf[at - 4..at].copy_from_slice(&0xF000_0000u32.to_le_bytes());
        std::fs::write(&file, &buf).unwrap();
        let e = Bag::open(&file).unwrap().info().unwrap_err().to_string();
        assert!(e.contains("topic: 4026531840 bytes declared"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
