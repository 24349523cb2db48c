//! Writing bags.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use msgs::qos::Qos;
use msgs::{cdr, registry, RosMessage};

use crate::metadata::{BagMetadata, FileInfo, MetadataFile, Nanoseconds, Stamp, TopicMetadata, TopicWithCount, METADATA_VERSION};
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

struct TopicState {
    channel: u16,
    info: TopicInfo,
    sequence: u32,
}

/// Writes one bag directory. Topics are declared before their messages; `finish` writes the
/// summary, the `rosbag2` metadata record and `metadata.yaml`. Dropping without `finish` leaves
/// an MCAP file without a summary, which readers (ours included) still read by scanning.
pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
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
        let file = File::create(&path).map_err(io_err(&path))?;
        let mcap_err = |e: mcap::McapError| BagError::Mcap { path: path.display().to_string(), reason: e.to_string() };
        let mcap = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("robopack rosbag2 ", env!("CARGO_PKG_VERSION")))
            .compression(if options.compress { Some(mcap::Compression::Zstd) } else { None })
            .chunk_size(Some(options.chunk_size_bytes))
            .create(BufWriter::new(file))
            .map_err(mcap_err)?;
        Ok(BagWriter { dir: dir.to_path_buf(), file_name, mcap, topics: BTreeMap::new(), bounds: None, count: 0 })
    }

    fn mcap_err(&self, e: mcap::McapError) -> BagError {
        BagError::Mcap { path: self.dir.join(&self.file_name).display().to_string(), reason: e.to_string() }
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
        let schema = self.mcap.add_schema(&type_name, "ros2msg", definition.as_bytes()).map_err(|e| self.mcap_err(e))?;
        let offered = qos.to_rosbag2_yaml();
        let metadata = BTreeMap::from([
            ("offered_qos_profiles".to_string(), offered.clone()),
            ("topic_type_hash".to_string(), type_hash.clone()),
        ]);
        let channel = self.mcap.add_channel(schema, topic, "cdr", &metadata).map_err(|e| self.mcap_err(e))?;
        let info = TopicInfo {
            name: topic.into(),
            type_name,
            serialization_format: "cdr".into(),
            message_count: 0,
            offered_qos_profiles: offered,
            type_hash,
        };
        self.topics.insert(topic.to_string(), TopicState { channel, info, sequence: 0 });
        Ok(())
    }

    /// Writes a CDR payload (with its encapsulation header) received at `log_time_ns`.
    pub fn write_raw(&mut self, topic: &str, log_time_ns: u64, payload: &[u8]) -> Result<(), BagError> {
        let Some(t) = self.topics.get_mut(topic) else {
            return Err(BagError::Topic { topic: topic.into(), reason: "not declared with add_topic".into() });
        };
        t.sequence += 1;
        t.info.message_count += 1;
        let header = MessageHeader { channel_id: t.channel, sequence: t.sequence, log_time: log_time_ns, publish_time: log_time_ns };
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

    fn metadata(&self) -> MetadataFile {
        let (start, end) = self.bounds.unwrap_or((0, 0));
        let topics = self
            .topics
            .values()
            .map(|t| TopicWithCount {
                topic_metadata: TopicMetadata {
                    name: t.info.name.clone(),
                    type_name: t.info.type_name.clone(),
                    serialization_format: "cdr".into(),
                    offered_qos_profiles: t.info.offered_qos_profiles.clone(),
                    type_description_hash: t.info.type_hash.clone(),
                },
                message_count: t.info.message_count,
            })
            .collect();
        MetadataFile {
            rosbag2_bagfile_information: BagMetadata {
                version: METADATA_VERSION,
                storage_identifier: "mcap".into(),
                duration: Nanoseconds { nanoseconds: end - start },
                starting_time: Stamp { nanoseconds_since_epoch: start },
                message_count: self.count,
                topics_with_message_count: topics,
                compression_format: String::new(),
                compression_mode: String::new(),
                relative_file_paths: vec![self.file_name.clone()],
                files: vec![FileInfo {
                    path: self.file_name.clone(),
                    starting_time: Stamp { nanoseconds_since_epoch: start },
                    duration: Nanoseconds { nanoseconds: end - start },
                    message_count: self.count,
                }],
                custom_data: None,
                ros_distro: "jazzy".into(),
            },
        }
    }

    /// Finishes the MCAP file and writes `metadata.yaml`; returns what `bag info` would report.
    pub fn finish(mut self) -> Result<BagInfo, BagError> {
        let yaml = self.metadata().to_yaml();
        let record = Metadata {
            name: "rosbag2".into(),
            metadata: BTreeMap::from([
                ("serialized_metadata".to_string(), yaml.clone()),
                ("ROS_DISTRO".to_string(), "jazzy".to_string()),
            ]),
        };
        self.mcap.write_metadata(&record).map_err(|e| self.mcap_err(e))?;
        self.mcap.finish().map_err(|e| self.mcap_err(e))?;
        let mcap_path = self.dir.join(&self.file_name);
        self.mcap.into_inner().flush().map_err(io_err(&mcap_path))?;
        let meta_path = self.dir.join("metadata.yaml");
        std::fs::write(&meta_path, yaml).map_err(io_err(&meta_path))?;
        crate::Bag::open(&self.dir)?.info()
    }
}
