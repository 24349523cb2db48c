//! `ros2 bag reindex`: rebuilds a readable bag from the MCAP files in its directory, such as
//! a recording whose process was killed (no summary, no `metadata.yaml`, an unfinished last
//! chunk).
//!
//! rosbag2's reindex only writes `metadata.yaml`. An MCAP file without a summary (or with
//! damaged chunks) is also rewritten here, because readers that trust the summary (ours, the
//! `mcap` CLI, Foxglove) would otherwise still fail on it: every message of every chunk that
//! reads whole is copied, with its channel, schema and header fields unchanged, into a new
//! file of the same name, and the original is kept beside it as `<name>.damaged` (never
//! deleted, so that nothing is lost when the recovery misses something a better tool could
//! save). An intact file is left as it is. Then `metadata.yaml` is written for all files.
//!
//! Left out: a rewritten file keeps only messages, channels and schemas (attachments and
//! metadata records other than rosbag2's are not copied; rosbag2 writes neither), and messages
//! whose channel definition was in a lost chunk are dropped (counted in the report).

use std::path::{Path, PathBuf};

use crate::metadata::{FileSummary, MetadataFile};
use crate::scan::{scan, FileCheck};
use crate::writer::SchemaData;
use crate::{BagError, BagInfo, BagWriter, WriterOptions};

/// What `reindex` did with one MCAP file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileReindex {
    /// The scan of the file as found.
    pub check: FileCheck,
    /// Where the original went when the file was rewritten; `None` for an intact file.
    pub damaged_copy: Option<PathBuf>,
}

/// What `reindex` did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReindexReport {
    pub files: Vec<FileReindex>,
    /// The bag as it reads now.
    pub info: BagInfo,
}

impl ReindexReport {
    /// The lines `robopack bag reindex` prints.
    pub fn report(&self) -> String {
        let mut s = String::new();
        for f in &self.files {
            s.push_str(&f.check.report());
            match &f.damaged_copy {
                Some(p) => s.push_str(&format!("  rewritten with {} messages; the original is kept as {}\n", f.check.messages, p.display())),
                None => s.push_str("  kept as it is\n"),
            }
        }
        s.push_str("metadata.yaml written\n");
        s
    }
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> BagError + '_ {
    move |source| BagError::Io { path: path.display().to_string(), source }
}

/// Rebuilds the bag directory `dir` from its `.mcap` files (see the module documentation).
pub fn reindex(dir: &Path) -> Result<ReindexReport, BagError> {
    if !dir.is_dir() {
        return Err(BagError::Invalid { path: dir.display().to_string(), reason: "not a bag directory".into() });
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir).map_err(io_err(dir))?.flatten().map(|e| e.path()).filter(|p| p.is_file() && p.extension().and_then(|e| e.to_str()) == Some("mcap")).collect();
    files.sort();
    if files.is_empty() {
        return Err(BagError::Invalid { path: dir.display().to_string(), reason: "no .mcap file in the bag directory".into() });
    }
    let mut done = Vec::new();
    let mut summaries = Vec::new();
    for path in files {
        let buf = std::fs::read(&path).map_err(io_err(&path))?;
        let check = scan(&path, &buf, &mut |_, _, _| {})?;
        let file_name = path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
        if check.is_intact() {
            summaries.push(FileSummary { file_name, topics: check.topics.clone(), message_count: check.messages, start_ns: check.start_ns, end_ns: check.end_ns });
            done.push(FileReindex { check, damaged_copy: None });
            continue;
        }
        let (summary, damaged_copy) = rewrite(dir, &path, &file_name, &buf, &check)?;
        summaries.push(summary);
        done.push(FileReindex { check, damaged_copy: Some(damaged_copy) });
    }
    let meta_path = dir.join("metadata.yaml");
    std::fs::write(&meta_path, MetadataFile::describe(&summaries).to_yaml()).map_err(io_err(&meta_path))?;
    let info = crate::Bag::open(dir)?.info()?;
    Ok(ReindexReport { files: done, info })
}

/// Copies what is readable of `buf` (the file `path`) into a new file of the same name and
/// keeps the original as `<name>.damaged`.
fn rewrite(dir: &Path, path: &Path, file_name: &str, buf: &[u8], check: &FileCheck) -> Result<(FileSummary, PathBuf), BagError> {
    let tmp = dir.join(format!("{file_name}.reindex"));
    // An uncompressed recording stays uncompressed; anything compressed is written with zstd.
    let options = WriterOptions { compress: !check.compression.is_empty(), ..Default::default() };
    let mut writer = BagWriter::create_file(dir, file_name.to_string(), &tmp, options)?;
    let mut failed: Option<BagError> = None;
    scan(path, buf, &mut |channel, header, data| {
        if failed.is_some() {
            return;
        }
        let result = (|| {
            if !writer.has_topic(&channel.topic) {
                let schema = channel.schema.as_ref().map(|s| SchemaData { name: &s.name, encoding: &s.encoding, data: &s.data });
                writer.declare_channel(&channel.topic, schema, &channel.message_encoding, &channel.metadata)?;
            }
            writer.write_message(&channel.topic, header.sequence, header.log_time, header.publish_time, data)
        })();
        if let Err(e) = result {
            failed = Some(e);
        }
    })?;
    if let Some(e) = failed {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    let summary = writer.finish_mcap()?;
    let damaged = (0..).map(|i| dir.join(if i == 0 { format!("{file_name}.damaged") } else { format!("{file_name}.damaged.{i}") })).find(|p| !p.exists()).expect("an unused name");
    std::fs::rename(path, &damaged).map_err(io_err(path))?;
    std::fs::rename(&tmp, path).map_err(io_err(&tmp))?;
    Ok((summary, damaged))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Bag;
    use msgs::qos;
    use msgs::std_msgs::String as RosString;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rosbag2_reindex_{name}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    /// What a killed recorder leaves: `flushed` messages in closed chunks, then `open` more in
    /// a chunk cut short, no summary and no metadata.yaml.
    fn killed_recording(dir: &Path, flushed: usize, open: usize) -> PathBuf {
        let mut w = BagWriter::create(dir, WriterOptions::default()).unwrap();
        for i in 0..flushed + open {
            w.write("/chatter", &qos::RELIABLE, 1_000_000 + i as u64, &RosString { data: format!("message {i}") }).unwrap();
            if i + 1 == flushed {
                w.flush().unwrap();
            }
        }
        let mcap = dir.join(format!("{}_0.mcap", dir.file_name().unwrap().to_string_lossy()));
        let flushed_len = std::fs::metadata(&mcap).unwrap().len();
        w.finish().unwrap();
        std::fs::remove_file(dir.join("metadata.yaml")).unwrap();
        // Keep what was on disk at the flush, plus part of the next chunk.
        let buf = std::fs::read(&mcap).unwrap();
        std::fs::write(&mcap, &buf[..flushed_len as usize + 30]).unwrap();
        mcap
    }

    #[test]
    fn a_killed_recording_is_rebuilt_from_its_complete_chunks() {
        // 25 messages flushed, 5 more in the cut chunk: 25 come back, the cut file is kept.
        let d = tmp("killed");
        let mcap = killed_recording(&d, 25, 5);
        assert!(Bag::open(&d).unwrap().info().is_err(), "no summary: unreadable before reindex");
        let r = reindex(&d).unwrap();
        assert_eq!(r.info.message_count, 25, "{}", r.report());
        assert_eq!(r.info.topic("/chatter").unwrap().message_count, 25);
        assert_eq!((r.info.start_ns, r.info.end_ns), (1_000_000, 1_000_024));
        let damaged = r.files[0].damaged_copy.clone().unwrap();
        assert!(damaged.ends_with(format!("{}.damaged", mcap.file_name().unwrap().to_string_lossy())));
        assert!(damaged.exists());
        let messages = Bag::open(&d).unwrap().messages().unwrap();
        assert_eq!(messages.len(), 25);
        assert_eq!(msgs::cdr::decode::<RosString>(&messages[24].data).unwrap().data, "message 24");
        // metadata.yaml lists the rebuilt file only, with the QoS the recorder stored.
        let meta = MetadataFile::from_yaml(&std::fs::read_to_string(d.join("metadata.yaml")).unwrap()).unwrap();
        let m = meta.rosbag2_bagfile_information;
        assert_eq!((m.message_count, m.relative_file_paths.len()), (25, 1));
        assert_eq!(m.topics_with_message_count[0].topic_metadata.offered_qos_profiles, qos::RELIABLE.to_rosbag2_yaml());
        // A second reindex finds the file intact and leaves it.
        let again = reindex(&d).unwrap();
        assert_eq!((again.info.message_count, again.files[0].damaged_copy.clone()), (25, None));
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn an_intact_bag_only_gets_its_metadata_rewritten() {
        let d = tmp("intact");
        let mut w = BagWriter::create(&d, WriterOptions::default()).unwrap();
        w.write("/chatter", &qos::RELIABLE, 5, &RosString { data: "hi".into() }).unwrap();
        w.finish().unwrap();
        let before = std::fs::read_to_string(d.join("metadata.yaml")).unwrap();
        std::fs::remove_file(d.join("metadata.yaml")).unwrap();
        let r = reindex(&d).unwrap();
        assert_eq!(r.files[0].damaged_copy, None);
        assert_eq!(std::fs::read_to_string(d.join("metadata.yaml")).unwrap(), before);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
