//! rosbag2-compatible bags, as ROS 2 Jazzy's `ros2 bag` writes them with the MCAP storage plugin
//! (DESIGN.md section 7): a bag is a directory holding `<name>_0.mcap` and `metadata.yaml`. The
//! MCAP file has profile `ros2`; one `ros2msg` schema per type (the `.msg` text with nested
//! definitions appended); one `cdr` channel per topic whose metadata carries
//! `offered_qos_profiles` (YAML) and `topic_type_hash` (REP-2016); a `rosbag2` metadata record
//! holding the bag's metadata YAML; and the summary section with statistics.
//!
//! [`BagWriter`] writes bags; [`Bag`] reads them (ours, and real rosbag2 bags: older metadata
//! versions and integer QoS forms included). Record and play live in the CLI and only move bytes
//! between DDS and these two types.
//!
//! Crash safety: the recorder closes a chunk at least once a second ([`BagWriter::flush`]), so
//! a killed recorder leaves complete chunks on disk. [`Bag::verify`] reads every chunk and
//! names the damaged ones by offset; [`reindex`] (`ros2 bag reindex`) rebuilds the summary and
//! `metadata.yaml` from what is readable.
//!
//! Readers parse the records that hold strings and maps themselves (`records`), with every
//! length checked before anything is allocated, and use `mcap` for chunk decompression and CRCs.
//!
//! Left out: bag splitting, per-file compression (`compression_mode: file`), sqlite3 storage,
//! and checking the summary section's CRC.

pub mod metadata;
mod reader;
mod records;
mod reindex;
mod scan;
mod writer;

pub use metadata::{BagInfo, TopicInfo};
pub use reader::{Bag, RawMessage};
pub use reindex::{reindex, FileReindex, ReindexReport};
pub use scan::{Damage, FileCheck};
pub use writer::{BagWriter, WriterOptions};

/// Errors of the bag library.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: MCAP: {reason}")]
    Mcap { path: String, reason: String },
    #[error("{path}: {reason}")]
    Invalid { path: String, reason: String },
    #[error("topic {topic}: {reason}")]
    Topic { topic: String, reason: String },
    #[error(transparent)]
    Msg(#[from] msgs::MsgError),
}
