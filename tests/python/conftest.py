"""Fixtures of the rclpy harness: one distributed formation run, watched from Python.

A user can copy this as a template: it starts the project's launch script on a private
ROS_DOMAIN_ID, subscribes with the QoS a ROS user would pick, and keeps what it heard.
"""
import os
import pathlib
import subprocess
import threading
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from auv_formation_msgs.msg import AcousticPacket, CertifiedGains, LinkStatistics, TopologyState
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "paper.toml"
FOLLOWERS = 4
# Paced so the harness has time to look while the run goes on (1000 s simulated).
RATE = float(os.environ.get("HARNESS_RATE", "25"))

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
# /formation/certified_gains: one latched sample per law of run.controllers.
CERTIFICATES = QoSProfile(depth=8, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
BEST_EFFORT = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST)
# Odometry comes at 400 Hz per vehicle during an unpaced stretch: sensor-data QoS
# (best effort), as ROS users take high-rate state. A reliable rclpy reader here once
# stopped receiving one vehicle's odometry for the rest of a run on a loaded machine
# (docs/distributed.md, known limits); best effort only skips samples.
SENSOR = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST)


class Watcher:
    """Everything the harness heard, written by the executor thread."""

    def __init__(self, node):
        self.node = node
        self.lock = threading.Lock()
        self.odometry = {i: [] for i in range(FOLLOWERS + 1)}
        self.gains = []
        self.topology = []
        self.statistics = []
        self.clock = []
        for i in range(FOLLOWERS + 1):
            node.create_subscription(Odometry, f"/auv{i}/odometry", self._keep(self.odometry[i]), SENSOR)
        node.create_subscription(CertifiedGains, "/formation/certified_gains", self._keep(self.gains), CERTIFICATES)
        node.create_subscription(TopologyState, "/formation/topology", self._keep(self.topology), LATCHED)
        node.create_subscription(LinkStatistics, "/formation/link_statistics", self._keep(self.statistics), RELIABLE)
        node.create_subscription(Clock, "/clock", self._keep(self.clock), BEST_EFFORT)
        self.tx = node.create_publisher(AcousticPacket, "/auv1/acoustic/tx",
                                        QoSProfile(depth=32, reliability=ReliabilityPolicy.RELIABLE))

    def _keep(self, into):
        def keep(msg):
            with self.lock:
                into.append(msg)
        return keep

    def wait_for(self, what, timeout=60.0):
        end = time.time() + timeout
        while time.time() < end:
            with self.lock:
                if what():
                    return True
            time.sleep(0.05)
        return False


@pytest.fixture(scope="session")
def domain():
    # Private per run: two harnesses (or a formation on the default domain) never meet.
    return 150 + os.getpid() % 80


@pytest.fixture(scope="session")
def run_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("distributed-run")


@pytest.fixture(scope="session")
def formation(domain, run_dir):
    """Starts the formation with the project's launch script and watches it.

    The launch script goes first and rclpy joins a few seconds later: a Fast DDS
    participant that is already up when RustDDS participants appear does not always
    learn every node's name (docs/distributed.md, known limits). The formation waits at
    step 0 for its certified gains meanwhile, and the latched topics are transient-local,
    so nothing the tests need is missed.
    """
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), BIN_DIR=os.environ.get("BIN_DIR", str(ROOT / "target" / "debug")))
    log = open(run_dir / "launch.log", "w")
    proc = subprocess.Popen(
        [str(ROOT / "launch-scripts" / "formation.sh"), "--run-dir", str(run_dir), "--rate", str(RATE),
         "--domain", str(domain), str(SCENARIO)],
        stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    time.sleep(3.0)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = Node("formation_harness", context=context)
    watcher = Watcher(node)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    watcher.proc = proc
    watcher.run_dir = run_dir
    watcher.domain = domain
    yield watcher
    if proc.poll() is None:
        os.killpg(proc.pid, 15)
        proc.wait(timeout=30)
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=context)


@pytest.fixture(scope="session")
def finished(formation):
    """Waits for the launch script to end; returns its exit code and output."""
    rc = formation.proc.wait(timeout=600)

    # The last odometry and statistics may still be in flight (or queued in this
    # process when the machine is busy): wait until the end of the run has arrived.
    def end_heard():
        last = [o[-1].header.stamp.sec for o in formation.odometry.values() if o]
        return (len(last) == FOLLOWERS + 1 and min(last) >= 999
                and formation.statistics and formation.statistics[-1].steps == 20000)
    formation.wait_for(end_heard, timeout=30.0)
    return rc, (formation.run_dir / "launch.log").read_text()
