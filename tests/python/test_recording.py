"""The run's bag, read back as a ROS user would.

launch-scripts/formation.sh records every topic by default into <run>/bag (a rosbag2
folder: bag_0.mcap + metadata.yaml, written by formation-recorder). Here it is opened
with Foxglove's `mcap` + `mcap-ros2-support` readers (they decode CDR from the schemas
stored in the file, no ROS install) and with `rosbags` (rosbag2's metadata.yaml and
storage, as `ros2 bag info/play` read them), and turned into the paper's figures.
Runs after test_formation.py (file order), on the same run.
"""
import os
import subprocess

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

from conftest import FOLLOWERS, ROOT, SCENARIO
from test_formation import EXPECTED_TOPICS

STEPS = 20000
PERIOD_NS = 50_000_000
GRID = [n * PERIOD_NS for n in range(STEPS)]
# Telemetry the vehicles publish every step (reliable; the run waits for the recorder).
EVERY_STEP = [f"/auv{i}/{t}" for i in range(FOLLOWERS + 1) for t in ("odometry", "wrench", "actuators")]
# Best-effort topics (lockstep traffic, /clock): what the recorder received.
BEST_EFFORT = [f"/auv{i}/acoustic/{t}" for i in range(FOLLOWERS + 1) for t in ("tx", "rx")] + ["/clock"]


class Bag:
    """One pass over the bag: log times of every topic, decoded odometry and the
    formation-wide topics."""

    def __init__(self, path):
        self.path = path
        self.times = {}
        self.decoded = {}
        keep = {f"/auv{i}/odometry" for i in range(FOLLOWERS + 1)} | {
            "/formation/topology", "/formation/certified_gains", "/formation/link_statistics"}
        decoders = {}
        factory = DecoderFactory()
        with open(path, "rb") as f:
            reader = make_reader(f)
            self.header = reader.get_header()
            summary = reader.get_summary()
            self.channels = {c.topic: c for c in summary.channels.values()}
            self.schemas = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
            self.counts = {summary.channels[i].topic: n for i, n in summary.statistics.channel_message_counts.items()}
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                self.times.setdefault(channel.topic, []).append(message.log_time)
                if channel.topic in keep:
                    if schema.id not in decoders:
                        decoders[schema.id] = factory.decoder_for(channel.message_encoding, schema)
                    self.decoded.setdefault(channel.topic, []).append(decoders[schema.id](message.data))


@pytest.fixture(scope="module")
def bag(formation, finished):
    rc, log = finished
    assert rc == 0, log
    path = formation.run_dir / "bag" / "bag_0.mcap"
    assert path.exists(), f"no bag in {formation.run_dir}: {sorted(os.listdir(formation.run_dir))}"
    return Bag(path)


def test_bag_holds_every_topic_with_its_ros_type(bag):
    assert bag.header.profile == "ros2"
    assert set(bag.channels) == set(EXPECTED_TOPICS)
    for topic, type_name in EXPECTED_TOPICS.items():
        assert bag.schemas[topic].name == type_name, topic
        assert bag.schemas[topic].encoding == "ros2msg"
        assert bag.channels[topic].message_encoding == "cdr"
        assert "offered_qos_profiles" in bag.channels[topic].metadata


def coverage(bag, topic):
    """Share of the run's steps the bag holds on a per-step topic (each step at most once)."""
    stamps = bag.times[topic]
    assert len(stamps) == len(set(stamps)), f"{topic}: a step recorded twice"
    assert set(stamps) <= set(GRID), f"{topic}: stamps off the step grid"
    return len(stamps) / STEPS


def test_telemetry_covers_the_run(bag):
    # The recorder takes part in the lockstep (docs/distributed.md, Recording): every
    # step of every vehicle is in the bag, or formation.sh fails.
    for topic in EVERY_STEP:
        share = coverage(bag, topic)
        assert share == 1.0, f"{topic}: only {100 * share:.3f} % of the steps recorded"
    # Odometry decodes from the stored schema and carries the step's stamp.
    odometry = bag.decoded["/auv3/odometry"]
    assert [o.header.stamp.sec * 10**9 + o.header.stamp.nanosec for o in odometry] == bag.times["/auv3/odometry"]
    assert odometry[0].child_frame_id == "auv3/base_link_frd"


def test_formation_wide_topics_cover_the_run(bag):
    gains = bag.decoded["/formation/certified_gains"]
    # One certificate per law of the scenario's run.controllers; the run's law (pd) certified.
    assert sorted(g.law for g in gains) == ["baseline", "pd"]
    assert [g.certified for g in gains if g.law == "pd"] == [True]
    topology = bag.decoded["/formation/topology"]
    assert topology[0].step == 0 and topology[-1].mode == 0
    assert len({t.mode for t in topology}) == 5, "four Markov modes and the union"
    assert [t.step for t in topology] == sorted(t.step for t in topology)
    assert bag.decoded["/formation/link_statistics"][-1].steps == STEPS


def test_best_effort_topics_span_the_run(bag):
    # Best effort may lose samples on a busy machine, as with `ros2 bag record`; the
    # run's first second and its end must be there, and most of it.
    for topic in BEST_EFFORT:
        stamps = set(bag.times[topic])
        assert min(stamps) <= 10**9 and max(stamps) >= GRID[-1], topic
        share = len(stamps & set(GRID)) / STEPS
        print(f"{topic}: {100 * share:.1f} % of the steps")
        assert share > 0.9, f"{topic}: only {100 * share:.1f} % of the steps recorded"


def test_bag_equals_the_run_folder(formation, bag):
    # The vehicles' own CSV (every 4th step) and the recorded odometry: the same doubles.
    for i in range(FOLLOWERS + 1):
        rows = (formation.run_dir / f"auv{i}.csv").read_text().splitlines()[1:]
        odometry = {o.header.stamp.sec * 10**9 + o.header.stamp.nanosec: o for o in bag.decoded[f"/auv{i}/odometry"]}
        compared = 0
        for row in rows:
            t, x, y, z = (float(v) for v in row.split(",")[:4])
            o = odometry.get(round(t * 1e9))
            if o is not None:
                p = o.pose.pose.position
                assert (p.x, p.y, p.z) == (x, y, z), f"auv{i} at t = {t}"
                compared += 1
        assert compared > 0.9 * len(rows), f"auv{i}: only {compared} of {len(rows)} rows in the bag"


def test_rosbag2_reader_opens_the_bag_folder(bag):
    typestore = get_typestore(Stores.EMPTY)
    with Reader(bag.path.parent) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == EXPECTED_TOPICS
        assert {c.topic: c.msgcount for c in reader.connections} == bag.counts
        assert reader.message_count == sum(bag.counts.values())
        types = {}
        for c in reader.connections:
            types.update(get_types_from_msg(c.msgdef.data, c.msgtype))
        typestore.register(types)
        odometry = [c for c in reader.connections if c.topic == "/auv1/odometry"]
        first = next(reader.messages(connections=odometry))
        m = typestore.deserialize_cdr(first[2], odometry[0].msgtype)
        assert m.pose.pose.position.x == bag.decoded["/auv1/odometry"][0].pose.pose.position.x


def test_figures_from_the_bag(formation, bag, tmp_path):
    bins = os.environ.get("BIN_DIR", str(ROOT / "target" / "debug"))
    subprocess.run([f"{bins}/formation-bag", "export", str(bag.path.parent), "--scenario", str(SCENARIO),
                    "--out", str(tmp_path)], check=True, capture_output=True)
    # The rebuilt records equal the run's own CSV (positions exactly; θ, ψ, η̇, η̈ to rounding).
    ours = (tmp_path / "pd" / "auv2.csv").read_text().splitlines()
    theirs = (formation.run_dir / "auv2.csv").read_text().splitlines()
    assert ours[0] == theirs[0] and len(ours) > 0.9 * len(theirs)
    by_time = {float(r.split(",")[0]): [float(v) for v in r.split(",")] for r in theirs[1:]}
    for row in ours[1:]:
        a = [float(v) for v in row.split(",")]
        b = by_time[a[0]]
        assert a[:4] == b[:4]
        assert max(abs(u - v) for u, v in zip(a[4:-1], b[4:-1])) < 1e-9
    out = subprocess.run([f"{bins}/formation-figures", str(tmp_path)], check=True, capture_output=True, text=True)
    pngs = sorted(p.name for p in (tmp_path / "figures").glob("*.png"))
    assert "fig03_topology.png" in pngs and "fig16_rudders.png" in pngs and "formation_error.png" in pngs, out.stdout
    report = (tmp_path / "figures" / "report.md").read_text()
    assert "certified for the pd law with" in report and "| pd | 4 |" in report


def test_a_bag_cut_short_is_reindexed_and_opens_with_rosbags(bag, tmp_path):
    # The run's bag cut at 60 % (as a kill -9 or a full disk leaves it: no summary, no
    # metadata.yaml), rebuilt by `formation-bag reindex`, then read as a ROS user would.
    bins = os.environ.get("BIN_DIR", str(ROOT / "target" / "debug"))
    cut_dir = tmp_path / "bag"
    cut_dir.mkdir()
    data = bag.path.read_bytes()
    cut = len(data) * 6 // 10
    (cut_dir / "bag_0.mcap").write_bytes(data[:cut])
    out = subprocess.run([f"{bins}/formation-bag", "reindex", str(cut_dir)], check=True, capture_output=True,
                         text=True)
    assert "complete messages" in out.stdout and "lost" in out.stdout, out.stdout
    assert (cut_dir / "bag_0.mcap.broken").read_bytes() == data[:cut]
    rebuilt = Bag(cut_dir / "bag_0.mcap")
    total = sum(rebuilt.counts.values())
    assert 0.5 * sum(bag.counts.values()) < total < sum(bag.counts.values())
    # Every topic holds the first messages of the original, in the same order.
    for topic, times in rebuilt.times.items():
        assert times == bag.times[topic][: len(times)], topic
    assert {t: len(v) for t, v in rebuilt.times.items()} == {t: n for t, n in rebuilt.counts.items() if n}
    typestore = get_typestore(Stores.EMPTY)
    with Reader(cut_dir) as reader:
        assert reader.message_count == total
        assert {c.topic: c.msgcount for c in reader.connections if c.msgcount} == {
            t: n for t, n in rebuilt.counts.items() if n}
        types = {}
        for c in reader.connections:
            types.update(get_types_from_msg(c.msgdef.data, c.msgtype))
        typestore.register(types)
        odometry = [c for c in reader.connections if c.topic == "/auv1/odometry"]
        first = next(reader.messages(connections=odometry))
        m = typestore.deserialize_cdr(first[2], odometry[0].msgtype)
        assert m.pose.pose.position.x == bag.decoded["/auv1/odometry"][0].pose.pose.position.x
