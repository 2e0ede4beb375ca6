"""bag_analysis: the summary of a mission bag, from a small bag written with the real message definitions.

The bag is written with `rosbags` from the project's .msg files (no ROS
needed), with hand-picked messages whose summary figures are known.
"""
import struct
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from auv_bt_exec.bag_analysis import analyse_bag

TOP = Path(__file__).resolve().parents[2]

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


# -- the mission map (Fig. 7 style) ---------------------------------------------------------

def write_map_bag(ts, path, *, red_tracks, counts, blue_alive=True):
    """A bag with /fleet/state tracks, /fleet/markers (area, two obstacles) and red's coverage grid."""
    T = ts.types
    names = sorted(red_tracks) + ["blue_0"]
    with Writer(path) as bag:
        conns = {}

        def put(topic, msgtype, t, msg):
            if topic not in conns:
                conns[topic] = bag.add_connection(topic, msgtype, typestore=ts)
            bag.write(conns[topic], int(t * 1e9), ts.serialize_ros1(msg, msgtype))

        n = len(next(iter(red_tracks.values())))
        for k in range(n):
            t = T0 + k
            poses = [T["geometry_msgs/msg/Pose2D"](x=float(red_tracks[v][k][0]), y=float(red_tracks[v][k][1]),
                                                   theta=0.0) for v in names[:-1]]
            poses.append(T["geometry_msgs/msg/Pose2D"](x=80.0, y=30.0, theta=0.0))
            statuses = [T["auv_dynamics_cpp/msg/VehicleStatus"](
                header=header(ts, t), name=v, team=v.split("_")[0], alive=v != "blue_0" or blue_alive or k < n - 1,
                survival_probability=1.0, capacity=2, energy=1.0) for v in names]
            state = T["auv_dynamics_cpp/msg/FleetState"](
                header=header(ts, t), names=names, poses=poses, speeds=np.zeros(len(names)), statuses=statuses,
                teams=["red", "blue"], coverage=np.array([0.0, 0.0]))
            put("/fleet/state", "auv_dynamics_cpp/msg/FleetState", t, state)
        Marker, Point = T["visualization_msgs/msg/Marker"], T["geometry_msgs/msg/Point"]
        Pose, Quat = T["geometry_msgs/msg/Pose"], T["geometry_msgs/msg/Quaternion"]
        Vec, Color = T["geometry_msgs/msg/Vector3"], T["std_msgs/msg/ColorRGBA"]
        Duration = T["builtin_interfaces/msg/Duration"]

        def marker(ns, mid, mtype, x=0.0, y=0.0, diameter=1.0, points=()):
            return Marker(header=header(ts, T0), ns=ns, id=mid, type=mtype, action=0,
                          pose=Pose(position=Point(x=x, y=y, z=0.0), orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0)),
                          scale=Vec(x=diameter, y=diameter, z=5.0), color=Color(r=1.0, g=1.0, b=1.0, a=1.0),
                          lifetime=Duration(sec=0, nanosec=0), frame_locked=False,
                          points=[Point(x=px, y=py, z=0.0) for px, py in points], colors=[], text="",
                          mesh_resource="", mesh_use_embedded_materials=False)

        markers = T["visualization_msgs/msg/MarkerArray"](markers=[
            marker("obstacles", 0, 3, x=30.0, y=40.0, diameter=16.0),
            marker("obstacles", 1, 3, x=70.0, y=20.0, diameter=10.0),
            marker("area", 0, 4, points=[(0, 0), (100, 0), (100, 50), (0, 50), (0, 0)])])
        put("/fleet/markers", "visualization_msgs/msg/MarkerArray", T0, markers)
        ny, nx = counts.shape
        info = T["nav_msgs/msg/MapMetaData"](
            map_load_time=header(ts, T0).stamp, resolution=10.0, width=nx, height=ny,
            origin=Pose(position=Point(x=0.0, y=0.0, z=0.0), orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0)))
        for k, grid in enumerate((np.zeros_like(counts), counts)):   # the last grid counts
            msg = T["nav_msgs/msg/OccupancyGrid"](header=header(ts, T0 + k), info=info,
                                                 data=np.minimum(grid, 100).astype(np.int8).ravel())
            put("/fleet/coverage/red", "nav_msgs/msg/OccupancyGrid", T0 + k, msg)


def test_map_reads_area_obstacles_tracks_threats_and_coverage_counts(store, tmp_path):
    from auv_bt_exec.mission_map import read_map
    counts = np.zeros((5, 10), dtype=np.int64)
    counts[0, :] = 1          # 10 cells once
    counts[1, :4] = 3         # 4 cells three times
    counts[1, 4:6] = 2        # 2 cells twice
    tracks = {"red_0": [(5, 5), (50, 5), (95, 5)], "red_1": [(5, 15), (25, 15), (45, 15)]}
    bag = tmp_path / "coop.bag"
    write_map_bag(store, bag, red_tracks=tracks, counts=counts, blue_alive=False)
    mission = read_map(bag)
    assert mission.area == (0.0, 100.0, 0.0, 50.0)
    assert mission.obstacles == [(30.0, 40.0, 8.0), (70.0, 20.0, 5.0)]
    assert mission.tracks["red_0"].tolist() == [[5, 5], [50, 5], [95, 5]]
    assert mission.teams == {"red_0": "red", "red_1": "red", "blue_0": "blue"}
    assert mission.alive["blue_0"] is False and mission.alive["red_0"] is True
    assert mission.search_team() == "red"
    grid = mission.coverage["red"]
    assert grid.counts.shape == (5, 10)
    assert grid.covered_fraction == pytest.approx(16 / 50)
    assert grid.overlap_fraction == pytest.approx(6 / 16)
    with pytest.raises(ValueError, match="no coverage grid of team 'blue'"):
        mission.search_team("blue")


def test_map_of_two_bags_side_by_side_states_each_ones_coverage_and_overlap(store, tmp_path):
    from auv_bt_exec.mission_map import main as map_main
    coop_counts = np.zeros((5, 10), dtype=np.int64)
    coop_counts[:4, :] = 1
    z_counts = np.zeros((5, 10), dtype=np.int64)
    z_counts[:2, :] = 2
    z_counts[2, :5] = 1
    coop, z = tmp_path / "coop.bag", tmp_path / "z.bag"
    write_map_bag(store, coop, counts=coop_counts,
                  red_tracks={"red_0": [(5, 5), (95, 5), (95, 15)], "red_1": [(5, 25), (95, 25), (95, 35)]})
    write_map_bag(store, z, counts=z_counts,
                  red_tracks={"red_0": [(5, 5), (95, 5), (5, 15)], "red_1": [(5, 5), (95, 15), (5, 25)]})
    png = tmp_path / "maps" / "coop_vs_z.png"
    assert map_main([str(coop), str(z), "-o", str(png), "--title", "cooperative", "--title", "Z search"]) == 0
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])
    assert width > 1.5 * height                                  # two panels side by side
    assert list(png.parent.iterdir()) == [png]                   # written atomically: no temp file left
    assert map_main([str(tmp_path / "missing.bag"), "-o", str(png)]) == 2
    assert map_main([str(coop), "-o", str(png), "--team", "green"]) == 2


def test_map_command_prints_the_worlds_figures(store, tmp_path, capsys):
    from auv_bt_exec.mission_map import main as map_main
    counts = np.zeros((5, 10), dtype=np.int64)
    counts[0, :] = 1
    counts[1, :5] = 2
    bag = tmp_path / "one.bag"
    write_map_bag(store, bag, counts=counts, red_tracks={"red_0": [(5, 5), (95, 5)]})
    assert map_main([str(bag), "-o", str(tmp_path / "one.png")]) == 0
    out = capsys.readouterr().out
    assert "red covered 30.0 %, overlap 33.3 % of covered" in out
