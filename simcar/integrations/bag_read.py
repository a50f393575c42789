"""Read the drive-by-wire topics of one ROS 1 bag, ROS 2 bag or MCAP file into time series.

`rosbags` reads all three without a ROS install. Each role (steering report, wheel
speeds, IMU, twist, ...) maps to a topic; a role's messages become a time array in
seconds (the header stamp, or the recording time where a message has no stamp or a
zero one) and one float64 array per signal, in SI units as the messages give them.
Only the steering report is required; a missing or mistyped optional topic is
skipped with a warning.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from simcar.errors import SimcarError
from simcar.integrations.dbw_msgs import STEERING_REPORT, WHEEL_SPEED_REPORT, typestore


@dataclass(frozen=True)
class Role:
    """One kind of message the importer uses: default topic, accepted types, the signals it yields."""

    topic: str
    types: tuple[str, ...]
    signals: tuple[str, ...]
    extract: Callable[[Any], tuple[float, ...]]


def _vec(v: Any) -> tuple[float, float, float]:
    return v.x, v.y, v.z


def _twist(m: Any) -> Any:
    return m.twist if hasattr(m, "twist") else m


ROLES: dict[str, Role] = {
    "steering": Role("/vehicle/steering_report", (STEERING_REPORT,),
                     ("steering_wheel_angle", "steering_wheel_angle_cmd", "steering_wheel_torque", "speed"),
                     lambda m: (m.steering_wheel_angle, m.steering_wheel_angle_cmd, m.steering_wheel_torque, m.speed)),
    "wheel_speed": Role("/vehicle/wheel_speed_report", (WHEEL_SPEED_REPORT,),
                        ("wheel_speed_fl", "wheel_speed_fr", "wheel_speed_rl", "wheel_speed_rr"),
                        lambda m: (m.front_left, m.front_right, m.rear_left, m.rear_right)),
    "imu": Role("/vehicle/imu/data_raw", ("sensor_msgs/msg/Imu",), ("wx", "wy", "wz", "ax", "ay", "az"),
                lambda m: _vec(m.angular_velocity) + _vec(m.linear_acceleration)),
    "twist": Role("/vehicle/twist", ("geometry_msgs/msg/TwistStamped",),
                  ("vx", "vy", "vz", "twist_wx", "twist_wy", "twist_wz"),
                  lambda m: _vec(m.twist.linear) + _vec(m.twist.angular)),
    "twist_cmd": Role("/vehicle/cmd_vel", ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped"),
                      ("v_des", "yaw_rate_des"), lambda m: (_twist(m).linear.x, _twist(m).angular.z)),
    "pose": Role("/current_pose", ("geometry_msgs/msg/PoseStamped",), ("x", "y", "z", "qx", "qy", "qz", "qw"),
                 lambda m: _vec(m.pose.position) + (m.pose.orientation.x, m.pose.orientation.y,
                                                    m.pose.orientation.z, m.pose.orientation.w)),
    "gps": Role("/vehicle/gps/fix", ("sensor_msgs/msg/NavSatFix",), ("latitude", "longitude", "altitude"),
                lambda m: (m.latitude, m.longitude, m.altitude)),
}
"""Role -> Dataspeed's default topic (dbw_mkz), accepted message types and signals (SI, rad)."""

REQUIRED_ROLE = "steering"


@dataclass
class Series:
    """One role's messages: stamps (s, in recording order) and signal values (float64)."""

    topic: str
    msgtype: str
    t: np.ndarray
    values: dict[str, np.ndarray]


@dataclass
class BagContents:
    """What a bag gave: the series per role found, and warnings about what was skipped."""

    kind: str
    series: dict[str, Series]
    warnings: list[str] = field(default_factory=list)
    other_topics: list[str] = field(default_factory=list)


def bag_kind(path: Path) -> str:
    """rosbag1 (a .bag file), rosbag2 (a folder with metadata.yaml) or mcap (a .mcap file)."""
    if path.is_dir():
        if not (path / "metadata.yaml").exists():
            raise SimcarError(f"{path} is a folder without metadata.yaml; pass a ROS 2 bag folder, a .bag or a .mcap")
        return "rosbag2"
    if not path.exists():
        raise SimcarError(f"{path} does not exist; pass a ROS 1 .bag, a ROS 2 bag folder or a .mcap file")
    if path.suffix == ".bag":
        return "rosbag1"
    if path.suffix == ".mcap":
        return "mcap"
    raise SimcarError(f"{path} is neither a .bag, a .mcap nor a ROS 2 bag folder; pass one of those")


def parse_topic_map(items: list[str] | None) -> dict[str, str]:
    """The topic of each role: Dataspeed's defaults, overridden by `ROLE=TOPIC` items."""
    topics = {role: r.topic for role, r in ROLES.items()}
    for item in items or []:
        role, sep, topic = item.partition("=")
        if not sep or role not in ROLES or not topic.startswith("/"):
            raise SimcarError(f"--topic {item!r} is not ROLE=/topic with ROLE one of {', '.join(ROLES)}")
        topics[role] = topic
    return topics


def _stamp(msg: Any, recorded_ns: int) -> float:
    header = getattr(msg, "header", None)
    if header is not None and (header.stamp.sec or header.stamp.nanosec):
        return header.stamp.sec + 1e-9 * header.stamp.nanosec
    return 1e-9 * recorded_ns


def read_bag(path: str | Path, topics: dict[str, str]) -> BagContents:
    """Read every role's topic from one bag (SimcarError, one line, on anything unreadable)."""
    path = Path(path)
    kind = bag_kind(path)
    try:
        from rosbags.highlevel import AnyReader
    except ImportError:
        raise SimcarError("simcar import needs the 'bags' extra: pip install 'simcar[bags]'") from None
    try:
        with AnyReader([path], default_typestore=typestore()) as reader:
            return _read(reader, path, kind, topics)
    except SimcarError:
        raise
    except Exception as exc:  # rosbags and its storage back ends raise many types on damaged input
        detail = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
        if "hash mismatch" in detail:
            raise SimcarError(f"cannot read {kind} {path}: a message definition in it does not match its hash "
                              f"({detail}); the bag was written with inconsistent definitions") from None
        raise SimcarError(f"cannot read {kind} {path} ({detail}); the file is truncated or damaged, "
                          "re-record or repair it (ROS 1: `rosbag reindex`, ROS 2: `ros2 bag reindex`)") from None


def _read(reader: Any, path: Path, kind: str, topics: dict[str, str]) -> BagContents:
    out = BagContents(kind, {})
    wanted: dict[int, str] = {}
    conns = []
    for role, topic in topics.items():
        matches = [c for c in reader.connections if c.topic == topic]
        spec = ROLES[role]
        if not matches:
            if role == REQUIRED_ROLE:
                have = ", ".join(sorted({c.topic for c in reader.connections})) or "none"
                raise SimcarError(f"{path} has no steering report on {topic} (topics: {have}); map it with "
                                  f"--topic steering=TOPIC")
            continue
        bad = [c for c in matches if c.msgtype not in spec.types]
        if bad:
            what = f"topic {topic} carries {bad[0].msgtype}, expected {' or '.join(spec.types)}"
            if role == REQUIRED_ROLE:
                raise SimcarError(f"{path}: {what}; map the steering report with --topic steering=TOPIC")
            out.warnings.append(f"skipped {role}: {what}")
            continue
        if any(c.msgtype not in reader.typestore.types for c in matches):
            what = f"message type {matches[0].msgtype} of {topic} is unknown (not in the bag, not registered)"
            if role == REQUIRED_ROLE:
                raise SimcarError(f"{path}: {what}; record the bag with message definitions")
            out.warnings.append(f"skipped {role}: {what}")
            continue
        for c in matches:
            wanted[c.id] = role
            conns.append(c)
    used = set(topics[r] for r in wanted.values())
    out.other_topics = sorted({c.topic for c in reader.connections} - used)
    rows: dict[str, list[tuple[float, ...]]] = {role: [] for role in ROLES if role in wanted.values()}
    stamps: dict[str, list[float]] = {role: [] for role in rows}
    undecodable: dict[str, int] = {}
    for conn, recorded_ns, raw in reader.messages(connections=conns):
        role = wanted[conn.id]
        try:
            msg = reader.deserialize(raw, conn.msgtype)
            values = tuple(float(v) for v in ROLES[role].extract(msg))
        except Exception:  # one damaged message: count it, keep the rest
            undecodable[role] = undecodable.get(role, 0) + 1
            continue
        rows[role].append(values)
        stamps[role].append(_stamp(msg, recorded_ns))
    for role, n in undecodable.items():
        out.warnings.append(f"skipped {n} undecodable {role} message(s) on {topics[role]}")
    for role, r in rows.items():
        if len(r) < 2:
            if role == REQUIRED_ROLE:
                raise SimcarError(f"{path} holds {len(r)} readable steering report(s) on {topics[role]}; "
                                  "it needs at least 2")
            out.warnings.append(f"skipped {role}: only {len(r)} message(s) on {topics[role]}")
            continue
        data = np.asarray(r, dtype=np.float64)
        msgtype = next(c.msgtype for c in conns if wanted[c.id] == role)
        out.series[role] = Series(topics[role], msgtype, np.asarray(stamps[role]),
                                  {name: data[:, i] for i, name in enumerate(ROLES[role].signals)})
    return out
