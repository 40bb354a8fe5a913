//! rosbag2-compatible MCAP recording: what `ros2 bag record -s mcap` writes.
//!
//! A bag is a folder with one MCAP file (`<name>_0.mcap`) and rosbag2's `metadata.yaml`.
//! In the MCAP file (profile `ros2`): one schema per message type (encoding `ros2msg`,
//! the text of [`msg::schema_text`]), one channel per topic (message encoding `cdr`,
//! metadata `offered_qos_profiles` as rosbag2 writes it), and every message as the
//! 4-byte CDR encapsulation header `00 01 00 00` (CDR, little endian) followed by the
//! little-endian CDR body, exactly what travels on the wire.
//!
//! Times: log and publish time are the *simulation* time the message stands for (its
//! header stamp, t_n = n T, in ns), as `ros2 bag record --use-sim-time` would log them
//! against `/clock`; a message without a simulation stamp (the certified gains, stamped
//! with wall time) is logged at the latest simulation time the recorder has seen.

use crate::msg::{self, RosMessage};
use anyhow::{Context as _, Result};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};

/// CDR encapsulation header: representation identifier CDR_LE (0x0001), options 0.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// The QoS a topic's publisher offers, for `offered_qos_profiles` (what a player uses
/// to re-publish the topic).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OfferedQos {
    pub reliable: bool,
    pub transient_local: bool,
    pub depth: u32,
}

impl OfferedQos {
    /// rosbag2's YAML (Jazzy and later spell the enums as words; durations "infinite"
    /// are written as rmw's maximum, as rosbag2 does).
    pub fn yaml(&self) -> String {
        let infinite = "\n    sec: 9223372036\n    nsec: 854775807";
        format!(
            "- history: keep_last\n  depth: {}\n  reliability: {}\n  durability: {}\n  deadline:{infinite}\n  lifespan:{infinite}\n  liveliness: automatic\n  liveliness_lease_duration:{infinite}\n  avoid_ros_namespace_conventions: false",
            self.depth,
            if self.reliable { "reliable" } else { "best_effort" },
            if self.transient_local { "transient_local" } else { "volatile" },
        )
    }
}

struct TopicEntry {
    name: String,
    type_name: String,
    qos: OfferedQos,
    channel: u16,
    count: u64,
    sequence: u32,
}

/// Handle of a topic in a [`BagWriter`].
#[derive(Clone, Copy, Debug)]
pub struct TopicId(usize);

/// What a finished bag holds (also written to `metadata.yaml`).
#[derive(Clone, Debug)]
pub struct BagSummary {
    pub file: PathBuf,
    pub messages: u64,
    pub start_ns: u64,
    pub end_ns: u64,
    /// (topic, type, message count), in the order topics were added.
    pub topics: Vec<(String, String, u64)>,
}

/// Writes one rosbag2 bag folder.
pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
    writer: mcap::Writer<BufWriter<File>>,
    topics: Vec<TopicEntry>,
    start_ns: Option<u64>,
    end_ns: u64,
    buffer: Vec<u8>,
}

impl BagWriter {
    /// Creates the folder `dir` (must not exist yet, as with `ros2 bag record -o`).
    pub fn create(dir: &Path) -> Result<Self> {
        if dir.exists() {
            anyhow::bail!("bag folder {} exists already: remove it or record into another folder", dir.display());
        }
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create bag folder {}", dir.display()))?;
        let stem = dir.file_name().and_then(|s| s.to_str()).unwrap_or("bag");
        let file_name = format!("{stem}_0.mcap");
        let path = dir.join(&file_name);
        let file = File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("auv-formation ", env!("CARGO_PKG_VERSION")))
            .compression(None)
            .create(BufWriter::new(file))
            .with_context(|| format!("cannot start the MCAP file {}", path.display()))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            file_name,
            writer,
            topics: Vec::new(),
            start_ns: None,
            end_ns: 0,
            buffer: Vec::with_capacity(4096),
        })
    }

    /// Declares a topic of message type `M` with the QoS its publisher offers.
    pub fn add_topic<M: RosMessage>(&mut self, topic: &str, qos: OfferedQos) -> Result<TopicId> {
        let (pkg, name) = M::TYPE;
        let type_name = format!("{pkg}/msg/{name}");
        let schema = self
            .writer
            .add_schema(&type_name, "ros2msg", msg::schema_text::<M>().as_bytes())
            .with_context(|| format!("cannot add the schema of {type_name}"))?;
        let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), qos.yaml())]);
        let channel = self
            .writer
            .add_channel(schema, topic, "cdr", &metadata)
            .with_context(|| format!("cannot add the channel {topic}"))?;
        self.topics.push(TopicEntry { name: topic.into(), type_name, qos, channel, count: 0, sequence: 0 });
        Ok(TopicId(self.topics.len() - 1))
    }

    /// Appends one message, logged at `time_ns`.
    pub fn write<M: RosMessage>(&mut self, topic: TopicId, time_ns: u64, message: &M) -> Result<()> {
        self.buffer.clear();
        self.buffer.extend_from_slice(&CDR_LE_HEADER);
        cdr_encoding::to_writer::<M, byteorder::LittleEndian, _>(&mut self.buffer, message)
            .context("cannot encode a message as CDR")?;
        let entry = &mut self.topics[topic.0];
        entry.sequence = entry.sequence.wrapping_add(1);
        entry.count += 1;
        let header = mcap::records::MessageHeader {
            channel_id: entry.channel,
            sequence: entry.sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        self.writer.write_to_known_channel(&header, &self.buffer).context("cannot write to the MCAP file")?;
        self.start_ns = Some(self.start_ns.map_or(time_ns, |s| s.min(time_ns)));
        self.end_ns = self.end_ns.max(time_ns);
        Ok(())
    }

    pub fn count(&self, topic: TopicId) -> u64 {
        self.topics[topic.0].count
    }

    /// Closes the MCAP file (summary and index) and writes `metadata.yaml`.
    pub fn finish(mut self) -> Result<BagSummary> {
        self.writer.finish().context("cannot finish the MCAP file")?;
        let summary = BagSummary {
            file: self.dir.join(&self.file_name),
            messages: self.topics.iter().map(|t| t.count).sum(),
            start_ns: self.start_ns.unwrap_or(0),
            end_ns: self.end_ns,
            topics: self.topics.iter().map(|t| (t.name.clone(), t.type_name.clone(), t.count)).collect(),
        };
        let path = self.dir.join("metadata.yaml");
        let mut f = BufWriter::new(File::create(&path).with_context(|| format!("cannot create {}", path.display()))?);
        f.write_all(self.metadata_yaml(&summary).as_bytes())
            .and_then(|_| f.flush())
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(summary)
    }

    /// rosbag2's `metadata.yaml` (bag format version 9, storage `mcap`).
    fn metadata_yaml(&self, s: &BagSummary) -> String {
        let duration = s.end_ns - s.start_ns;
        let mut y = String::new();
        y.push_str("rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n");
        y.push_str(&format!("  duration:\n    nanoseconds: {duration}\n"));
        y.push_str(&format!("  starting_time:\n    nanoseconds_since_epoch: {}\n", s.start_ns));
        y.push_str(&format!("  message_count: {}\n  topics_with_message_count:\n", s.messages));
        for t in &self.topics {
            let qos = t.qos.yaml().replace('\n', "\\n").replace('"', "\\\"");
            y.push_str(&format!(
                "    - topic_metadata:\n        name: {}\n        type: {}\n        serialization_format: cdr\n        offered_qos_profiles: \"{qos}\"\n        type_description_hash: \"\"\n      message_count: {}\n",
                t.name, t.type_name, t.count
            ));
        }
        y.push_str("  compression_format: \"\"\n  compression_mode: \"\"\n");
        y.push_str(&format!("  relative_file_paths:\n    - {}\n", self.file_name));
        y.push_str(&format!(
            "  files:\n    - path: {}\n      starting_time:\n        nanoseconds_since_epoch: {}\n      duration:\n        nanoseconds: {duration}\n      message_count: {}\n",
            self.file_name, s.start_ns, s.messages
        ));
        y.push_str("  custom_data: ~\n  ros_distro: kilted\n");
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(tag: &str) -> PathBuf {
        std::env::temp_dir().join(format!("auv-bag-{tag}-{}", std::process::id()))
    }

    #[test]
    fn messages_read_back_from_the_mcap_file_bit_for_bit() {
        let dir = temp_dir("roundtrip");
        let _ = std::fs::remove_dir_all(&dir);
        let mut bag = BagWriter::create(&dir).unwrap();
        let qos = OfferedQos { reliable: true, transient_local: false, depth: 10 };
        let clock = bag.add_topic::<msg::Clock>("/clock", qos).unwrap();
        let link = bag.add_topic::<msg::Link>("/links", qos).unwrap();
        let sent: Vec<msg::Link> =
            (0..3).map(|i| msg::Link { sender: i, receiver: i + 1, weight: 0.5 * i as f64 }).collect();
        for (i, l) in sent.iter().enumerate() {
            bag.write(clock, i as u64 * 50_000_000, &msg::Clock { clock: msg::Time::from_seconds(i as f64 * 0.05) })
                .unwrap();
            bag.write(link, i as u64 * 50_000_000, l).unwrap();
        }
        assert!(BagWriter::create(&dir).is_err(), "an existing folder is refused");
        let summary = bag.finish().unwrap();
        assert_eq!(summary.messages, 6);
        assert_eq!((summary.start_ns, summary.end_ns), (0, 100_000_000));

        let bytes = std::fs::read(&summary.file).unwrap();
        let mut links = Vec::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            assert_eq!(m.channel.message_encoding, "cdr");
            let schema = m.channel.schema.as_ref().unwrap();
            assert_eq!(schema.encoding, "ros2msg");
            assert_eq!(&m.data[..4], &CDR_LE_HEADER);
            if m.channel.topic == "/links" {
                assert_eq!(schema.name, "auv_formation_msgs/msg/Link");
                let (l, used): (msg::Link, usize) =
                    cdr_encoding::from_bytes::<msg::Link, byteorder::LittleEndian>(&m.data[4..]).unwrap();
                assert_eq!(used, m.data.len() - 4);
                links.push(l);
            }
        }
        assert_eq!(links, sent);
        let meta = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
        assert!(meta.contains("storage_identifier: mcap") && meta.contains("message_count: 3"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn cdr_bodies_are_the_hand_computed_bytes() {
        // Link { sender: 1, receiver: 2, weight: 0.5 }: two u32 LE, then f64 LE at offset 8
        // (CDR aligns to the type size, counted from the start of the body).
        let mut buf = Vec::new();
        let l = msg::Link { sender: 1, receiver: 2, weight: 0.5 };
        cdr_encoding::to_writer::<_, byteorder::LittleEndian, _>(&mut buf, &l).unwrap();
        let mut want = vec![1, 0, 0, 0, 2, 0, 0, 0];
        want.extend_from_slice(&0.5f64.to_le_bytes());
        assert_eq!(buf, want);
    }
}
