"""bag_analysis: the summary of a mission bag, from a small bag written with the real message definitions.

The bag is written with `rosbags` from the project's .msg files (no ROS
needed), with hand-picked messages whose summary figures are known.
"""
import sys
from pathlib import Path

import numpy as np
import pytest

TOP = Path(__file__).resolve().parents[2]
for extra in (TOP / "catkin_ws/src/auv_bt_exec/src", TOP / "catkin_ws/src/bt_synth_py/src"):
    if str(extra) not in sys.path:
        sys.path.append(str(extra))

from rosbags.rosbag1 import Writer  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

from auv_bt_exec.bag_analysis import analyse_bag  # noqa: E402

MSG_DIRS = {"auv_dynamics_cpp": TOP / "catkin_ws/src/auv_dynamics_cpp/msg",
            "auv_bt_exec": TOP / "catkin_ws/src/auv_bt_exec/msg"}
T0 = 100.0


@pytest.fixture(scope="module")
def store():
    ts = get_typestore(Stores.ROS1_NOETIC)
    types = {}
    for package, folder in MSG_DIRS.items():
        for path in sorted(folder.glob("*.msg")):
            types.update(get_types_from_msg(path.read_text(), f"{package}/msg/{path.stem}"))
    ts.register(types)
    return ts


def header(ts, t):
    Time = ts.types["builtin_interfaces/msg/Time"]
    sec = int(t)
    return ts.types["std_msgs/msg/Header"](seq=0, stamp=Time(sec=sec, nanosec=int(round((t - sec) * 1e9))),
                                           frame_id="map")


def write_bag(ts, path):
    T = ts.types
    status_type = "auv_bt_exec/msg/BTStatus"
    with Writer(path) as bag:
        conns = {}

        def put(topic, msgtype, t, msg):
            if topic not in conns:
                conns[topic] = bag.add_connection(topic, msgtype, typestore=ts)
            bag.write(conns[topic], int(t * 1e9), ts.serialize_ros1(msg, msgtype))

        for k in range(4):                                       # /fleet/state at T0 .. T0 + 3
            t = T0 + k
            state = T["auv_dynamics_cpp/msg/FleetState"](
                header=header(ts, t), names=["red_0", "blue_0"], poses=[], speeds=np.zeros(0), statuses=[],
                teams=["red", "blue"], coverage=np.array([0.1 * k, 0.0]))
            put("/fleet/state", "auv_dynamics_cpp/msg/FleetState", t, state)
        for kind, who in ((2, "red_0"), (3, "red_0"), (4, "blue_0"), (5, "red_0")):
            event = T["auv_dynamics_cpp/msg/WorldEvent"](header=header(ts, T0 + 1.5), type=kind, vehicle=who,
                                                         other="", x=0.0, y=0.0, value=1.0)
            put("/fleet/events", "auv_dynamics_cpp/msg/WorldEvent", T0 + 1.5, event)
        # red_0: ticks 0..4 with roots RUNNING, RUNNING, SUCCESS, FAILURE, and one frozen tick (IDLE root).
        roots = [(1, True), (1, True), (2, True), (3, True), (0, False)]
        for k, (root, ticked) in enumerate(roots):
            statuses = np.array([root, 1 if root == 1 else 0, 3], dtype=np.uint8)
            msg = T[status_type](header=header(ts, T0 + k), vehicle="red_0", tick=k, tree_id="MainTree",
                                 ticked=ticked, uids=np.array([1, 2, 3], dtype=np.uint16), statuses=statuses)
            put("/red_0/bt/status", status_type, T0 + k, msg)
        for k, speed in enumerate([2.0, 0.0, 1.0]):
            cmd = T["auv_dynamics_cpp/msg/VehicleCommand"](header=header(ts, T0 + k), speed=speed, heading=0.0,
                                                           depth=0.0)
            put("/red_0/cmd", "auv_dynamics_cpp/msg/VehicleCommand", T0 + k, cmd)
        Odom = T["nav_msgs/msg/Odometry"]
        for k, (x, y) in enumerate([(0.0, 0.0), (3.0, 4.0), (3.0, 10.0)]):
            pose = T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                                 orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0,
                                                                                               w=1.0)),
                covariance=np.zeros(36))
            twist = T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                                                   angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
                covariance=np.zeros(36))
            odom = Odom(header=header(ts, T0 + 0.5 + k), child_frame_id="red_0/base_link", pose=pose, twist=twist)
            put("/red_0/odom", "nav_msgs/msg/Odometry", T0 + 0.5 + k, odom)


def test_summary_counts_every_tick_events_commands_and_distance(store, tmp_path):
    bag = tmp_path / "mission.bag"
    write_bag(store, bag)
    summary = analyse_bag(bag)
    assert summary.duration == pytest.approx(4.0)                 # T0 .. T0 + 4 (the last BTStatus)
    assert summary.teams == ["red", "blue"]
    assert [c for _, c in summary.coverage["red"]] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert summary.coverage["red"][0][0] == pytest.approx(0.0)
    assert dict(summary.events) == {"detection": 1, "classification": 1, "strike": 1, "hit": 1}
    red = summary.vehicles["red_0"]
    assert red.ticks == 5
    assert dict(red.root) == {"RUNNING": 2, "SUCCESS": 1, "FAILURE": 1, "IDLE": 1}
    assert sum(red.root.values()) == red.ticks
    assert red.not_ticked == 1
    assert dict(red.running) == {1: 2, 2: 2}
    assert [s for _, s in red.root_series] == [1, 1, 2, 3, 0]
    assert red.commands == 3 and red.zero_speed_commands == 1
    assert red.speed_sum / red.commands == pytest.approx(1.0)
    assert red.distance == pytest.approx(11.0)                    # 5 m then 6 m
    text = summary.text()
    assert "2/1/1/1" in text
    assert "coverage red: 30.0 %" in text
