//! `metadata.yaml` (rosbag2's `BagMetadata`), read in any version from 4 on and written as Jazzy
//! writes it (version 9), and the summary [`BagInfo`] that `robopack bag info` prints.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// The version of the metadata format written (Jazzy's).
pub const METADATA_VERSION: u32 = 9;

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Nanoseconds {
    #[serde(default)]
    pub nanoseconds: u64,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Stamp {
    #[serde(default)]
    pub nanoseconds_since_epoch: u64,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct TopicMetadata {
    pub name: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub serialization_format: String,
    pub offered_qos_profiles: String,
    pub type_description_hash: String,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct TopicWithCount {
    pub topic_metadata: TopicMetadata,
    pub message_count: u64,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct FileInfo {
    pub path: String,
    pub starting_time: Stamp,
    pub duration: Nanoseconds,
    pub message_count: u64,
}

/// The body of `metadata.yaml` under `rosbag2_bagfile_information`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct BagMetadata {
    pub version: u32,
    pub storage_identifier: String,
    pub duration: Nanoseconds,
    pub starting_time: Stamp,
    pub message_count: u64,
    pub topics_with_message_count: Vec<TopicWithCount>,
    pub compression_format: String,
    pub compression_mode: String,
    pub relative_file_paths: Vec<String>,
    pub files: Vec<FileInfo>,
    pub custom_data: Option<BTreeMap<String, String>>,
    pub ros_distro: String,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MetadataFile {
    pub rosbag2_bagfile_information: BagMetadata,
}

/// One MCAP file's part of `metadata.yaml`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct FileSummary {
    pub file_name: String,
    pub topics: Vec<TopicInfo>,
    pub message_count: u64,
    /// First and last message log times (both 0 without messages).
    pub start_ns: u64,
    pub end_ns: u64,
}

impl MetadataFile {
    /// The metadata of a bag made of `files`, in order, as Jazzy writes it; a topic in several
    /// files is listed once with its counts added.
    pub(crate) fn describe(files: &[FileSummary]) -> MetadataFile {
        let with_messages = files.iter().filter(|f| f.message_count > 0);
        let start = with_messages.clone().map(|f| f.start_ns).min().unwrap_or(0);
        let end = with_messages.map(|f| f.end_ns).max().unwrap_or(0);
        let mut topics: BTreeMap<String, TopicWithCount> = BTreeMap::new();
        for t in files.iter().flat_map(|f| &f.topics) {
            let entry = topics.entry(t.name.clone()).or_insert_with(|| TopicWithCount {
                topic_metadata: TopicMetadata {
                    name: t.name.clone(),
                    type_name: t.type_name.clone(),
                    serialization_format: t.serialization_format.clone(),
                    offered_qos_profiles: t.offered_qos_profiles.clone(),
                    type_description_hash: t.type_hash.clone(),
                },
                message_count: 0,
            });
            entry.message_count += t.message_count;
        }
        let file_infos = files
            .iter()
            .map(|f| FileInfo {
                path: f.file_name.clone(),
                starting_time: Stamp { nanoseconds_since_epoch: f.start_ns },
                duration: Nanoseconds { nanoseconds: f.end_ns.saturating_sub(f.start_ns) },
                message_count: f.message_count,
            })
            .collect();
        MetadataFile {
            rosbag2_bagfile_information: BagMetadata {
                version: METADATA_VERSION,
                storage_identifier: "mcap".into(),
                duration: Nanoseconds { nanoseconds: end.saturating_sub(start) },
                starting_time: Stamp { nanoseconds_since_epoch: start },
                message_count: files.iter().map(|f| f.message_count).sum(),
                topics_with_message_count: topics.into_values().collect(),
                compression_format: String::new(),
                compression_mode: String::new(),
                relative_file_paths: files.iter().map(|f| f.file_name.clone()).collect(),
                files: file_infos,
                custom_data: None,
                ros_distro: "jazzy".into(),
            },
        }
    }

    pub fn to_yaml(&self) -> String {
        serde_yaml::to_string(self).unwrap_or_default()
    }

    pub fn from_yaml(text: &str) -> Result<Self, String> {
        serde_yaml::from_str(text).map_err(|e| e.to_string())
    }
}

/// One topic of a bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    pub name: String,
    pub type_name: String,
    pub serialization_format: String,
    pub message_count: u64,
    /// The offered QoS profiles as rosbag2 stores them (YAML text).
    pub offered_qos_profiles: String,
    /// REP-2016 hash, empty in bags written before Jazzy.
    pub type_hash: String,
}

/// What `ros2 bag info` reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagInfo {
    pub files: Vec<String>,
    pub size_bytes: u64,
    pub storage_identifier: String,
    pub ros_distro: String,
    /// First and last message log times, nanoseconds since the epoch (0 for an empty bag).
    pub start_ns: u64,
    pub end_ns: u64,
    pub message_count: u64,
    /// Sorted by name.
    pub topics: Vec<TopicInfo>,
}

impl BagInfo {
    pub fn duration_ns(&self) -> u64 {
        self.end_ns.saturating_sub(self.start_ns)
    }

    pub fn topic(&self, name: &str) -> Option<&TopicInfo> {
        self.topics.iter().find(|t| t.name == name)
    }

    /// The text `robopack bag info` prints, laid out as `ros2 bag info` lays it out.
    pub fn report(&self) -> String {
        let secs = |ns: u64| format!("{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000);
        let mut s = String::new();
        s.push_str(&format!("Files:             {}\n", self.files.join(", ")));
        s.push_str(&format!("Bag size:          {:.1} KiB\n", self.size_bytes as f64 / 1024.0));
        s.push_str(&format!("Storage id:        {}\n", self.storage_identifier));
        if !self.ros_distro.is_empty() {
            s.push_str(&format!("ROS Distro:        {}\n", self.ros_distro));
        }
        s.push_str(&format!("Duration:          {}s\n", secs(self.duration_ns())));
        s.push_str(&format!("Start:             {} (s since the epoch)\n", secs(self.start_ns)));
        s.push_str(&format!("End:               {} (s since the epoch)\n", secs(self.end_ns)));
        s.push_str(&format!("Messages:          {}\n", self.message_count));
        s.push_str(&format!("Topic information: "));
        let width = self.topics.iter().map(|t| t.name.len()).max().unwrap_or(0);
        let tw = self.topics.iter().map(|t| t.type_name.len()).max().unwrap_or(0);
        for (i, t) in self.topics.iter().enumerate() {
            if i > 0 {
                s.push_str("                   ");
            }
            s.push_str(&format!(
                "Topic: {:width$} | Type: {:tw$} | Count: {} | Serialization Format: {}\n",
                t.name, t.type_name, t.message_count, t.serialization_format
            ));
        }
        if self.topics.is_empty() {
            s.push('\n');
        }
        s
    }
}
