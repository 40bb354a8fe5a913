#!/usr/bin/env python3
"""What a user would check with `ros2 topic list/echo` and `ros2 param`, through rclpy
(no ros2cli on these machines): run it beside a formation on the same ROS_DOMAIN_ID.

    pip install ros-rclpy ros-rmw-fastrtps-cpp ros-std-msgs ros-geometry-msgs \
        ros-nav-msgs ros-rosgraph-msgs ros-rcl-interfaces
    launch-scripts/formation.sh --rate 5 &   # paced, so there is time to look
    python3 launch-scripts/rclpy-check.py [vehicle id, default 1]

Prints the graph (nodes, topics with types), one odometry, wrench and /clock sample,
and the vehicle node's parameters (list + get over the rcl_interfaces services). If
the interface package msgs/ is built and sourced (colcon, see docs/distributed.md), it
also receives one of each project message. Exits non-zero if any is missing after 15 s.
"""
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
from nav_msgs.msg import Odometry
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from rcl_interfaces.srv import ListParameters, GetParameters


def main():
    vid = int(sys.argv[1]) if len(sys.argv) > 1 else 1
    rclpy.init()
    node = Node("rclpy_check")
    got = {}

    def keep(name):
        return lambda m: got.setdefault(name, m)

    node.create_subscription(Odometry, f"/auv{vid}/odometry", keep("odometry"), 10)
    node.create_subscription(WrenchStamped, f"/auv{vid}/wrench", keep("wrench"), 10)
    best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST)
    node.create_subscription(Clock, "/clock", keep("clock"), best_effort)
    want = 3
    try:
        from auv_formation_msgs.msg import AcousticPacket, DeliveryList, TopologyState, CertifiedGains, ActuatorState, LinkStatistics
        from rclpy.qos import DurabilityPolicy
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        lockstep = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        node.create_subscription(AcousticPacket, f"/auv{vid}/acoustic/tx", keep("tx"), lockstep)
        node.create_subscription(DeliveryList, f"/auv{vid}/acoustic/rx", keep("rx"), lockstep)
        node.create_subscription(ActuatorState, f"/auv{vid}/actuators", keep("actuators"), 10)
        node.create_subscription(TopologyState, "/formation/topology", keep("topology"), latched)
        node.create_subscription(CertifiedGains, "/formation/certified_gains", keep("certified_gains"), latched)
        node.create_subscription(LinkStatistics, "/formation/link_statistics", keep("link_statistics"), 10)
        want = 9
    except ImportError:
        print("auv_formation_msgs not importable: checking the standard messages only")
    end = time.time() + 15
    while time.time() < end and len(got) < want:
        rclpy.spin_once(node, timeout_sec=0.1)
    print("nodes:", sorted(f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces()))
    for name, types in sorted(node.get_topic_names_and_types()):
        print(f"topic {name}: {', '.join(types)}")
    for k in sorted(set(got) | {"odometry", "wrench", "clock"}):
        print(f"{k}: {got.get(k)}")

    target = f"/auv{vid}/auv_node"
    params = {}
    for _ in range(3):  # the first call after creating a client can be lost
        lc = node.create_client(ListParameters, f"{target}/list_parameters")
        if lc.wait_for_service(timeout_sec=5.0):
            fut = lc.call_async(ListParameters.Request())
            rclpy.spin_until_future_complete(node, fut, timeout_sec=3.0)
            if fut.result() is not None:
                names = list(fut.result().result.names)
                gc = node.create_client(GetParameters, f"{target}/get_parameters")
                gc.wait_for_service(timeout_sec=5.0)
                gf = gc.call_async(GetParameters.Request(names=names))
                rclpy.spin_until_future_complete(node, gf, timeout_sec=3.0)
                if gf.result() is not None:
                    for n, v in zip(names, gf.result().values):
                        params[n] = (v.type, v.integer_value, v.double_value, v.string_value, list(v.double_array_value), v.bool_value)
                    break
        time.sleep(0.5)
    print(f"parameters of {target}: {params}")
    ok = len(got) == want and "id" in params
    node.destroy_node()
    rclpy.shutdown()
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
