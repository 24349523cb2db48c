//! Writing bags.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use msgs::qos::Qos;
use msgs::{cdr, registry, RosMessage};

use crate::metadata::{FileSummary, MetadataFile};
use crate::{BagError, BagInfo, TopicInfo};

/// How to write: chunk compression (zstd, as rosbag2's default MCAP preset) and chunk size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WriterOptions {
    pub compress: bool,
    pub chunk_size_bytes: u64,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions { compress: true, chunk_size_bytes: 4 * 1024 * 1024 }
    }
}

/// A schema as MCAP stores it: the type name, its encoding (`ros2msg`) and the definition.
pub(crate) struct SchemaData<'a> {
    pub name: &'a str,
    pub encoding: &'a str,
    pub data: &'a [u8],
}

struct TopicState {
    channel: u16,
    info: TopicInfo,
    sequence: u32,
}

/// Writes one bag directory. Topics are declared before their messages; `finish` writes the
/// summary, the `rosbag2` metadata record and `metadata.yaml`.
///
/// Messages go into chunks of `chunk_size_bytes`; [`BagWriter::flush`] closes the open chunk
/// early and hands it to the operating system. What is on disk then stays readable if the
/// process dies: `crate::reindex` rebuilds the summary and `metadata.yaml` from the complete
/// chunks. Dropping without `finish` writes the MCAP summary but no `metadata.yaml`.
pub struct BagWriter {
    dir: PathBuf,
    /// The name `metadata.yaml` lists; the bytes may go to another path first (`reindex`).
    file_name: String,
    mcap_path: PathBuf,
    mcap: mcap::Writer<BufWriter<File>>,
    topics: BTreeMap<String, TopicState>,
    bounds: Option<(u64, u64)>,
    count: u64,
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> BagError + '_ {
    move |source| BagError::Io { path: path.display().to_string(), source }
}

impl BagWriter {
    /// Creates the bag directory `dir` (it must not exist yet, as with `ros2 bag record -o`).
    pub fn create(dir: &Path, options: WriterOptions) -> Result<BagWriter, BagError> {
        if dir.exists() {
            return Err(BagError::Invalid { path: dir.display().to_string(), reason: "already exists; choose another output".into() });
        }
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        let stem = dir.file_name().map(|s| s.to_string_lossy().to_string()).unwrap_or_else(|| "bag".into());
        let file_name = format!("{stem}_0.mcap");
        let path = dir.join(&file_name);
        BagWriter::create_file(dir, file_name, &path, options)
    }

    /// Writes the MCAP bytes of `dir`'s file `file_name` to `path` (which may be a temporary
    /// name the caller renames afterwards).
    pub(crate) fn create_file(dir: &Path, file_name: String, path: &Path, options: WriterOptions) -> Result<BagWriter, BagError> {
        let file = File::create(path).map_err(io_err(path))?;
        let mcap_err = |e: mcap::McapError| BagError::Mcap { path: path.display().to_string(), reason: e.to_string() };
        let mcap = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("robopack rosbag2 ", env!("CARGO_PKG_VERSION")))
            .compression(if options.compress { Some(mcap::Compression::Zstd) } else { None })
            .chunk_size(Some(options.chunk_size_bytes))
            .create(BufWriter::new(file))
            .map_err(mcap_err)?;
        Ok(BagWriter { dir: dir.to_path_buf(), file_name, mcap_path: path.to_path_buf(), mcap, topics: BTreeMap::new(), bounds: None, count: 0 })
    }

    fn mcap_err(&self, e: mcap::McapError) -> BagError {
        BagError::Mcap { path: self.mcap_path.display().to_string(), reason: e.to_string() }
    }

    /// Declares a topic of a registered type with the QoS its publisher offers. Declaring the
    /// same topic again with the same type is a no-op; with another type it is an error.
    pub fn add_topic(&mut self, topic: &str, type_name: &str, qos: &Qos) -> Result<(), BagError> {
        let type_name = registry::canonical_name(type_name);
        if let Some(t) = self.topics.get(topic) {
            if t.info.type_name == type_name {
                return Ok(());
            }
            return Err(BagError::Topic { topic: topic.into(), reason: format!("already recorded as {}, not {type_name}", t.info.type_name) });
        }
        let definition = registry::full_definition(&type_name)?;
        let type_hash = registry::type_hash(&type_name)?;
        let offered = qos.to_rosbag2_yaml();
        let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), offered), ("topic_type_hash".to_string(), type_hash)]);
        let schema = SchemaData { name: &type_name, encoding: "ros2msg", data: definition.as_bytes() };
        self.declare_channel(topic, Some(schema), "cdr", &metadata)
    }

    /// Declares a topic with the schema and channel metadata as stored in another MCAP file
    /// (`reindex` copies them unchanged, types this build does not know included).
    pub(crate) fn declare_channel(&mut self, topic: &str, schema: Option<SchemaData>, message_encoding: &str, metadata: &BTreeMap<String, String>) -> Result<(), BagError> {
        let schema_id = match &schema {
            Some(s) => self.mcap.add_schema(s.name, s.encoding, s.data).map_err(|e| self.mcap_err(e))?,
            None => 0,
        };
        let channel = self.mcap.add_channel(schema_id, topic, message_encoding, metadata).map_err(|e| self.mcap_err(e))?;
        let info = TopicInfo {
            name: topic.into(),
            type_name: schema.map(|s| s.name.to_string()).unwrap_or_default(),
            serialization_format: message_encoding.into(),
            message_count: 0,
            offered_qos_profiles: metadata.get("offered_qos_profiles").cloned().unwrap_or_default(),
            type_hash: metadata.get("topic_type_hash").cloned().unwrap_or_default(),
        };
        self.topics.insert(topic.to_string(), TopicState { channel, info, sequence: 0 });
        Ok(())
    }

    /// Whether `topic` has been declared.
    pub(crate) fn has_topic(&self, topic: &str) -> bool {
        self.topics.contains_key(topic)
    }

    /// Writes a CDR payload (with its encapsulation header) received at `log_time_ns`.
    pub fn write_raw(&mut self, topic: &str, log_time_ns: u64, payload: &[u8]) -> Result<(), BagError> {
        let sequence = self.topics.get(topic).map(|t| t.sequence.wrapping_add(1)).unwrap_or(0);
        self.write_message(topic, sequence, log_time_ns, log_time_ns, payload)
    }

    /// Writes a message with its MCAP header fields as given.
    pub(crate) fn write_message(&mut self, topic: &str, sequence: u32, log_time_ns: u64, publish_time_ns: u64, payload: &[u8]) -> Result<(), BagError> {
        let Some(t) = self.topics.get_mut(topic) else {
            return Err(BagError::Topic { topic: topic.into(), reason: "not declared with add_topic".into() });
        };
        t.sequence = sequence;
        t.info.message_count += 1;
        let header = MessageHeader { channel_id: t.channel, sequence, log_time: log_time_ns, publish_time: publish_time_ns };
        self.mcap.write_to_known_channel(&header, payload).map_err(|e| self.mcap_err(e))?;
        self.count += 1;
        self.bounds = Some(match self.bounds {
            None => (log_time_ns, log_time_ns),
            Some((a, b)) => (a.min(log_time_ns), b.max(log_time_ns)),
        });
        Ok(())
    }

    /// Declares the topic if needed and writes a typed message.
    pub fn write<M: RosMessage>(&mut self, topic: &str, qos: &Qos, log_time_ns: u64, msg: &M) -> Result<(), BagError> {
        self.add_topic(topic, M::TYPE_NAME, qos)?;
        self.write_raw(topic, log_time_ns, &cdr::encode(msg)?)
    }

    /// Closes the open chunk and writes it, with its message indexes, to the file (to the
    /// operating system, which keeps it when the process is killed; not `fsync`ed, so a power
    /// cut may still lose it). The recorder calls this on a timer.
    pub fn flush(&mut self) -> Result<(), BagError> {
        self.mcap.flush().map_err(|e| self.mcap_err(e))
    }

    /// This file's part of `metadata.yaml`.
    pub(crate) fn summary(&self) -> FileSummary {
        let (start_ns, end_ns) = self.bounds.unwrap_or((0, 0));
        FileSummary { file_name: self.file_name.clone(), topics: self.topics.values().map(|t| t.info.clone()).collect(), message_count: self.count, start_ns, end_ns }
    }

    /// Writes the `rosbag2` metadata record and the summary, and closes the MCAP file; returns
    /// this file's part of `metadata.yaml` (the caller writes that file).
    pub(crate) fn finish_mcap(mut self) -> Result<FileSummary, BagError> {
        let summary = self.summary();
        let yaml = MetadataFile::describe(std::slice::from_ref(&summary)).to_yaml();
        let record = Metadata { name: "rosbag2".into(), metadata: BTreeMap::from([("serialized_metadata".to_string(), yaml), ("ROS_DISTRO".to_string(), "jazzy".to_string())]) };
        self.mcap.write_metadata(&record).map_err(|e| self.mcap_err(e))?;
        self.mcap.finish().map_err(|e| self.mcap_err(e))?;
        let path = self.mcap_path.clone();
        self.mcap.into_inner().flush().map_err(io_err(&path))?;
        Ok(summary)
    }

    /// Finishes the MCAP file and writes `metadata.yaml`; returns what `bag info` would report.
    pub fn finish(self) -> Result<BagInfo, BagError> {
        let dir = self.dir.clone();
        let summary = self.finish_mcap()?;
        let meta_path = dir.join("metadata.yaml");
        std::fs::write(&meta_path, MetadataFile::describe(&[summary]).to_yaml()).map_err(io_err(&meta_path))?;
        crate::Bag::open(&dir)?.info()
    }
}
