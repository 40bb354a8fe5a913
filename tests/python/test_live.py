"""The live view of the harness's recorded run (docs/live.md), read with Foxglove's own
`mcap` reader: `formation-bag foxglove` writes the companion MCAP of the bag; its
channels are JSON with JSON schemas under the names Foxglove knows, and every vehicle's
arrow in the scene sits at the bag's odometry of the same instant (decoded here with
mcap-ros2-support, independently of the Rust code that wrote both files).
"""
import json
import os
import subprocess

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from conftest import FOLLOWERS, ROOT, SCENARIO

ODOMETRY = [f"/auv{i}/odometry" for i in range(FOLLOWERS + 1)]


def arrow_centre(arrow):
    # The arrow's tail is half a hull behind the vehicle, along its body x axis.
    q = arrow["pose"]["orientation"]
    x, y, z, w = q["x"], q["y"], q["z"], q["w"]
    forward = (1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y))
    half = (arrow["shaft_length"] + arrow["head_length"]) / 2
    p = arrow["pose"]["position"]
    return tuple(p[k] + forward[i] * half for i, k in enumerate("xyz"))


def test_companion_mcap_shows_the_recorded_run(formation, finished, tmp_path):
    rc, log = finished
    assert rc == 0, log
    bins = os.environ.get("BIN_DIR", str(ROOT / "target" / "debug"))
    bag = formation.run_dir / "bag"
    out = tmp_path / "live.mcap"
    made = subprocess.run([f"{bins}/formation-bag", "foxglove", str(bag), "--scenario", str(SCENARIO),
                           "--out", str(out), "--frame-rate", "1"], capture_output=True, text=True, timeout=300)
    assert made.returncode == 0, made.stderr

    odometry = {}
    decoders = {}
    factory = DecoderFactory()
    with open(bag / "bag_0.mcap", "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(topics=ODOMETRY):
            if schema.id not in decoders:
                decoders[schema.id] = factory.decoder_for(channel.message_encoding, schema)
            m = decoders[schema.id](message.data)
            p = m.pose.pose.position
            odometry[(channel.topic, m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)] = (p.x, p.y, p.z)

    kinds = {}
    frames = checked = 0
    with open(out, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for c in summary.channels.values():
            s = summary.schemas[c.schema_id]
            kinds[c.topic] = (s.name, s.encoding, c.message_encoding)
            assert json.loads(s.data)["type"] == "object"
        for _, _, message in reader.iter_messages(topics=["/live/scene"]):
            scene = json.loads(message.data)
            frames += 1
            vehicles = [e for e in scene["entities"] if e["id"].startswith("auv")]
            assert len(vehicles) == FOLLOWERS + 1
            for e in vehicles:
                assert e["frame_id"] == "world_ned"
                want = odometry.get((f"/{e['id']}/odometry", message.log_time))
                if want is None:
                    continue  # a best-effort sample the recorder did not get
                got = arrow_centre(e["arrows"][0])
                assert max(abs(a - b) for a, b in zip(got, want)) < 1e-9, (e["id"], message.log_time)
                checked += 1
    assert kinds["/live/scene"] == ("foxglove.SceneUpdate", "jsonschema", "json")
    assert kinds["/live/tf"] == ("foxglove.FrameTransforms", "jsonschema", "json")
    assert kinds["/live/metrics"][1:] == ("jsonschema", "json")
    # One frame per simulated second of the 1000-s run, at a step every vehicle reported.
    assert frames >= 900, made.stdout
    assert checked >= 0.9 * frames * (FOLLOWERS + 1), (checked, frames)
