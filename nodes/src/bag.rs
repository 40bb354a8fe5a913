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
use anyhow::{bail, Context as _, Result};
use mcap::records::{self, op};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// CDR encapsulation header: representation identifier CDR_LE (0x0001), options 0.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Exit code of `formation-recorder` when the bag could not be written to the end (a
/// write error such as EFBIG, ENOSPC, EIO, or the file-size limit reached): the run may
/// have been fine, its recording is not complete.
pub const EXIT_WRITE_FAILED: u8 = crate::exit::WRITE_FAILED;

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
    qos_yaml: String,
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

/// Why a [`BagWriter`] took no more messages.
#[derive(Debug)]
pub enum BagError {
    /// The file-size limit (RLIMIT_FSIZE, `ulimit -f`) leaves no room for this message
    /// and the summary: nothing was written, [`BagWriter::finish`] still closes the file.
    Full { file: PathBuf, limit: u64 },
    /// Writing the file failed (the OS error, e.g. "No space left on device (os error
    /// 28)"); nothing more goes into it, [`BagWriter::salvage`] writes `metadata.yaml`.
    Write { file: PathBuf, error: String },
    /// A message did not encode as CDR.
    Encode(String),
}

impl std::fmt::Display for BagError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BagError::Full { file, limit } => write!(
                f,
                "the bag file {} reached the file-size limit (RLIMIT_FSIZE, ulimit -f) of {limit} bytes",
                file.display()
            ),
            BagError::Write { file, error } => write!(f, "cannot write the bag file {}: {error}", file.display()),
            BagError::Encode(e) => write!(f, "cannot encode a message as CDR: {e}"),
        }
    }
}

impl std::error::Error for BagError {}

/// What the file sink tells the [`BagWriter`] (the MCAP writer owns the sink).
#[derive(Default)]
struct SinkState {
    /// Length of the file once everything written so far is flushed.
    len: u64,
    /// How often the MCAP writer went back to fill in a chunk header: once per chunk.
    chunks_finished: u64,
    /// The first I/O error. Every later write and seek is refused, so the file stays a
    /// prefix of what the MCAP writer meant to write (what `reindex` can read).
    error: Option<String>,
}

/// Buffered file writer (what `BufWriter<File>` would do) that knows the file's length
/// and stops at the first error.
struct Sink {
    file: File,
    buf: Vec<u8>,
    /// File offset of `buf[0]`.
    buf_start: u64,
    pos: u64,
    state: Arc<Mutex<SinkState>>,
}

/// As `BufWriter`'s default: what a kill -9 can lose besides the record being written.
const SINK_BUFFER: usize = 8 * 1024;

impl Sink {
    fn state(&self) -> std::sync::MutexGuard<'_, SinkState> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn refuse_after_error(&self) -> io::Result<()> {
        match &self.state().error {
            Some(e) => Err(io::Error::other(format!("an earlier write failed: {e}"))),
            None => Ok(()),
        }
    }

    fn flush_buf(&mut self) -> io::Result<()> {
        if self.buf.is_empty() {
            return Ok(());
        }
        let result = self.file.seek(SeekFrom::Start(self.buf_start)).and_then(|_| self.file.write_all(&self.buf));
        if let Err(e) = &result {
            self.state().error.get_or_insert_with(|| e.to_string());
        }
        self.buf_start += self.buf.len() as u64;
        self.buf.clear();
        result
    }
}

impl Write for Sink {
    fn write(&mut self, data: &[u8]) -> io::Result<usize> {
        self.refuse_after_error()?;
        if self.pos != self.buf_start + self.buf.len() as u64 {
            self.flush_buf()?;
            self.buf_start = self.pos;
        }
        self.buf.extend_from_slice(data);
        self.pos += data.len() as u64;
        let pos = self.pos;
        let mut state = self.state();
        state.len = state.len.max(pos);
        drop(state);
        if self.buf.len() >= SINK_BUFFER {
            self.flush_buf()?;
        }
        Ok(data.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        self.refuse_after_error()?;
        self.flush_buf()?;
        self.file.flush()
    }
}

impl Seek for Sink {
    fn seek(&mut self, to: SeekFrom) -> io::Result<u64> {
        self.refuse_after_error()?;
        let len = self.state().len;
        let target = match to {
            SeekFrom::Start(x) => Some(x),
            SeekFrom::End(d) => len.checked_add_signed(d),
            SeekFrom::Current(d) => self.pos.checked_add_signed(d),
        };
        let target = target.ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "seek out of range"))?;
        if target < self.pos {
            // The MCAP writer seeks back only to fill in a finished chunk's header.
            self.state().chunks_finished += 1;
        }
        self.pos = target;
        Ok(target)
    }
}

impl Drop for Sink {
    fn drop(&mut self) {
        if self.refuse_after_error().is_ok() {
            let _ = self.flush_buf();
        }
    }
}

/// Bytes the summary section needs besides what [`BagWriter`] counts per record.
const SUMMARY_SLACK: u64 = 1024;

/// Writes one rosbag2 bag folder.
pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
    writer: Option<mcap::Writer<Sink>>,
    sink: Arc<Mutex<SinkState>>,
    /// The soft RLIMIT_FSIZE, if any: the recorder stops before the summary would not fit.
    limit: Option<u64>,
    topics: Vec<TopicEntry>,
    start_ns: Option<u64>,
    end_ns: u64,
    buffer: Vec<u8>,
    /// Size of the schema and channel records (the summary repeats them).
    definitions_bytes: u64,
    /// Messages in the chunk being written (their index entries come when it closes).
    open_chunk_messages: u64,
    chunks_seen: u64,
}

/// The soft file-size limit of this process (`ulimit -f`), if one is set.
fn file_size_limit() -> Option<u64> {
    let mut limit = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit only writes the struct it is given.
    let ok = unsafe { libc::getrlimit(libc::RLIMIT_FSIZE, &mut limit) } == 0;
    (ok && limit.rlim_cur != libc::RLIM_INFINITY).then_some(limit.rlim_cur)
}

impl BagWriter {
    /// Creates the folder `dir` (must not exist yet, as with `ros2 bag record -o`).
    pub fn create(dir: &Path) -> Result<Self> {
        Self::create_with_limit(dir, file_size_limit())
    }

    /// As [`create`](Self::create), stopping before the file would exceed `limit` bytes
    /// (with its summary), as if that were the file-size limit.
    pub fn create_with_limit(dir: &Path, limit: Option<u64>) -> Result<Self> {
        if dir.exists() {
            bail!("bag folder {} exists already: remove it or record into another folder", dir.display());
        }
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create bag folder {}", dir.display()))?;
        let stem = dir.file_name().and_then(|s| s.to_str()).unwrap_or("bag");
        let file_name = format!("{stem}_0.mcap");
        let path = dir.join(&file_name);
        let file = File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        let state = Arc::new(Mutex::new(SinkState::default()));
        let sink = Sink { file, buf: Vec::with_capacity(SINK_BUFFER), buf_start: 0, pos: 0, state: state.clone() };
        let writer = write_options()
            .create(sink)
            .map_err(|e| sink_error(&state, &path, e))
            .with_context(|| format!("cannot start the MCAP file {}", path.display()))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            file_name,
            writer: Some(writer),
            sink: state,
            limit,
            topics: Vec::new(),
            start_ns: None,
            end_ns: 0,
            buffer: Vec::with_capacity(4096),
            definitions_bytes: 0,
            open_chunk_messages: 0,
            chunks_seen: 0,
        })
    }

    /// The MCAP file.
    pub fn file(&self) -> PathBuf {
        self.dir.join(&self.file_name)
    }

    fn sink(&self) -> std::sync::MutexGuard<'_, SinkState> {
        self.sink.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The first write error, if writing failed.
    pub fn failure(&self) -> Option<String> {
        self.sink().error.clone()
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.topics.iter().map(|t| t.count).sum()
    }

    /// Bytes [`finish`](Self::finish) still appends at most (message index of the open
    /// chunk, data end, summary, footer), record sizes as the MCAP specification gives them.
    fn finish_reserve(&self) -> u64 {
        let topics = self.topics.len() as u64;
        let chunks = self.sink().chunks_finished + 1;
        let message_index = 16 * (self.open_chunk_messages + 1) + 15 * topics;
        let statistics = 9 + 46 + 10 * topics;
        let chunk_indexes = chunks * (9 + 64 + 10 * topics);
        let new_chunk_header = 9 + 40;
        message_index + 13 + self.definitions_bytes + statistics + chunk_indexes + new_chunk_header + SUMMARY_SLACK
    }

    /// Whether `bytes` more (and the summary) fit under the limit.
    fn room_for(&self, bytes: u64) -> Result<(), BagError> {
        let Some(limit) = self.limit else { return Ok(()) };
        let len = self.sink().len;
        if len + bytes + self.finish_reserve() > limit {
            return Err(BagError::Full { file: self.file(), limit });
        }
        Ok(())
    }

    /// Declares a topic of message type `M` with the QoS its publisher offers.
    pub fn add_topic<M: RosMessage>(&mut self, topic: &str, qos: OfferedQos) -> Result<TopicId, BagError> {
        let (pkg, name) = M::TYPE;
        let type_name = format!("{pkg}/msg/{name}");
        let schema_text = msg::schema_text::<M>();
        let qos_yaml = qos.yaml();
        let schema_bytes = 9 + 2 + 4 + type_name.len() + 4 + "ros2msg".len() + 4 + schema_text.len();
        let channel_bytes = 9 + 4 + 4 + topic.len() + 4 + 3 + 4 + 4 + "offered_qos_profiles".len() + 4 + qos_yaml.len();
        let bytes = (schema_bytes + channel_bytes) as u64;
        self.room_for(2 * bytes)?;
        let file = self.file();
        let state = self.sink.clone();
        let writer = self.writer.as_mut().expect("the MCAP writer lives until finish");
        let schema = writer
            .add_schema(&type_name, "ros2msg", schema_text.as_bytes())
            .map_err(|e| sink_error(&state, &file, e))?;
        let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), qos_yaml.clone())]);
        let channel = writer.add_channel(schema, topic, "cdr", &metadata).map_err(|e| sink_error(&state, &file, e))?;
        self.definitions_bytes += bytes;
        self.topics.push(TopicEntry { name: topic.into(), type_name, qos_yaml, channel, count: 0, sequence: 0 });
        Ok(TopicId(self.topics.len() - 1))
    }

    /// Appends one message, logged at `time_ns`.
    pub fn write<M: RosMessage>(&mut self, topic: TopicId, time_ns: u64, message: &M) -> Result<(), BagError> {
        if let Some(error) = self.failure() {
            return Err(BagError::Write { file: self.file(), error });
        }
        self.buffer.clear();
        self.buffer.extend_from_slice(&CDR_LE_HEADER);
        cdr_encoding::to_writer::<M, byteorder::LittleEndian, _>(&mut self.buffer, message)
            .map_err(|e| BagError::Encode(e.to_string()))?;
        self.room_for(9 + 22 + self.buffer.len() as u64)?;
        let entry = &mut self.topics[topic.0];
        let header = mcap::records::MessageHeader {
            channel_id: entry.channel,
            sequence: entry.sequence.wrapping_add(1),
            log_time: time_ns,
            publish_time: time_ns,
        };
        let writer = self.writer.as_mut().expect("the MCAP writer lives until finish");
        writer
            .write_to_known_channel(&header, &self.buffer)
            .map_err(|e| sink_error(&self.sink, &self.dir.join(&self.file_name), e))?;
        entry.sequence = header.sequence;
        entry.count += 1;
        let chunks = self.sink().chunks_finished;
        if chunks != self.chunks_seen {
            self.chunks_seen = chunks;
            self.open_chunk_messages = 0;
        }
        self.open_chunk_messages += 1;
        self.start_ns = Some(self.start_ns.map_or(time_ns, |s| s.min(time_ns)));
        self.end_ns = self.end_ns.max(time_ns);
        Ok(())
    }

    pub fn count(&self, topic: TopicId) -> u64 {
        self.topics[topic.0].count
    }

    fn summary(&self) -> BagSummary {
        BagSummary {
            file: self.file(),
            messages: self.messages(),
            start_ns: self.start_ns.unwrap_or(0),
            end_ns: self.end_ns,
            topics: self.topics.iter().map(|t| (t.name.clone(), t.type_name.clone(), t.count)).collect(),
        }
    }

    /// Closes the MCAP file (summary and index) and writes `metadata.yaml`.
    pub fn finish(mut self) -> Result<BagSummary> {
        let file = self.file();
        let mut writer = self.writer.take().expect("the MCAP writer lives until finish");
        let finished = writer.finish().map_err(|e| sink_error(&self.sink, &file, e));
        // Dropping the writer flushes the sink; its error, if any, is the sink's.
        drop(writer);
        finished.context("cannot finish the MCAP file")?;
        if let Some(error) = self.failure() {
            return Err(BagError::Write { file, error }.into());
        }
        let summary = self.summary();
        let topics: Vec<TopicMetadata> = self
            .topics
            .iter()
            .map(|t| TopicMetadata {
                name: t.name.clone(),
                type_name: t.type_name.clone(),
                qos_yaml: t.qos_yaml.clone(),
                count: t.count,
            })
            .collect();
        write_metadata(&self.dir, &self.file_name, &summary, &topics)?;
        Ok(summary)
    }

    /// After a [`BagError::Write`]: writes nothing more into the MCAP file (it has no
    /// summary, `formation-bag reindex` rebuilds it) and writes `metadata.yaml` for the
    /// complete messages the file holds, read back from it.
    pub fn salvage(mut self) -> Result<Recovered> {
        // The sink refuses every write after its first error, so dropping the MCAP
        // writer (which tries to finish) leaves the file as it is.
        let mut writer = self.writer.take().expect("the MCAP writer lives until finish or salvage");
        if self.failure().is_none() {
            // Not an I/O error of the file: what is buffered can still go out.
            let _ = writer.flush();
        }
        self.sink().error.get_or_insert_with(|| "stopped after a write error".into());
        drop(writer);
        let file = self.file();
        let bytes = std::fs::read(&file).with_context(|| format!("cannot read back {}", file.display()))?;
        let walk = walk(&bytes).with_context(|| format!("cannot read back {}", file.display()))?;
        let recovered = walk.recovered(&file);
        write_metadata(&self.dir, &self.file_name, &recovered.summary, &recovered.topic_metadata())?;
        Ok(recovered)
    }
}

fn write_options() -> mcap::WriteOptions {
    mcap::WriteOptions::new()
        .profile("ros2")
        .library(concat!("auv-formation ", env!("CARGO_PKG_VERSION")))
        .compression(None)
}

/// An MCAP writer error, named by the OS error the sink saw if it saw one.
fn sink_error(state: &Mutex<SinkState>, file: &Path, e: mcap::McapError) -> BagError {
    let seen = state.lock().unwrap_or_else(|e| e.into_inner()).error.clone();
    BagError::Write { file: file.to_path_buf(), error: seen.unwrap_or_else(|| e.to_string()) }
}

/// One topic of `metadata.yaml`.
#[derive(Clone, Debug)]
pub struct TopicMetadata {
    pub name: String,
    pub type_name: String,
    /// `offered_qos_profiles` as the channel's metadata holds it.
    pub qos_yaml: String,
    pub count: u64,
}

/// Writes rosbag2's `metadata.yaml` (bag format version 9, storage `mcap`) into `dir`.
fn write_metadata(dir: &Path, file_name: &str, s: &BagSummary, topics: &[TopicMetadata]) -> Result<()> {
    let path = dir.join("metadata.yaml");
    std::fs::write(&path, metadata_yaml(file_name, s, topics))
        .with_context(|| format!("cannot write {}", path.display()))
}

fn metadata_yaml(file_name: &str, s: &BagSummary, topics: &[TopicMetadata]) -> String {
    let duration = s.end_ns - s.start_ns;
    let mut y = String::new();
    y.push_str("rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n");
    y.push_str(&format!("  duration:\n    nanoseconds: {duration}\n"));
    y.push_str(&format!("  starting_time:\n    nanoseconds_since_epoch: {}\n", s.start_ns));
    y.push_str(&format!("  message_count: {}\n  topics_with_message_count:\n", s.messages));
    for t in topics {
        let qos = t.qos_yaml.replace('\\', "\\\\").replace('\n', "\\n").replace('"', "\\\"");
        y.push_str(&format!(
            "    - topic_metadata:\n        name: {}\n        type: {}\n        serialization_format: cdr\n        offered_qos_profiles: \"{qos}\"\n        type_description_hash: \"\"\n      message_count: {}\n",
            t.name, t.type_name, t.count
        ));
    }
    y.push_str("  compression_format: \"\"\n  compression_mode: \"\"\n");
    y.push_str(&format!("  relative_file_paths:\n    - {file_name}\n"));
    y.push_str(&format!(
        "  files:\n    - path: {file_name}\n      starting_time:\n        nanoseconds_since_epoch: {}\n      duration:\n        nanoseconds: {duration}\n      message_count: {}\n",
        s.start_ns, s.messages
    ));
    y.push_str("  custom_data: ~\n  ros_distro: kilted\n");
    y
}

// ---------------------------------------------------------------------------------------
// Reading a bag cut short: a record walker and `reindex`.
//
// The `mcap` crate's readers stop at the first record they cannot read: `MessageStream`
// and the sans-io `LinearReader` (`with_skip_end_magic`, what its `recover` example uses)
// reject the chunk the writer had open — its header still holds the placeholder length
// (u64::MAX) the writer fills in when the chunk closes — and so lose every message of it
// (up to a chunk, 1 MiB). The walker below reads such a chunk's records up to the cut.

/// One schema, channel or message record of the data section, in file order.
enum Item<'a> {
    Schema { id: u16, name: String, encoding: String, data: &'a [u8] },
    Channel(records::Channel),
    Message { header: records::MessageHeader, data: &'a [u8] },
}

/// What a walk over an MCAP file found.
pub struct Walk<'a> {
    header: Option<records::Header>,
    items: Vec<Item<'a>>,
    /// Byte offset just after the last complete record read.
    pub complete_until: u64,
    pub file_len: u64,
    /// Where and why the walk stopped.
    pub stop: String,
    /// The data section ended (DataEnd) and the summary and footer after it read.
    pub intact: bool,
    /// Messages whose channel was never declared (not kept).
    pub orphans: u64,
}

/// What a bag's MCAP file holds that can be read: counts and time span of its messages.
#[derive(Clone, Debug)]
pub struct Recovered {
    pub summary: BagSummary,
    /// Per topic, in channel order.
    pub topics: Vec<TopicMetadata>,
    /// Bytes up to the end of the last complete record.
    pub kept_bytes: u64,
    /// Bytes after the last complete record (a partial record, or a summary cut short).
    pub lost_bytes: u64,
    pub stop: String,
    pub intact: bool,
    pub orphans: u64,
}

impl Recovered {
    fn topic_metadata(&self) -> Vec<TopicMetadata> {
        self.topics.clone()
    }

    /// One line: what was kept and what was lost.
    pub fn describe(&self) -> String {
        let mut s = format!(
            "{} complete messages on {} topics, simulation time {:.3}–{:.3} s",
            self.summary.messages,
            self.topics.len(),
            self.summary.start_ns as f64 * 1e-9,
            self.summary.end_ns as f64 * 1e-9
        );
        if !self.intact {
            s += &match self.lost_bytes {
                0 => format!("; nothing lost ({}; no summary)", self.stop),
                n => format!("; lost: {n} bytes after the last complete record ({})", self.stop),
            };
        }
        if self.orphans > 0 {
            s += &format!("; {} messages of undeclared channels dropped", self.orphans);
        }
        s
    }
}

fn le_u32(b: &[u8], at: usize) -> Option<u32> {
    b.get(at..at + 4).map(|x| u32::from_le_bytes(x.try_into().expect("4 bytes")))
}

fn le_u64(b: &[u8], at: usize) -> Option<u64> {
    b.get(at..at + 8).map(|x| u64::from_le_bytes(x.try_into().expect("8 bytes")))
}

fn opcode_name(op: u8) -> &'static str {
    match op {
        op::HEADER => "header",
        op::FOOTER => "footer",
        op::SCHEMA => "schema",
        op::CHANNEL => "channel",
        op::MESSAGE => "message",
        op::CHUNK => "chunk",
        op::MESSAGE_INDEX => "message index",
        op::CHUNK_INDEX => "chunk index",
        op::ATTACHMENT => "attachment",
        op::STATISTICS => "statistics",
        op::METADATA => "metadata",
        op::DATA_END => "data end",
        _ => "record",
    }
}

/// Whether every length-prefixed field of one record (opcode, body) fits inside the
/// body. The `mcap` crate's record parser reserves a string's or byte array's declared
/// length before reading it, so a 41-byte file declaring a 4-GB header string made it
/// allocate 4 GB (found by the `bag` fuzz target, fuzz/regressions/bag/; a chunk nested
/// in a chunk with a 4-GB compression name, the second finding). Layouts as in the MCAP
/// specification; the records left to the parser (footer, data end, summary offset,
/// unknown opcodes) declare no inner lengths.
pub fn record_fields_fit(opcode: u8, body: &[u8]) -> bool {
    // A record's fields in order: Fixed(n) = n bytes; Str, Blob32 = u32-prefixed string
    // or bytes; Bytes64 = u64-prefixed bytes; StrMap = u32-prefixed map<string, string>.
    enum F {
        Fixed(usize),
        Str,
        Bytes64,
        StrMap,
        Blob32,
        // u32 byte length of fixed-size entries: the parser reads whole entries while it
        // is short of that length, so a length that is no multiple of the entry
        // overshoots into the next field (the fourth finding).
        Entries32(u64),
    }
    use F::*;
    let layout: &[F] = match opcode {
        op::HEADER => &[Str, Str],
        op::SCHEMA => &[Fixed(2), Str, Str, Blob32],
        op::CHANNEL => &[Fixed(4), Str, Str, StrMap],
        op::MESSAGE => &[Fixed(22)],
        op::CHUNK => &[Fixed(28), Str, Bytes64], // times, size, crc; compression; records
        0x07 => &[Fixed(2), Entries32(16)],      // message index
        0x08 => &[Fixed(32), Entries32(10), Fixed(8), Str, Fixed(16)], // chunk index
        0x09 => &[Fixed(16), Str, Str, Bytes64, Fixed(4)], // attachment
        0x0A => &[Fixed(40), Str, Str],          // attachment index
        0x0B => &[Fixed(42), Entries32(10)],     // statistics
        0x0C => &[Str, StrMap],                  // metadata
        0x0D => &[Fixed(16), Str],               // metadata index
        _ => return true,
    };
    let mut at = 0usize;
    let take = |at: &mut usize, n: u64| -> bool {
        match usize::try_from(n).ok().and_then(|n| at.checked_add(n)).filter(|&e| e <= body.len()) {
            Some(e) => {
                *at = e;
                true
            }
            None => false,
        }
    };
    for field in layout {
        let ok = match field {
            Fixed(n) => take(&mut at, *n as u64),
            Str | Blob32 => le_u32(body, at).is_some_and(|n| take(&mut at, 4) && take(&mut at, n as u64)),
            Entries32(size) => {
                le_u32(body, at).is_some_and(|n| n as u64 % size == 0 && take(&mut at, 4) && take(&mut at, n as u64))
            }
            Bytes64 => le_u64(body, at).is_some_and(|n| take(&mut at, 8) && take(&mut at, n)),
            StrMap => match le_u32(body, at) {
                Some(n) if take(&mut at, 4) => {
                    let start = at;
                    if !take(&mut at, n as u64) {
                        return false;
                    }
                    // Each entry: two u32-prefixed strings inside the map's bytes.
                    let map = &body[start..at];
                    let mut p = 0usize;
                    while p < map.len() {
                        for _ in 0..2 {
                            let Some(l) = le_u32(map, p) else { return false };
                            match usize::try_from(l)
                                .ok()
                                .and_then(|l| (p + 4).checked_add(l))
                                .filter(|&e| e <= map.len())
                            {
                                Some(e) => p = e,
                                None => return false,
                            }
                        }
                    }
                    true
                }
                _ => false,
            },
        };
        if !ok {
            return false;
        }
    }
    true
}

/// Whether every record of an MCAP file, in its data section, its uncompressed chunks
/// and its summary, declares only lengths that fit ([`record_fields_fit`]): checked
/// before a file is handed to the `mcap` crate's readers (`MessageStream`,
/// `Summary::read`), which would otherwise allocate what a damaged or hostile file
/// declares. `Err` names the first record that does not fit.
pub fn lengths_fit(bytes: &[u8]) -> std::result::Result<(), String> {
    records_fit(bytes, mcap::MAGIC.len())
}

/// [`lengths_fit`] for the records from byte `start` on.
fn records_fit(bytes: &[u8], start: usize) -> std::result::Result<(), String> {
    let mut p = start;
    while p + 9 <= bytes.len() {
        let (opcode, l) = (bytes[p], le_u64(bytes, p + 1).unwrap_or(0));
        let body = p + 9;
        let Some(end) = usize::try_from(l).ok().and_then(|l| body.checked_add(l)).filter(|&e| e <= bytes.len()) else {
            return Ok(()); // cut short: the readers stop there without allocating it
        };
        let data = &bytes[body..end];
        if opcode == op::CHUNK {
            // message_start/end_time, uncompressed_size (u64 each), crc (u32),
            // compression (u32-prefixed), records (u64-prefixed).
            let Some(c) = le_u32(data, 28) else { return Err(format!("a chunk at byte {p} with a cut header")) };
            let records_at = 32 + c as usize;
            let Some(n) = le_u64(data, records_at) else {
                return Err(format!("a chunk at byte {p} whose compression name runs past it"));
            };
            let records = records_at + 8;
            let Some(records_end) =
                usize::try_from(n).ok().and_then(|n| records.checked_add(n)).filter(|&e| e <= data.len())
            else {
                return Err(format!("a chunk at byte {p} whose records run past it"));
            };
            if c == 0 {
                let inner = &data[records..records_end];
                let mut q = 0usize;
                while q + 9 <= inner.len() {
                    let (o, l) = (inner[q], le_u64(inner, q + 1).unwrap_or(0));
                    let Some(e) =
                        usize::try_from(l).ok().and_then(|l| (q + 9).checked_add(l)).filter(|&e| e <= inner.len())
                    else {
                        return Err(format!("a record at byte {q} of the chunk at byte {p} runs past the chunk"));
                    };
                    if !record_fields_fit(o, &inner[q + 9..e]) {
                        return Err(format!(
                            "a {} record in the chunk at byte {p} declares a field longer than itself",
                            opcode_name(o)
                        ));
                    }
                    q = e;
                }
            }
        } else if !record_fields_fit(opcode, data) {
            return Err(format!("the {} record at byte {p} declares a field longer than itself", opcode_name(opcode)));
        }
        p = end;
    }
    Ok(())
}

/// Reads every complete record of an MCAP file's data section, also of a file cut
/// short anywhere (inside the magic, the header, a chunk, a message, the summary).
/// Errors only when the bytes are not an uncompressed MCAP file.
pub fn walk(bytes: &[u8]) -> Result<Walk<'_>> {
    let len = bytes.len();
    let mut w = Walk {
        header: None,
        items: Vec::new(),
        complete_until: 0,
        file_len: len as u64,
        stop: String::new(),
        intact: false,
        orphans: 0,
    };
    if len < mcap::MAGIC.len() {
        if !mcap::MAGIC.starts_with(bytes) {
            bail!("not an MCAP file (it does not start with the MCAP magic)");
        }
        w.stop = "cut inside the leading magic".into();
        return Ok(w);
    }
    if &bytes[..8] != mcap::MAGIC {
        bail!("not an MCAP file (it does not start with the MCAP magic)");
    }
    let mut pos = 8usize;
    w.complete_until = 8;
    let mut channels: std::collections::BTreeSet<u16> = Default::default();
    loop {
        if pos == len {
            w.stop = "the file ends after a complete record, without data end and summary".into();
            break;
        }
        let (Some(&opcode), Some(record_len)) = (bytes.get(pos), le_u64(bytes, pos + 1)) else {
            w.stop = format!("cut inside the opcode and length of a record at byte {pos}");
            break;
        };
        let body = pos + 9;
        if opcode == op::CHUNK {
            match walk_chunk(bytes, body, record_len, &mut w, &mut channels)? {
                Some(next) => {
                    pos = next;
                    w.complete_until = pos as u64;
                    continue;
                }
                None => break,
            }
        }
        let Some(end) = usize::try_from(record_len).ok().and_then(|l| body.checked_add(l)).filter(|&e| e <= len) else {
            w.stop = format!("cut inside a {} record at byte {pos}", opcode_name(opcode));
            break;
        };
        match top_record(bytes, opcode, pos, body, end, &mut w, &mut channels)? {
            Next::Go => {}
            Next::Stop => break,
            Next::Done => return Ok(w),
        }
        pos = end;
        w.complete_until = pos as u64;
    }
    Ok(w)
}

/// What a record outside the chunks means for [`walk`].
enum Next {
    /// Read on after it.
    Go,
    /// A damaged record: the walk stops before it.
    Stop,
    /// The end of the data section (or a footer): the walk is done.
    Done,
}

/// Takes the complete record `opcode` at `pos` (body `body..end`) outside the chunks.
fn top_record<'a>(
    bytes: &'a [u8],
    opcode: u8,
    pos: usize,
    body: usize,
    end: usize,
    w: &mut Walk<'a>,
    channels: &mut std::collections::BTreeSet<u16>,
) -> Result<Next> {
    let data = &bytes[body..end];
    match opcode {
        op::HEADER => {
            if !record_fields_fit(opcode, data) {
                w.stop = format!("a damaged {} record at byte {pos}", opcode_name(opcode));
                return Ok(Next::Stop);
            }
            if let Ok(records::Record::Header(h)) = mcap::parse_record(opcode, data) {
                w.header = Some(h);
            }
        }
        op::SCHEMA | op::CHANNEL | op::MESSAGE => {
            let parsed = take_item(opcode, data, w, channels)?;
            if !parsed {
                w.stop = format!("a damaged {} record at byte {pos}", opcode_name(opcode));
                return Ok(Next::Stop);
            }
        }
        op::DATA_END => {
            w.complete_until = end as u64;
            // Intact if the summary and footer after it read, and nothing follows.
            w.intact = records_fit(bytes, end).is_ok()
                && matches!(mcap::Summary::read(bytes), Ok(Some(_)))
                && bytes.ends_with(mcap::MAGIC);
            w.stop = if w.intact {
                "complete file".into()
            } else {
                "the summary after the data section is cut short".into()
            };
            return Ok(Next::Done);
        }
        op::FOOTER => {
            w.complete_until = end as u64;
            w.stop = "a footer without data end".into();
            return Ok(Next::Done);
        }
        // Message indexes are rebuilt; this crate's writer writes no attachments or metadata.
        _ => {}
    }
    Ok(Next::Go)
}

/// Reads the records of the chunk whose body starts at `body`; returns the offset after
/// the chunk if it is complete, None if the file ends inside it.
fn walk_chunk<'a>(
    bytes: &'a [u8],
    body: usize,
    record_len: u64,
    w: &mut Walk<'a>,
    channels: &mut std::collections::BTreeSet<u16>,
) -> Result<Option<usize>> {
    let at = body - 9;
    let Some((records_start, declared_end)) = chunk_records(bytes, body, record_len, w)? else { return Ok(None) };
    let open = record_len == u64::MAX;
    let records_end = declared_end.map_or(bytes.len(), |e| e.min(bytes.len()));
    let mut p = records_start;
    while p < records_end {
        let (Some(&opcode), Some(l)) = (bytes.get(p), le_u64(bytes, p + 1)) else { break };
        let Some(end) = usize::try_from(l).ok().and_then(|l| (p + 9).checked_add(l)).filter(|&e| e <= records_end)
        else {
            break;
        };
        if !take_item(opcode, &bytes[p + 9..end], w, channels)? {
            w.stop = format!("a damaged {} record at byte {p} in the chunk at byte {at}", opcode_name(opcode));
            return Ok(None);
        }
        p = end;
        w.complete_until = p as u64;
    }
    let chunk_end = usize::try_from(record_len).ok().and_then(|l| body.checked_add(l));
    match (declared_end, chunk_end) {
        (Some(e), Some(c)) if e <= bytes.len() && p == e && c <= bytes.len() => Ok(Some(c)),
        (Some(e), _) if e <= bytes.len() && p != e => {
            w.stop = format!("a damaged record at byte {p} in the chunk at byte {at}");
            Ok(None)
        }
        _ => {
            let which = if open { "the unfinished chunk" } else { "the chunk" };
            w.stop = match bytes.len() - p {
                0 => format!("the file ends after a complete record in {which} at byte {at}"),
                n => format!("cut inside {which} at byte {at}, {n} bytes into a record"),
            };
            Ok(None)
        }
    }
}

/// Where the records of the chunk whose body starts at `body` begin, and where they end
/// by its header (None: the chunk the writer had open, whose records run to the end of
/// the file). Ok(None) when the file ends inside the header; Err for a compressed chunk.
fn chunk_records(
    bytes: &[u8],
    body: usize,
    record_len: u64,
    w: &mut Walk<'_>,
) -> Result<Option<(usize, Option<usize>)>> {
    let at = body - 9;
    // message_start_time, message_end_time, uncompressed_size (u64), uncompressed_crc (u32),
    // compression (u32 length + bytes), records length (u64), records.
    let Some(compression_len) = le_u32(bytes, body + 28) else {
        w.stop = format!("cut inside the header of the chunk at byte {at}");
        return Ok(None);
    };
    let compression_at = body + 32;
    let records_len_at = compression_at + compression_len as usize;
    let Some(records_len) = le_u64(bytes, records_len_at) else {
        w.stop = format!("cut inside the header of the chunk at byte {at}");
        return Ok(None);
    };
    let compression = &bytes[compression_at..records_len_at];
    if !compression.is_empty() {
        bail!(
            "the chunk at byte {at} is compressed ({}): this tool reads uncompressed bags (as formation-recorder writes them)",
            String::from_utf8_lossy(compression)
        );
    }
    let records_start = records_len_at + 8;
    // The chunk the writer had open holds the placeholder length u64::MAX: its records
    // run to the end of the file.
    let open = record_len == u64::MAX;
    let declared_end =
        (!open).then(|| usize::try_from(records_len).ok().and_then(|l| records_start.checked_add(l))).flatten();
    Ok(Some((records_start, declared_end)))
}

/// Keeps a schema, channel or message record; false if it does not parse.
fn take_item<'a>(
    opcode: u8,
    data: &'a [u8],
    w: &mut Walk<'a>,
    channels: &mut std::collections::BTreeSet<u16>,
) -> Result<bool> {
    if !record_fields_fit(opcode, data) {
        return Ok(false);
    }
    let record = match mcap::parse_record(opcode, data) {
        Ok(r) => r,
        Err(_) => return Ok(false),
    };
    match record {
        records::Record::Schema { header, data: std::borrow::Cow::Borrowed(d) } => {
            w.items.push(Item::Schema { id: header.id, name: header.name, encoding: header.encoding, data: d })
        }
        records::Record::Channel(c) => {
            channels.insert(c.id);
            w.items.push(Item::Channel(c))
        }
        records::Record::Message { header, data: std::borrow::Cow::Borrowed(d) } => {
            if channels.contains(&header.channel_id) {
                w.items.push(Item::Message { header, data: d })
            } else {
                w.orphans += 1
            }
        }
        // Indexes, attachments and unknown records inside a chunk: not kept.
        _ => {}
    }
    Ok(true)
}

impl Walk<'_> {
    /// Counts and time span of the messages read.
    pub fn recovered(&self, file: &Path) -> Recovered {
        let mut schemas: BTreeMap<u16, &str> = BTreeMap::new();
        let mut channels: BTreeMap<u16, TopicMetadata> = BTreeMap::new();
        let (mut start, mut end, mut messages) = (u64::MAX, 0u64, 0u64);
        for item in &self.items {
            match item {
                Item::Schema { id, name, .. } => {
                    schemas.insert(*id, name);
                }
                Item::Channel(c) => {
                    channels.entry(c.id).or_insert_with(|| TopicMetadata {
                        name: c.topic.clone(),
                        type_name: schemas.get(&c.schema_id).map(|s| s.to_string()).unwrap_or_default(),
                        qos_yaml: c.metadata.get("offered_qos_profiles").cloned().unwrap_or_default(),
                        count: 0,
                    });
                }
                Item::Message { header, .. } => {
                    if let Some(c) = channels.get_mut(&header.channel_id) {
                        c.count += 1;
                    }
                    messages += 1;
                    start = start.min(header.log_time);
                    end = end.max(header.log_time);
                }
            }
        }
        let topics: Vec<TopicMetadata> = channels.into_values().collect();
        Recovered {
            summary: BagSummary {
                file: file.to_path_buf(),
                messages,
                start_ns: if messages == 0 { 0 } else { start },
                end_ns: end,
                topics: topics.iter().map(|t| (t.name.clone(), t.type_name.clone(), t.count)).collect(),
            },
            topics,
            kept_bytes: self.complete_until,
            lost_bytes: self.file_len - self.complete_until,
            stop: self.stop.clone(),
            intact: self.intact,
            orphans: self.orphans,
        }
    }

    /// Writes the records read as a complete MCAP file (chunks, message indexes,
    /// summary), schema and channel ids and every message's bytes and times unchanged.
    fn write_mcap<W: Write + Seek>(&self, out: W) -> Result<()> {
        let (profile, library) = match &self.header {
            Some(h) => (h.profile.clone(), h.library.clone()),
            None => ("ros2".to_string(), concat!("auv-formation ", env!("CARGO_PKG_VERSION")).to_string()),
        };
        let mut writer = write_options().profile(profile).library(library).create(out)?;
        for item in &self.items {
            match item {
                Item::Schema { id, name, encoding, data } => {
                    writer.add_schema_with_id(*id, name, encoding, data)?;
                }
                Item::Channel(c) => {
                    writer.add_channel_with_id(c.id, c.schema_id, &c.topic, &c.message_encoding, &c.metadata)?;
                }
                Item::Message { header, data } => writer.write_to_known_channel(header, data)?,
            }
        }
        writer.finish()?;
        Ok(())
    }
}

/// The bag's MCAP file: the one `*.mcap` in the folder (or the file itself).
pub fn mcap_file(bag: &Path) -> Result<PathBuf> {
    if bag.is_file() {
        return Ok(bag.to_path_buf());
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(bag)
        .with_context(|| format!("cannot read the bag folder {}", bag.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    match files.len() {
        1 => Ok(files.remove(0)),
        0 => bail!("{} holds no .mcap file; pass a bag folder written by formation-recorder", bag.display()),
        n => bail!("{} holds {n} .mcap files; pass one of them", bag.display()),
    }
}

/// What [`reindex`] did.
#[derive(Debug)]
pub struct Reindexed {
    pub recovered: Recovered,
    /// Where the original file went (None: it was intact and is left as it is).
    pub broken: Option<PathBuf>,
}

/// Rebuilds a bag cut short (`ros2 bag reindex`, `mcap recover`): reads every complete
/// record of its MCAP file, writes them as a complete MCAP file under the original name
/// (the original moves aside to `<file>.broken`) and writes `metadata.yaml` for it. An
/// intact file is left as it is; only `metadata.yaml` is rewritten.
pub fn reindex(bag: &Path) -> Result<Reindexed> {
    let file = mcap_file(bag)?;
    let dir = file.parent().map(Path::to_path_buf).unwrap_or_default();
    let file_name = file.file_name().and_then(|s| s.to_str()).context("the bag file name is not UTF-8")?.to_string();
    let bytes = std::fs::read(&file).with_context(|| format!("cannot read {}", file.display()))?;
    let walk = walk(&bytes).with_context(|| format!("{}", file.display()))?;
    let recovered = walk.recovered(&file);
    if walk.intact {
        write_metadata(&dir, &file_name, &recovered.summary, &recovered.topics)?;
        return Ok(Reindexed { recovered, broken: None });
    }
    let broken = dir.join(format!("{file_name}.broken"));
    if broken.exists() {
        bail!("{} exists already (an earlier reindex?): move it away first", broken.display());
    }
    let temp = dir.join(format!("{file_name}.reindex-tmp"));
    let written = File::create(&temp)
        .map_err(anyhow::Error::from)
        .and_then(|f| {
            let mut out = io::BufWriter::new(f);
            walk.write_mcap(&mut out)?;
            out.into_inner().map_err(|e| e.into_error())?.sync_all()?;
            Ok(())
        })
        .with_context(|| format!("cannot write the rebuilt file {}", temp.display()));
    if let Err(e) = written {
        let _ = std::fs::remove_file(&temp);
        return Err(e);
    }
    std::fs::rename(&file, &broken)
        .with_context(|| format!("cannot move {} aside to {}", file.display(), broken.display()))?;
    std::fs::rename(&temp, &file).with_context(|| format!("cannot move {} to {}", temp.display(), file.display()))?;
    write_metadata(&dir, &file_name, &recovered.summary, &recovered.topics)?;
    Ok(Reindexed { recovered, broken: Some(broken) })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lp(s: &[u8]) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s);
        v
    }

    #[test]
    fn declared_lengths_must_fit_their_record() {
        // Header: two strings. By hand: 4+4 "ros2" + 4+0 "" = 12 bytes.
        let header = [lp(b"ros2"), lp(b"")].concat();
        assert_eq!(header.len(), 12);
        assert!(record_fields_fit(op::HEADER, &header));
        assert!(!record_fields_fit(op::HEADER, &header[..11]), "the second prefix cut");
        let mut long = header.clone();
        long[..4].copy_from_slice(&0xf1f1_f16cu32.to_le_bytes()); // the fuzzer's 4-GB string
        assert!(!record_fields_fit(op::HEADER, &long));
        // Channel: id, schema id, topic, encoding, map<string, string> of byte length 14.
        let entry = [lp(b"k"), lp(b"v")].concat(); // 4+1 + 4+1 = 10
        let map = [(entry.len() as u32).to_le_bytes().to_vec(), entry.clone()].concat();
        let channel = [vec![1, 0, 1, 0], lp(b"/t"), lp(b"cdr"), map.clone()].concat();
        assert!(record_fields_fit(op::CHANNEL, &channel));
        // An entry string that claims more than the map holds.
        let mut bad = channel.clone();
        let at = channel.len() - entry.len();
        bad[at..at + 4].copy_from_slice(&100u32.to_le_bytes());
        assert!(!record_fields_fit(op::CHANNEL, &bad));
        // Message: 22 fixed bytes, then data running to the end.
        assert!(record_fields_fit(op::MESSAGE, &[0; 22]));
        assert!(!record_fields_fit(op::MESSAGE, &[0; 21]));
        // The fuzzer's file: refused whole, and the salvaging walk stops at the header.
        let found =
            std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../fuzz/regressions/bag/header-string-4gb.mcap"))
                .unwrap();
        assert!(lengths_fit(&found).unwrap_err().contains("header record at byte 8"));
        let w = walk(&found).unwrap();
        assert!(w.stop.contains("a damaged header record at byte 8"), "{}", w.stop);
        // The second finding: a chunk inside a chunk whose compression name claims 4 GB.
        let nested =
            std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../fuzz/regressions/bag/chunk-in-chunk-4gb.mcap"))
                .unwrap();
        assert!(walk(&nested).is_ok_and(|w| w.stop.contains("a damaged chunk record")));
        // The third: a chunk index in a chunk whose compression name claims 2.3 GB (the
        // layout once missed message_index_length before that name).
        let index = std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../fuzz/regressions/bag/chunk-index-compression-2gb.mcap"
        ))
        .unwrap();
        assert!(walk(&index).is_ok_and(|w| w.stop.contains("a damaged")), "{:?}", walk(&index).map(|w| w.stop));
        // A chunk index by hand: 32 + (4 + 10) + 8 + (4 + 4) + 16 = 78 bytes.
        let map = [10u32.to_le_bytes().to_vec(), vec![1, 0], 7u64.to_le_bytes().to_vec()].concat();
        let chunk_index = [vec![0; 32], map, vec![0; 8], lp(b"zstd"), vec![0; 16]].concat();
        assert_eq!(chunk_index.len(), 78);
        assert!(record_fields_fit(0x08, &chunk_index));
        assert!(!record_fields_fit(0x08, &chunk_index[..77]));
        // The fourth: a map of (u16, u64) entries whose byte length (4) is no multiple of
        // 10, so the parser reads a whole entry past it and takes the next bytes as the
        // compression name's length (3.5 GB).
        let mut short_map = chunk_index.clone();
        short_map[32..36].copy_from_slice(&4u32.to_le_bytes());
        assert!(!record_fields_fit(0x08, &short_map));
        let overshoot = std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../fuzz/regressions/bag/chunk-index-map-overshoot-3gb.mcap"
        ))
        .unwrap();
        assert!(walk(&overshoot).is_ok_and(|w| w.stop.contains("a damaged")), "{:?}", walk(&overshoot).map(|w| w.stop));
        // A real bag passes.
        let dir = temp_dir("fit");
        let _ = std::fs::remove_dir_all(&dir);
        let mut bag = BagWriter::create(&dir).unwrap();
        let qos = OfferedQos { reliable: true, transient_local: false, depth: 10 };
        let t = bag.add_topic::<msg::Link>("/l", qos).unwrap();
        bag.write(t, 1, &msg::Link { sender: 0, receiver: 1, weight: 1.0 }).unwrap();
        let file = bag.file();
        bag.finish().unwrap();
        assert_eq!(lengths_fit(&std::fs::read(&file).unwrap()), Ok(()));
        let _ = std::fs::remove_dir_all(&dir);
    }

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
