"""The distributed formation as a ROS 2 user sees it, through rclpy.

The `ros2` command-line tools are on no registry these machines reach, so rclpy (same
rmw layer) stands in for `ros2 node list`, `ros2 topic list -t`, `ros2 topic echo` and
`ros2 param get/set`. Tests run in file order against one run (see conftest.py).
"""
import math
import subprocess
import time

from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters

from auv_formation_msgs.msg import AcousticPacket
from conftest import FOLLOWERS, ROOT, SCENARIO

OFFSETS = {1: (-10.0, 0.0, 0.0), 2: (10.0, 0.0, 0.0), 3: (-20.0, 0.0, 0.0), 4: (20.0, 0.0, 0.0)}
PAPER_GAINS = (0.0273, 0.8375, 0.0848)

EXPECTED_NODES = {f"/auv{i}/auv_node" for i in range(FOLLOWERS + 1)} | {"/acoustic_channel", "/lmi_tool", "/formation_recorder"}
EXPECTED_TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/formation/certified_gains": "auv_formation_msgs/msg/CertifiedGains",
    "/formation/topology": "auv_formation_msgs/msg/TopologyState",
    "/formation/link_statistics": "auv_formation_msgs/msg/LinkStatistics",
}
for i in range(FOLLOWERS + 1):
    EXPECTED_TOPICS.update({
        f"/auv{i}/odometry": "nav_msgs/msg/Odometry",
        f"/auv{i}/wrench": "geometry_msgs/msg/WrenchStamped",
        f"/auv{i}/actuators": "auv_formation_msgs/msg/ActuatorState",
        f"/auv{i}/acoustic/tx": "auv_formation_msgs/msg/AcousticPacket",
        f"/auv{i}/acoustic/rx": "auv_formation_msgs/msg/DeliveryList",
    })


def call(node, srv_type, name, request, attempts=5):
    """A service call with retries: the first call after a client is created can be lost."""
    client = node.create_client(srv_type, name)
    try:
        assert client.wait_for_service(timeout_sec=10.0), f"{name} not served"
        for _ in range(attempts):
            future = client.call_async(request)
            end = time.time() + 2.0
            while not future.done() and time.time() < end:
                time.sleep(0.02)
            if future.done():
                return future.result()
        raise AssertionError(f"{name}: no reply after {attempts} attempts")
    finally:
        node.destroy_client(client)


def test_graph_matches_the_documented_interface(formation):
    node = formation.node

    def graph_complete():
        names = {f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces()}
        topics = dict(node.get_topic_names_and_types())
        return EXPECTED_NODES <= names and all(t in topics for t in EXPECTED_TOPICS)

    end = time.time() + 60
    while time.time() < end and not graph_complete():
        time.sleep(0.2)
    names = {f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces()}
    assert EXPECTED_NODES <= names, f"missing nodes: {EXPECTED_NODES - names}"
    topics = dict(node.get_topic_names_and_types())
    for topic, type_name in EXPECTED_TOPICS.items():
        assert topic in topics, f"missing topic {topic}"
        assert topics[topic] == [type_name], f"{topic}: {topics[topic]}"
    # Only the proper Clock type on /clock (ros2-client's own sim time would add Time).
    assert topics["/clock"] == ["rosgraph_msgs/msg/Clock"]


def test_parameters_are_served(formation):
    node = formation.node
    for i in (0, 2):
        reply = call(node, GetParameters, f"/auv{i}/auv_node/get_parameters", GetParameters.Request(names=["id", "role"]))
        assert [v.integer_value for v in reply.values[:1]] == [i]
        assert reply.values[1].string_value == ("leader" if i == 0 else "follower")
    # The parameters report what the node uses: a set request is refused with a reason.
    request = SetParameters.Request(parameters=[Parameter(name="id", value=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=7))])
    reply = call(node, SetParameters, "/auv2/auv_node/set_parameters", request)
    assert len(reply.results) == 1 and not reply.results[0].successful and reply.results[0].reason
    again = call(node, GetParameters, "/auv2/auv_node/get_parameters", GetParameters.Request(names=["id"]))
    assert again.values[0].integer_value == 2


def test_followers_hold_the_certified_gains(formation):
    # One certificate per law of the scenario's run.controllers; the followers run the
    # first (pd) and hold its gains.
    pd = lambda: [g for g in formation.gains if g.law == "pd"]
    assert formation.wait_for(pd), "no CertifiedGains of the pd law on /formation/certified_gains"
    g = pd()[-1]
    assert g.certified and g.reason_kind == "", (g.reason_kind, g.reason)
    assert (g.alpha, g.beta, g.gamma) == PAPER_GAINS
    assert g.h_d > 0.8 and g.modes == 4
    # Each follower says (as a parameter) that it steps with exactly those gains.
    assert formation.wait_for(lambda: len(formation.odometry[1]) > 0, timeout=120), "followers never moved"
    for i in range(1, FOLLOWERS + 1):
        reply = call(formation.node, GetParameters, f"/auv{i}/auv_node/get_parameters",
                     GetParameters.Request(names=["gains", "gains_certified"]))
        assert list(reply.values[0].double_array_value) == list(PAPER_GAINS)
        assert reply.values[1].bool_value


def test_garbage_on_the_acoustic_topics_is_sent_during_the_run(formation):
    """A hostile rclpy participant (no DDS Security) publishes garbage on /auv1/acoustic/tx
    while the run is in progress; test_channel_never_received_the_garbage checks the
    secured formation never took it (the launcher runs secured by default)."""
    def packet(sender, value):
        p = AcousticPacket()
        p.sender = sender
        p.step = 10
        p.eta = [value] * 5
        p.eta_dot = [0.0] * 5
        p.eta_ddot = [0.0] * 5
        return p

    assert formation.wait_for(lambda: formation.statistics or len(formation.odometry[1]) > 0, timeout=120), \
        "the run never started"
    for _ in range(5):
        formation.tx.publish(packet(1, math.nan))       # NaN state
        formation.tx.publish(packet(99, 1.0))           # a sender no scenario has
        time.sleep(0.05)
    assert formation.proc.poll() is None, "the garbage went out while the formation ran"


def test_run_completes(finished):
    rc, log = finished
    assert rc == 0, log


def test_channel_never_received_the_garbage(formation, finished):
    # Secured (DDS Security): only /auv1/auv_node may write /auv1/acoustic/tx, so the
    # unauthenticated writes never reach the channel, not even as counted rejects. (Without
    # security the channel's validation rejects and counts them: nodes/tests/it/distributed.rs.)
    assert formation.statistics, "no LinkStatistics heard: telemetry must stay readable without security"
    last = formation.statistics[-1]
    assert last.rejected_not_finite == 0, last
    assert last.rejected_unknown_sender == 0, last
    assert last.steps == 20000
    assert any(link.delivered > 0 for link in last.links)
    # The paper channel's accounting: every due packet is delivered or switched off.
    for link in last.links:
        assert link.sent == link.delivered + link.lost_switched_off, link
        assert link.lost_range == link.lost_collision == link.lost_burst == 0, link


def test_run_is_unaffected_by_the_garbage(formation, finished, tmp_path):
    # The distributed run equals the in-process reference, column by column (the
    # vehicles leave the formation-error column to the channel).
    subprocess.run([str(ROOT / "target" / "debug" / "formation-sim"), "run", str(SCENARIO), "--out", str(tmp_path),
                    "--controller", "pd"], check=True, capture_output=True)
    for i in range(FOLLOWERS + 1):
        ours = (formation.run_dir / f"auv{i}.csv").read_text().splitlines()
        reference = (tmp_path / "pd" / f"auv{i}.csv").read_text().splitlines()
        assert len(ours) == len(reference)
        for a, b in zip(ours[1:], reference[1:]):
            assert a.rsplit(",", 1)[0] == b.rsplit(",", 1)[0]


def test_formation_converges_in_odometry(formation, finished):
    last = {i: formation.odometry[i][-1] for i in range(FOLLOWERS + 1)}
    assert last[0].header.frame_id == "world_ned"
    assert last[1].child_frame_id == "auv1/base_link_frd"
    lead = last[0].pose.pose.position
    for i in range(1, FOLLOWERS + 1):
        p = last[i].pose.pose.position
        dx, dy, dz = p.x - lead.x - OFFSETS[i][0], p.y - lead.y - OFFSETS[i][1], p.z - lead.z - OFFSETS[i][2]
        heard = formation.odometry[i]
        assert math.sqrt(dx * dx + dy * dy + dz * dz) < 0.5, \
            f"follower {i} is off its slot ({len(heard)} odometry messages heard, last at t = {last[i].header.stamp.sec} s)"
    # The leader dives: depth (NED z) grows at 0.03 m/s.
    assert lead.z > 25.0


def test_clock_advances(formation, finished):
    stamps = [c.clock.sec + 1e-9 * c.clock.nanosec for c in formation.clock]
    assert len(stamps) > 10
    assert all(b >= a for a, b in zip(stamps, stamps[1:])), "clock went backwards"
    assert stamps[-1] > 900.0


def test_topology_state_is_latched_and_switches(formation, finished):
    modes = [t.mode for t in formation.topology]
    assert len(set(modes)) >= 3, modes
    assert modes[-1] == 0, "the union (mode 0) is in force at the end"
