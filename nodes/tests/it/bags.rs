//! Bags survive faults (issue 10): a bag cut short anywhere is rebuilt by `reindex` with
//! exactly the messages that were complete before the cut; the writer stops cleanly
//! under a file-size limit and on a real write error (EFBIG); `formation-bag info` ends
//! quietly on a closed pipe; the recorder's float flags give one-line errors. No DDS
//! except the one recorder-process test (domain 220).

use crate::support::TempDir;
use formation_nodes::bag::{self, BagError, BagWriter, OfferedQos, TopicId};
use formation_nodes::msg;
use std::os::unix::process::{CommandExt as _, ExitStatusExt as _};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BAG_TOOL: &str = env!("CARGO_BIN_EXE_formation-bag");
const RECORDER: &str = env!("CARGO_BIN_EXE_formation-recorder");
const QOS: OfferedQos = OfferedQos { reliable: true, transient_local: false, depth: 10 };

/// Held while a child is spawned: a child forked by another test thread would otherwise
/// hold, until its exec, a copy of the pipe the broken-pipe test closes.
static SPAWN: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn spawn(cmd: &mut Command) -> std::process::Child {
    let _one = SPAWN.lock().unwrap_or_else(|e| e.into_inner());
    cmd.spawn().unwrap()
}

/// `Command::output`, spawned under [`SPAWN`].
fn output(cmd: &mut Command) -> std::process::Output {
    spawn(cmd.stdout(Stdio::piped()).stderr(Stdio::piped())).wait_with_output().unwrap()
}

/// A child process killed (by its id) if the test ends before it does.
struct KillOnDrop(std::process::Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        if self.0.try_wait().ok().flatten().is_none() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// One message as it is stored: channel topic, sequence, log and publish time, bytes.
#[derive(Clone, Debug, PartialEq)]
struct Stored {
    topic: String,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
    data: Vec<u8>,
}

fn odometry(i: u64) -> msg::Odometry {
    let x = i as f64 * 0.01;
    let v = |a: f64| msg::Vector3 { x: a, y: -a, z: 0.5 * a };
    msg::Odometry {
        header: msg::Header { stamp: msg::Time::from_seconds(x), frame_id: "world".into() },
        child_frame_id: format!("auv{}", i % 3),
        pose: msg::PoseWithCovariance {
            pose: msg::Pose {
                position: msg::Point { x, y: 2.0 * x, z: -1.0 },
                orientation: msg::Quaternion { x: 0.0, y: 0.0, z: x.sin(), w: x.cos() },
            },
            covariance: std::array::from_fn(|k| (k as f64) * x),
        },
        twist: msg::TwistWithCovariance {
            twist: msg::Twist { linear: v(x), angular: v(-x) },
            covariance: std::array::from_fn(|k| (k as f64) - x),
        },
    }
}

/// Writes `steps` steps of three topics (odometry every step, clock every step, a link
/// every 7th): a few MB, several chunks. Returns the writer, unfinished.
fn write_steps(dir: &Path, steps: u64, limit: Option<u64>) -> (BagWriter, Result<(), BagError>) {
    let mut bag = BagWriter::create_with_limit(dir, limit).unwrap();
    let result = (|| {
        let clock = bag.add_topic::<msg::Clock>("/clock", QOS)?;
        let odom = bag.add_topic::<msg::Odometry>("/auv0/odometry", QOS)?;
        let link = bag.add_topic::<msg::Link>("/links", QOS)?;
        let write_step = |bag: &mut BagWriter, ids: (TopicId, TopicId, TopicId), i: u64| -> Result<(), BagError> {
            let t = i * 50_000_000;
            bag.write(ids.0, t, &msg::Clock { clock: msg::Time::from_seconds(i as f64 * 0.05) })?;
            bag.write(ids.1, t, &odometry(i))?;
            if i.is_multiple_of(7) {
                bag.write(ids.2, t, &msg::Link { sender: i as u32 % 5, receiver: 1, weight: i as f64 })?;
            }
            Ok(())
        };
        for i in 0..steps {
            write_step(&mut bag, (clock, odom, link), i)?;
        }
        Ok(())
    })();
    (bag, result)
}

/// Every message of a complete MCAP file, in file order, with the byte offset where its
/// record ends (from the file's own chunk and message indexes, not from `bag::walk`).
fn messages_with_ends(bytes: &[u8]) -> Vec<(Stored, u64)> {
    let messages: Vec<Stored> = mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            Stored {
                topic: m.channel.topic.clone(),
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
                data: m.data.into_owned(),
            }
        })
        .collect();
    let summary = mcap::Summary::read(bytes).unwrap().expect("a summary");
    let mut starts: Vec<(u64, String)> = Vec::new();
    for chunk in &summary.chunk_indexes {
        // Chunk record: opcode + length (9), header of an uncompressed chunk (40).
        let records = chunk.chunk_start_offset + 9 + 40 + chunk.compression.len() as u64;
        for (channel, entries) in summary.read_message_indexes(bytes, chunk).unwrap() {
            starts.extend(entries.iter().map(|e| (records + e.offset, channel.topic.clone())));
        }
    }
    starts.sort();
    assert_eq!(starts.len(), messages.len());
    messages
        .into_iter()
        .zip(starts)
        .map(|(m, (start, topic))| {
            assert_eq!(m.topic, topic, "index and stream agree on the file order");
            let end = start + 9 + 22 + m.data.len() as u64;
            (m, end)
        })
        .collect()
}

fn read_stored(bytes: &[u8]) -> Vec<Stored> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| {
            let m = m.expect("the rebuilt file reads to the end");
            Stored {
                topic: m.channel.topic.clone(),
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
                data: m.data.into_owned(),
            }
        })
        .collect()
}

fn yaml_value(yaml: &str, key: &str) -> u64 {
    let line = yaml.lines().find(|l| l.trim_start().starts_with(key)).unwrap_or_else(|| panic!("{key} in {yaml}"));
    line.split(':').nth(1).unwrap().trim().parse().unwrap()
}

fn yaml_after(yaml: &str, key: &str) -> u64 {
    // "duration:\n    nanoseconds: N": the value on the line after `key`.
    let mut lines = yaml.lines();
    lines.by_ref().find(|l| l.trim() == key).unwrap_or_else(|| panic!("{key} in {yaml}"));
    lines.next().unwrap().split(':').nth(1).unwrap().trim().parse().unwrap()
}

/// Deterministic offsets (splitmix64).
fn random_offsets(seed: u64, n: usize, below: u64) -> Vec<u64> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            (z ^ (z >> 31)) % below
        })
        .collect()
}

/// Checks a reindexed bag folder against the original's messages: a valid MCAP with a
/// summary holding exactly the messages complete before `cut`, metadata.yaml agreeing,
/// `formation-bag info` passing.
fn check_rebuilt(dir: &Path, original: &[(Stored, u64)], cut: u64, what: &str) {
    let file = dir.join("bag_0.mcap");
    let bytes = std::fs::read(&file).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap_or_else(|e| panic!("{what}: no summary: {e}")).unwrap();
    let got = read_stored(&bytes);
    let complete = original.iter().filter(|(_, end)| *end <= cut).count();
    let want: Vec<Stored> = original[..complete].iter().map(|(m, _)| m.clone()).collect();
    assert_eq!(got.len(), want.len(), "{what}: messages complete before the cut");
    assert!(got == want, "{what}: the rebuilt messages are the original's first {complete}");
    let stats = summary.stats.as_ref().expect("statistics");
    assert_eq!(stats.message_count, complete as u64, "{what}");
    assert!(!summary.chunk_indexes.is_empty() || complete == 0, "{what}: indexed");

    let meta = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
    assert_eq!(yaml_value(&meta, "message_count:"), complete as u64, "{what}: {meta}");
    if complete > 0 {
        let first = want.iter().map(|m| m.log_time).min().unwrap();
        let last = want.iter().map(|m| m.log_time).max().unwrap();
        assert_eq!(yaml_after(&meta, "starting_time:"), first, "{what}");
        assert_eq!(yaml_after(&meta, "duration:"), last - first, "{what}");
    }
    let out = output(Command::new(BAG_TOOL).arg("info").arg(dir));
    assert!(out.status.success(), "{what}: info: {}", String::from_utf8_lossy(&out.stderr));
    let first = String::from_utf8_lossy(&out.stdout).lines().next().unwrap_or("").to_string();
    assert!(first.ends_with(&format!(" {complete} messages")), "{what}: {first}");
}

#[test]
fn a_bag_cut_at_any_byte_is_rebuilt_with_every_message_complete_before_the_cut() {
    let tmp = TempDir::new("bag-cuts");
    let full = tmp.path.join("full").join("bag");
    let (bag, written) = write_steps(&full, 2000, None);
    written.unwrap();
    let summary = bag.finish().unwrap();
    let bytes = std::fs::read(&summary.file).unwrap();
    let original = messages_with_ends(&bytes);
    assert_eq!(original.len() as u64, summary.messages);
    assert!(original.len() > 4000, "a few thousand messages: {}", original.len());
    let chunks = mcap::Summary::read(&bytes).unwrap().unwrap().chunk_indexes;
    assert!(chunks.len() >= 2, "several chunks: {}", chunks.len());
    let len = bytes.len() as u64;
    let footer_at = len - 8 - 29;
    let data_end_at = mcap::read::footer(&bytes).unwrap().summary_start - 13;

    // Chosen places: inside the magic, the header, the first chunk's header, a schema
    // (they open the first chunk), exactly at and one byte past a message's end, inside
    // the message indexes after a chunk, inside the data end, the summary and just
    // before the footer; then random bytes.
    let first_chunk = chunks[0].chunk_start_offset;
    let records = first_chunk + 49;
    let mid = original[original.len() / 2].1;
    let mut cuts = vec![
        3,
        8,
        12,
        first_chunk + 5,
        first_chunk + 30,
        records + 20,
        records + 200,
        original[0].1 - 1,
        original[0].1,
        mid,
        mid + 1,
        mid - 10,
        chunks[0].chunk_start_offset + chunks[0].chunk_length + 5,
        data_end_at + 4,
        data_end_at + 13 + 100,
        footer_at - 1,
        footer_at + 10,
        len - 1,
        len,
    ];
    cuts.extend(random_offsets(10, 36, len));
    for (k, &cut) in cuts.iter().enumerate() {
        let what = format!("cut at byte {cut} of {len}");
        let dir = tmp.path.join(format!("cut{k}")).join("bag");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("bag_0.mcap"), &bytes[..cut as usize]).unwrap();
        // Half through the library, half through the command line.
        if k % 2 == 0 {
            let r = bag::reindex(&dir).unwrap_or_else(|e| panic!("{what}: {e:#}"));
            assert_eq!(r.broken.is_none(), cut == len, "{what}: an intact file is left as it is");
        } else {
            let out = output(Command::new(BAG_TOOL).arg("reindex").arg(&dir));
            let said = String::from_utf8_lossy(&out.stdout);
            assert!(out.status.success(), "{what}: {}", String::from_utf8_lossy(&out.stderr));
            let complete = original.iter().filter(|(_, end)| *end <= cut).count();
            assert!(said.contains(&format!("{complete} complete messages")), "{what}: {said}");
            if cut < len {
                assert!(said.contains("lost:") || said.contains("nothing lost"), "{what}: says what was lost: {said}");
            }
        }
        check_rebuilt(&dir, &original, cut, &what);
        if cut < len {
            let kept = std::fs::read(dir.join("bag_0.mcap.broken")).unwrap();
            assert_eq!(kept, &bytes[..cut as usize], "{what}: the original is kept as it was");
            let again = bag::reindex(&dir);
            assert!(again.is_ok(), "{what}: the rebuilt bag is intact: {:?}", again.err());
            assert!(again.unwrap().broken.is_none());
        }
    }
}

#[test]
fn a_bag_whose_writer_died_mid_chunk_keeps_every_flushed_message() {
    // What kill -9 leaves: the flushed part of the file, the open chunk still with the
    // placeholder length the writer fills in when the chunk closes.
    let tmp = TempDir::new("bag-killed");
    let (reference, written) = write_steps(&tmp.path.join("reference").join("bag"), 1500, None);
    written.unwrap();
    let reference = reference.finish().unwrap();
    let reference = messages_with_ends(&std::fs::read(&reference.file).unwrap());

    let dir = tmp.path.join("killed").join("bag");
    let (killed, written) = write_steps(&dir, 1500, None);
    written.unwrap();
    std::mem::forget(killed); // no finish, no flush: as after kill -9
    let bytes = std::fs::read(dir.join("bag_0.mcap")).unwrap();
    let cut = bytes.len() as u64;
    let complete = reference.iter().filter(|(_, end)| *end <= cut).count();
    let last_chunk_messages = reference.iter().filter(|(_, end)| *end <= cut).count()
        - mcap::MessageStream::new(&bytes).unwrap().take_while(|m| m.is_ok()).count();
    assert!(
        last_chunk_messages > 100,
        "the mcap crate's reader stops at the open chunk, {last_chunk_messages} messages before the cut"
    );
    // So does its sans-io reader told not to expect the end magic (its `recover` example).
    let options = mcap::sans_io::LinearReaderOptions::default().with_skip_end_magic(true);
    let linear = mcap::io::MessageReader::new_with_options(std::io::Cursor::new(&bytes), options)
        .take_while(|m| m.is_ok())
        .count();
    assert!(linear + 100 < complete, "the sans-io reader keeps {linear} of {complete}");
    assert!(!dir.join("metadata.yaml").exists());
    let out = output(Command::new(BAG_TOOL).arg("info").arg(&dir));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(err.contains("is cut short") && err.contains("formation-bag reindex"), "{err}");
    assert!(err.contains(&format!("{complete} complete messages")), "{err}");

    bag::reindex(&dir).unwrap();
    check_rebuilt(&dir, &reference, cut, "writer died mid-chunk");
}

#[test]
fn under_a_file_size_limit_the_writer_stops_with_a_finished_bag() {
    let tmp = TempDir::new("bag-limit");
    for (k, limit) in [30_000u64, 200_000, 1_500_000, 2_500_000].into_iter().enumerate() {
        let dir = tmp.path.join(format!("limit{k}")).join("bag");
        let (bag, written) = write_steps(&dir, 3000, Some(limit));
        match written {
            Err(BagError::Full { limit: l, .. }) => assert_eq!(l, limit),
            other => panic!("limit {limit}: {other:?}"),
        }
        let messages = bag.messages();
        let summary = bag.finish().unwrap_or_else(|e| panic!("limit {limit}: {e:#}"));
        let bytes = std::fs::read(&summary.file).unwrap();
        assert!(bytes.len() as u64 <= limit, "limit {limit}: {} bytes", bytes.len());
        assert!(
            bytes.len() as u64 > limit * 9 / 10 || limit < 50_000,
            "limit {limit}: stopped near the limit, at {}",
            bytes.len()
        );
        let stored = read_stored(&bytes);
        assert_eq!(stored.len() as u64, messages);
        assert!(bag::reindex(&dir).unwrap().broken.is_none(), "limit {limit}: intact");
        let meta = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
        assert_eq!(yaml_value(&meta, "message_count:"), messages);
    }
}

/// Child of `a_real_efbig_stops_the_writer_and_salvage_writes_metadata`: runs under a
/// file-size limit its parent set (with SIGXFSZ ignored) and writes with no limit known
/// to the writer, so the write itself fails.
#[test]
#[ignore = "run by its parent test under RLIMIT_FSIZE"]
fn efbig_child() {
    let Some(dir) = std::env::var_os("BAG_EFBIG_DIR") else { return };
    let dir = PathBuf::from(dir);
    let (bag, written) = write_steps(&dir, 3000, None);
    let Err(BagError::Write { error, .. }) = written else { panic!("no write error: {written:?}") };
    println!("write error: {error}");
    assert!(bag.failure().is_some());
    let messages = bag.messages();
    let recovered = bag.salvage().unwrap();
    println!("written {messages} recovered {}", recovered.summary.messages);
}

#[test]
fn a_real_efbig_stops_the_writer_and_salvage_writes_metadata() {
    let tmp = TempDir::new("bag-efbig");
    let dir = tmp.path.join("bag");
    const LIMIT: libc::rlim_t = 700_000;
    let mut child = Command::new(std::env::current_exe().unwrap());
    child
        .args(["--exact", "bags::efbig_child", "--ignored", "--nocapture", "--test-threads", "1"])
        .env("BAG_EFBIG_DIR", &dir);
    // SAFETY: only async-signal-safe calls between fork and exec.
    unsafe {
        child.pre_exec(|| {
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            let limit = libc::rlimit { rlim_cur: LIMIT, rlim_max: LIMIT };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &limit) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let out = output(&mut child);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{said}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(said.contains("write error: File too large (os error 27)"), "{said}");
    let line = said.lines().find(|l| l.starts_with("written ")).unwrap();
    let numbers: Vec<u64> = line.split_whitespace().filter_map(|w| w.parse().ok()).collect();
    let (written, recovered) = (numbers[0], numbers[1]);
    assert!(recovered > 0 && recovered <= written, "{line}");

    let file = dir.join("bag_0.mcap");
    assert_eq!(std::fs::metadata(&file).unwrap().len(), LIMIT, "the file filled up to the limit");
    let meta = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
    assert_eq!(yaml_value(&meta, "message_count:"), recovered);
    let r = bag::reindex(&dir).unwrap();
    assert_eq!(r.recovered.summary.messages, recovered);
    let stored = read_stored(&std::fs::read(&file).unwrap());
    assert_eq!(stored.len() as u64, recovered);
    // The rebuilt messages are the first ones written, in order.
    let clock: Vec<u64> = stored.iter().filter(|m| m.topic == "/clock").map(|m| m.log_time).collect();
    assert!(clock.iter().enumerate().all(|(i, &t)| t == i as u64 * 50_000_000));
}

#[test]
fn formation_bag_info_ends_quietly_on_a_closed_pipe() {
    let tmp = TempDir::new("bag-pipe");
    let dir = tmp.path.join("bag");
    let (bag, written) = write_steps(&dir, 50, None);
    written.unwrap();
    bag.finish().unwrap();
    for _ in 0..3 {
        // No other child is spawned until this one is gone, so no one else holds the
        // pipe's read end.
        let _one = SPAWN.lock().unwrap_or_else(|e| e.into_inner());
        // A pipe whose reader is gone before the child starts (`| head -1` once head exited).
        let mut fds = [0; 2];
        // SAFETY: pipe2 writes two descriptors into the array it is given.
        assert_eq!(unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) }, 0);
        // SAFETY: both descriptors were just created and are owned here alone.
        let (reader, writer) = unsafe {
            use std::os::fd::FromRawFd as _;
            (std::os::fd::OwnedFd::from_raw_fd(fds[0]), std::os::fd::OwnedFd::from_raw_fd(fds[1]))
        };
        drop(reader);
        let child = Command::new(BAG_TOOL)
            .arg("info")
            .arg(&dir)
            .stdout(Stdio::from(writer))
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{err}");
        assert!(err.is_empty(), "quiet: {err}");
        assert_eq!(out.status.signal(), Some(libc::SIGPIPE), "ended by SIGPIPE: {:?}", out.status);
    }
}

#[test]
fn recorder_float_flags_out_of_range_are_one_line_errors() {
    let tmp = TempDir::new("bag-flags");
    let scenario = crate::support::short_paper(&tmp.path, "s.toml", 10.0, 1);
    for (flag, value) in [
        ("--idle-timeout", "nan"),
        ("--idle-timeout", "0"),
        ("--idle-timeout", "-1"),
        ("--end-grace", "1e300"),
        ("--end-grace", "inf"),
        ("--end-timeout", "-0.5"),
        ("--end-timeout", "NaN"),
    ] {
        let out = output(
            Command::new(RECORDER).arg("--scenario").arg(&scenario).arg("--out").arg(tmp.path.join("never")).args([
                "--domain",
                "229",
                &format!("{flag}={value}"),
            ]),
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flag} {value}: {err}");
        assert!(!err.contains("panicked"), "{flag} {value}: {err}");
        let first = err.lines().next().unwrap_or("");
        assert!(first.starts_with("error: invalid value") && first.contains(flag), "{flag} {value}: {err}");
        assert!(!tmp.path.join("never").exists());
    }
}

/// The recorder process under `ulimit -f`, recording /clock from this test: it stops
/// before the limit, says so in one line naming the file, exits 6 and leaves a finished,
/// readable bag.
#[test]
fn the_recorder_under_a_file_size_limit_exits_6_with_a_finished_bag() {
    use formation_nodes::ros::{self, RosNode};
    let tmp = TempDir::new("bag-recorder-limit");
    let scenario = crate::support::short_paper(&tmp.path, "s.toml", 10.0, 1);
    let out = tmp.path.join("bag");
    const LIMIT: libc::rlim_t = 120_000;
    let domain = 220;
    let mut recorder = Command::new(RECORDER);
    recorder
        .arg("--scenario")
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .args(["--domain", &domain.to_string(), "--idle-timeout", "30"])
        .stderr(std::fs::File::create(tmp.path.join("recorder.log")).unwrap());
    // SAFETY: only async-signal-safe calls between fork and exec.
    unsafe {
        recorder.pre_exec(|| {
            let limit = libc::rlimit { rlim_cur: LIMIT, rlim_max: LIMIT };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &limit) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let mut recorder = KillOnDrop(spawn(&mut recorder));
    let mut node = RosNode::new(domain, "/", "bag_test_clock", &[]).unwrap();
    let clock = node.publisher::<msg::Clock>("/clock", ros::clock_qos()).unwrap();
    let deadline = Instant::now() + Duration::from_secs(40);
    let mut sent = 0u64;
    let status = loop {
        if let Some(status) = recorder.0.try_wait().unwrap() {
            break status;
        }
        assert!(
            Instant::now() < deadline,
            "the recorder did not stop at the limit ({sent} sent): {}",
            std::fs::read_to_string(tmp.path.join("recorder.log")).unwrap_or_default()
        );
        for _ in 0..20 {
            ros::publish(&clock, msg::Clock { clock: msg::Time::from_seconds(sent as f64 * 0.05) });
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    let err = std::fs::read_to_string(tmp.path.join("recorder.log")).unwrap();
    assert_eq!(status.code(), Some(bag::EXIT_WRITE_FAILED as i32), "{err}");
    let last = err.lines().last().unwrap_or("");
    assert!(last.contains("error: the bag file") && last.contains("bag_0.mcap"), "{err}");
    assert!(last.contains("file-size limit") && last.contains("finished and readable"), "{err}");
    println!("the recorder said: {last}");
    let bytes = std::fs::read(out.join("bag_0.mcap")).unwrap();
    assert!(bytes.len() as u64 <= LIMIT);
    let stored = read_stored(&bytes);
    assert!(stored.iter().filter(|m| m.topic == "/clock").count() > 100, "{} messages", stored.len());
    let info = output(Command::new(BAG_TOOL).arg("info").arg(&out));
    assert!(info.status.success(), "{}", String::from_utf8_lossy(&info.stderr));
    assert!(out.join("metadata.yaml").exists());
}

/// The recorder process meets a real EFBIG (the limit lowered under it with prlimit, so
/// it could not see it coming): SIGXFSZ does not kill it; it stops writing, names the
/// file and the OS error in one line, writes metadata.yaml, exits 6, and reindex then
/// rebuilds the bag with the messages metadata.yaml counted.
#[test]
fn the_recorder_meeting_efbig_exits_6_and_the_bag_is_reindexed() {
    use formation_nodes::ros::{self, RosNode};
    let tmp = TempDir::new("bag-recorder-efbig");
    let scenario = crate::support::short_paper(&tmp.path, "s.toml", 10.0, 1);
    let out = tmp.path.join("bag");
    let log = tmp.path.join("recorder.log");
    const LIMIT: libc::rlim_t = 150_000;
    let domain = 221;
    let mut recorder = Command::new(RECORDER);
    recorder
        .arg("--scenario")
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .args(["--domain", &domain.to_string(), "--idle-timeout", "30"])
        .stderr(std::fs::File::create(&log).unwrap());
    let mut recorder = KillOnDrop(spawn(&mut recorder));
    let deadline = Instant::now() + Duration::from_secs(40);
    while !std::fs::read_to_string(&log).unwrap().contains("recording ") {
        assert!(Instant::now() < deadline, "the recorder did not start");
        std::thread::sleep(Duration::from_millis(20));
    }
    let limit = libc::rlimit { rlim_cur: LIMIT, rlim_max: LIMIT };
    // SAFETY: prlimit reads the new limit from the struct it is given.
    let set =
        unsafe { libc::prlimit(recorder.0.id() as libc::pid_t, libc::RLIMIT_FSIZE, &limit, std::ptr::null_mut()) };
    assert_eq!(set, 0, "prlimit: {}", std::io::Error::last_os_error());

    let mut node = RosNode::new(domain, "/", "bag_test_clock", &[]).unwrap();
    let clock = node.publisher::<msg::Clock>("/clock", ros::clock_qos()).unwrap();
    let mut sent = 0u64;
    let status = loop {
        if let Some(status) = recorder.0.try_wait().unwrap() {
            break status;
        }
        assert!(
            Instant::now() < deadline,
            "the recorder did not stop at EFBIG ({sent} sent): {}",
            std::fs::read_to_string(&log).unwrap_or_default()
        );
        for _ in 0..20 {
            ros::publish(&clock, msg::Clock { clock: msg::Time::from_seconds(sent as f64 * 0.05) });
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    let err = std::fs::read_to_string(&log).unwrap();
    assert_eq!(status.code(), Some(bag::EXIT_WRITE_FAILED as i32), "{status:?}: {err}");
    let last = err.lines().last().unwrap_or("");
    assert!(last.contains("error: cannot write the bag file") && last.contains("bag_0.mcap"), "{err}");
    assert!(last.contains("File too large (os error 27)") && last.contains("formation-bag reindex"), "{err}");
    println!("the recorder said: {last}");
    let file = out.join("bag_0.mcap");
    assert_eq!(std::fs::metadata(&file).unwrap().len(), LIMIT);
    let meta = std::fs::read_to_string(out.join("metadata.yaml")).unwrap();
    let counted = yaml_value(&meta, "message_count:");
    assert!(counted > 1000, "{counted} messages in metadata.yaml");

    let r = output(Command::new(BAG_TOOL).arg("reindex").arg(&out));
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let stored = read_stored(&std::fs::read(&file).unwrap());
    assert_eq!(stored.len() as u64, counted);
    let info = output(Command::new(BAG_TOOL).arg("info").arg(&out));
    assert!(info.status.success(), "{}", String::from_utf8_lossy(&info.stderr));
}

/// kill -9 of the recorder process while it records: the bag has no summary and no
/// metadata.yaml; `formation-bag reindex` rebuilds it with every complete message, the
/// ones of the chunk the recorder had open included.
#[test]
fn a_recorder_killed_with_sigkill_leaves_a_bag_reindex_rebuilds() {
    use formation_nodes::ros::{self, RosNode};
    let tmp = TempDir::new("bag-recorder-kill");
    let scenario = crate::support::short_paper(&tmp.path, "s.toml", 10.0, 1);
    let out = tmp.path.join("bag");
    let log = tmp.path.join("recorder.log");
    let domain = 222;
    let mut recorder = Command::new(RECORDER);
    recorder
        .arg("--scenario")
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .args(["--domain", &domain.to_string(), "--idle-timeout", "30"])
        .stderr(std::fs::File::create(&log).unwrap());
    let mut recorder = KillOnDrop(spawn(&mut recorder));
    let mut node = RosNode::new(domain, "/", "bag_test_odometry", &[]).unwrap();
    let odom = node.publisher::<msg::Odometry>("/auv0/odometry", ros::telemetry_qos()).unwrap();
    let file = out.join("bag_0.mcap");
    let deadline = Instant::now() + Duration::from_secs(40);
    let mut sent = 0u64;
    // Until the file holds a few chunks' worth and then some of an open one.
    while std::fs::metadata(&file).map_or(0, |m| m.len()) < 1_300_000 {
        assert!(recorder.0.try_wait().unwrap().is_none(), "{}", std::fs::read_to_string(&log).unwrap());
        assert!(Instant::now() < deadline, "the recorder did not record ({sent} sent)");
        for _ in 0..5 {
            ros::publish(&odom, odometry(sent));
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    recorder.0.kill().unwrap(); // SIGKILL
    recorder.0.wait().unwrap();
    assert!(!out.join("metadata.yaml").exists());
    let bytes = std::fs::read(&file).unwrap();
    let stream = mcap::MessageStream::new(&bytes).unwrap().take_while(|m| m.is_ok()).count();

    let r = output(Command::new(BAG_TOOL).arg("reindex").arg(&out));
    let said = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    println!("{said}");
    let stored = read_stored(&std::fs::read(&file).unwrap());
    let odometry_times: Vec<u64> = stored.iter().filter(|m| m.topic == "/auv0/odometry").map(|m| m.log_time).collect();
    assert!(odometry_times.len() > 1000, "{} odometry messages", odometry_times.len());
    assert!(
        stored.len() > stream,
        "reindex keeps the open chunk the stream reader loses: {} vs {stream}",
        stored.len()
    );
    assert!(odometry_times.windows(2).all(|w| w[0] < w[1]), "in the order recorded");
    let meta = std::fs::read_to_string(out.join("metadata.yaml")).unwrap();
    assert_eq!(yaml_value(&meta, "message_count:"), stored.len() as u64);
    let info = output(Command::new(BAG_TOOL).arg("info").arg(&out));
    assert!(info.status.success(), "{}", String::from_utf8_lossy(&info.stderr));
}

/// A bag as the recorder writes it for a run: every vehicle's odometry and actuator
/// state of every step (`convert::odometry` / `actuator_state` of the in-process
/// records, the messages the vehicles publish) and the topology at each switch; with
/// `leave_out`, one (vehicle, step) odometry sample is not written.
fn bag_of_in_process_run(scenario: &Path, dir: &Path, leave_out: Option<(usize, u64)>) {
    use formation_nodes::{convert, names};
    let s = formation::files::load_scenario(scenario).unwrap();
    let mut every = s.clone();
    every.run.record_every = 1;
    let out = formation::sim::run(&every, s.run.controllers[0], |_, _| {});
    let mut bag = BagWriter::create(dir).unwrap();
    let odometry: Vec<TopicId> =
        (0..s.vehicles()).map(|v| bag.add_topic::<msg::Odometry>(&names::odometry(v), QOS).unwrap()).collect();
    let actuators: Vec<TopicId> =
        (0..s.vehicles()).map(|v| bag.add_topic::<msg::ActuatorState>(&names::actuators(v), QOS).unwrap()).collect();
    let topology = bag.add_topic::<msg::TopologyState>(names::TOPOLOGY, QOS).unwrap();
    let mut mode = None;
    for (n, c) in out.channel.iter().enumerate() {
        let t_ns = (n as f64 * s.run.control_period * 1e9).round() as u64;
        if mode != Some(c.active) {
            mode = Some(c.active);
            let m = msg::TopologyState {
                header: convert::header(n as f64 * s.run.control_period, convert::WORLD_FRAME),
                step: n as u64,
                mode: c.active.number() as u32,
                modes: s.topology.modes.len() as u32,
                topology_set: s.name.clone(),
                links: vec![],
            };
            bag.write(topology, t_ns, &m).unwrap();
        }
        for v in 0..s.vehicles() {
            let r = &out.records[v][n];
            if leave_out != Some((v, n as u64)) {
                bag.write(odometry[v], t_ns, &convert::odometry(v, r)).unwrap();
            }
            bag.write(actuators[v], t_ns, &convert::actuator_state(v, r)).unwrap();
        }
    }
    bag.finish().unwrap();
}

/// Issue 23, "bags equal the run": the export of a complete bag is the run's CSV, bit
/// for bit but for θ, ψ (quaternion → Euler) and η̇, η̈ (recomputed from them), bounded.
#[test]
fn the_export_of_a_complete_bag_reproduces_the_run() {
    let dir = TempDir::new("bag-export-equal");
    let scenario = crate::support::short_paper(&dir.path, "s.toml", 60.0, 2023);
    bag_of_in_process_run(&scenario, &dir.path.join("bag"), None);
    let out = dir.path.join("exported");
    let o = output(
        Command::new(BAG_TOOL)
            .arg("export")
            .arg(dir.path.join("bag"))
            .arg("--scenario")
            .arg(&scenario)
            .arg("--out")
            .arg(&out),
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}{stdout}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("every step of every vehicle is in the bag: 1200 steps of 5 vehicles"), "{stdout}");
    let m = crate::support::assert_export_equals_in_process(&scenario, &out.join("pd"));
    assert_eq!(m.rows, 5 * 300, "every 4th of 1200 steps, 5 vehicles");
}

/// Issue 23, "a loud failure": a bag without one vehicle's step is refused, naming
/// the topic and the step; `--allow-incomplete` exports the rest with a warning.
#[test]
fn the_export_of_a_bag_lacking_one_step_fails_naming_vehicle_and_step() {
    let dir = TempDir::new("bag-export-incomplete");
    let scenario = crate::support::short_paper(&dir.path, "s.toml", 10.0, 2024);
    bag_of_in_process_run(&scenario, &dir.path.join("bag"), Some((3, 117)));
    let export = |extra: &[&str]| {
        output(
            Command::new(BAG_TOOL)
                .arg("export")
                .arg(dir.path.join("bag"))
                .arg("--scenario")
                .arg(&scenario)
                .arg("--out")
                .arg(dir.path.join("exported"))
                .args(extra),
        )
    };
    let o = export(&[]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "one line: {stderr}");
    assert!(
        stderr.contains("the bag is incomplete, not the run: 1 of 200 steps lack some vehicle's telemetry: /auv3/odometry lacks 1 (step 117)"),
        "{stderr}"
    );
    assert!(!dir.path.join("exported/pd/auv3.csv").exists(), "nothing exported");
    let o = export(&["--allow-incomplete"]);
    let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("warning (--allow-incomplete): 1 of 200 steps lack"), "{stderr}");
    assert!(stdout.contains("199 steps of 5 vehicles"), "{stdout}");
}
