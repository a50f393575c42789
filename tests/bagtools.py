"""Write small Dataspeed-style bags (ROS 1, ROS 2 SQLite, MCAP) from a simcar log, with rosbags' writers."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from simcar.integrations.dbw_msgs import STEERING_REPORT, WHEEL_SPEED_REPORT, typestore

CLOCK0_S = 1_700_000_000.25
"""Clock time of the log's t = 0 in the bags (a real bag's stamps are Unix times)."""


def _header(store, t_s: float, ros1: bool):
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    sec = int(np.floor(t_s))
    stamp = Time(sec=sec, nanosec=int(round((t_s - sec) * 1e9)) % 1_000_000_000)
    return Header(seq=0, stamp=stamp, frame_id="base_footprint") if ros1 else Header(stamp=stamp, frame_id="base_footprint")


def _vec(store, x, y, z):
    return store.types["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z))


def messages(store, cols: dict[str, np.ndarray], k: int, stamps: dict[str, float], ros1: bool) -> dict[str, object]:
    """Row k of the log as one message per topic, each stamped at stamps[topic] (s)."""
    T = store.types

    def h_of(topic: str):
        return _header(store, stamps.get(topic, 0.0), ros1)
    h = h_of("/vehicle/steering_report")
    steer = T[STEERING_REPORT](
        header=h, steering_wheel_angle=float(cols["steering_wheel_angle"][k]),
        steering_wheel_angle_cmd=float(cols["steering_wheel_angle_cmd"][k]),
        steering_wheel_torque=float(cols["steering_wheel_torque"][k]), speed=float(cols["speed"][k]),
        enabled=True, override=False, driver=False, fault_wdc=False, fault_bus1=False, fault_bus2=False,
        fault_calibration=False, fault_connector=False)
    wheels = T[WHEEL_SPEED_REPORT](header=h_of("/vehicle/wheel_speed_report"), **{n: float(cols[f"wheel_speed_{s}"][k]) for n, s in
                                              (("front_left", "fl"), ("front_right", "fr"),
                                               ("rear_left", "rl"), ("rear_right", "rr"))})
    quat = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    cov = np.zeros(9)
    imu = T["sensor_msgs/msg/Imu"](header=h_of("/vehicle/imu/data_raw"), orientation=quat, orientation_covariance=cov - 1,
                                   angular_velocity=_vec(store, cols["wx"][k], cols["wy"][k], cols["wz"][k]),
                                   angular_velocity_covariance=cov,
                                   linear_acceleration=_vec(store, cols["ax"][k], cols["ay"][k], cols["az"][k]),
                                   linear_acceleration_covariance=cov)
    Twist = T["geometry_msgs/msg/Twist"]
    twist = T["geometry_msgs/msg/TwistStamped"](header=h_of("/vehicle/twist"), twist=Twist(
        linear=_vec(store, cols["vx"][k], cols["vy"][k], cols["vz"][k]),
        angular=_vec(store, cols["wx"][k], cols["wy"][k], cols["wz"][k])))
    cmd = Twist(linear=_vec(store, cols["v_des"][k], 0, 0), angular=_vec(store, 0, 0, cols["yaw_rate_des"][k]))
    pose = T["geometry_msgs/msg/PoseStamped"](header=h_of("/current_pose"), pose=T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=float(cols["x"][k]), y=float(cols["y"][k]), z=float(cols["z"][k])),
        orientation=T["geometry_msgs/msg/Quaternion"](x=float(cols["qx"][k]), y=float(cols["qy"][k]),
                                                      z=float(cols["qz"][k]), w=float(cols["qw"][k]))))
    return {"/vehicle/steering_report": steer, "/vehicle/wheel_speed_report": wheels, "/vehicle/imu/data_raw": imu,
            "/vehicle/twist": twist, "/vehicle/cmd_vel": cmd, "/current_pose": pose}


TYPES = {"/vehicle/steering_report": STEERING_REPORT, "/vehicle/wheel_speed_report": WHEEL_SPEED_REPORT,
         "/vehicle/imu/data_raw": "sensor_msgs/msg/Imu", "/vehicle/twist": "geometry_msgs/msg/TwistStamped",
         "/vehicle/cmd_vel": "geometry_msgs/msg/Twist", "/current_pose": "geometry_msgs/msg/PoseStamped"}


def write_bag(cols: dict[str, np.ndarray], path: Path, kind: str, *, jitter_s: float = 0.002, seed: int = 0,
              skip: tuple[str, ...] = (), retype: dict[str, str] | None = None,
              stamp_shift: dict[int, float] | None = None) -> Path:
    """One bag of `kind` (rosbag1 / rosbag2 / mcap) with the log's rows as messages at clock CLOCK0_S + t.

    `jitter_s`: each topic's stamps move by up to this (uniform, seeded), so import must resample.
    `skip`: topics left out. `retype`: topic -> another message type's data written there (the IMU's).
    `stamp_shift`: row -> seconds added to every header stamp from that row on (a clock jump of the
    car's clock; the recorder's clock, which orders the messages, runs on).
    Returns the path to pass to `simcar import` (the .mcap file itself for kind mcap).
    """
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin, Writer as Writer2

    ros1 = kind == "rosbag1"
    store = typestore(ros1=ros1)
    rng = np.random.default_rng(seed)
    topics = [t for t in TYPES if t not in skip]
    n = len(cols["t"])
    jitter = {t: rng.uniform(-jitter_s, jitter_s, n) for t in topics}
    shift = np.zeros(n)
    for row, s in (stamp_shift or {}).items():
        shift[row:] += s
    retype = retype or {}
    if ros1:
        writer = Writer1(path)
    else:
        plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
        writer = Writer2(path, version=9, storage_plugin=plugin)
    with writer:
        conns = {}
        for topic in topics:
            msgtype = TYPES["/vehicle/imu/data_raw"] if topic in retype else TYPES[topic]
            conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
        for k in range(n):
            stamps = {t: CLOCK0_S + cols["t"][k] + jitter[t][k] + shift[k] for t in topics}
            for t in retype:
                stamps["/vehicle/imu/data_raw"] = stamps[t]
            msgs = messages(store, cols, k, stamps, ros1)
            ns = int(round((CLOCK0_S + cols["t"][k] + 0.003) * 1e9))   # recording time: the recorder's clock
            for topic in topics:
                msg = msgs["/vehicle/imu/data_raw" if topic in retype else topic]
                msgtype = conns[topic].msgtype
                data = store.serialize_ros1(msg, msgtype) if ros1 else store.serialize_cdr(msg, msgtype)
                writer.write(conns[topic], ns, data)
    if kind == "mcap":
        return next(Path(path).glob("*.mcap"))
    return Path(path)
