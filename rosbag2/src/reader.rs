//! Reading bags: a bag directory (files from `metadata.yaml`, else every `.mcap` in it) or a
//! single `.mcap` file. Counts and times come from the MCAP summary when there is one, and from
//! a scan of the messages otherwise.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mcap::read::{MessageStream, Summary};

use crate::metadata::MetadataFile;
use crate::{BagError, BagInfo, TopicInfo};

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
            let mcap_err = |e: mcap::McapError| BagError::Mcap { path: f.display().to_string(), reason: e.to_string() };
            let summary = Summary::read(&buf).map_err(mcap_err)?;
            let mut add_channel = |ch: &mcap::Channel, n: u64| {
                let t = topics.entry(ch.topic.clone()).or_insert_with(|| TopicInfo {
                    name: ch.topic.clone(),
                    type_name: ch.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
                    serialization_format: ch.message_encoding.clone(),
                    message_count: 0,
                    offered_qos_profiles: ch.metadata.get("offered_qos_profiles").cloned().unwrap_or_default(),
                    type_hash: ch.metadata.get("topic_type_hash").cloned().unwrap_or_default(),
                });
                t.message_count += n;
            };
            match summary {
                Some(s) if s.stats.is_some() => {
                    let stats = s.stats.as_ref().expect("checked above");
                    for (id, ch) in &s.channels {
                        add_channel(ch, stats.channel_message_counts.get(id).copied().unwrap_or(0));
                    }
                    if stats.message_count > 0 {
                        start = start.min(stats.message_start_time);
                        end = end.max(stats.message_end_time);
                    }
                    count += stats.message_count;
                }
                _ => {
                    // No summary (an interrupted recording): count by scanning.
                    for m in MessageStream::new(&buf).map_err(mcap_err)? {
                        let m = m.map_err(mcap_err)?;
                        add_channel(&m.channel, 1);
                        start = start.min(m.log_time);
                        end = end.max(m.log_time);
                        count += 1;
                    }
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
            let mcap_err = |e: mcap::McapError| BagError::Mcap { path: f.display().to_string(), reason: e.to_string() };
            for m in MessageStream::new(&buf).map_err(mcap_err)? {
                let m = m.map_err(mcap_err)?;
                out.push(RawMessage {
                    topic: m.channel.topic.clone(),
                    type_name: m.channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
                    log_time_ns: m.log_time,
                    publish_time_ns: m.publish_time,
                    data: m.data.into_owned(),
                });
            }
        }
        out.sort_by_key(|m| m.log_time_ns);
        Ok(out)
    }

    /// The bag's path as opened.
    pub fn path(&self) -> &Path {
        &self.root
    }
}
