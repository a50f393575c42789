"""Dataspeed `dbw_mkz_msgs` message definitions as .msg text, for reading bags without ROS.

A bag that embeds its message definitions (ROS 1 bags, MCAP files, rosbag2 version 9)
is read with its own; these texts are the fallback for bags that carry none (older
rosbag2 SQLite bags). They follow dbw_mkz_msgs 1.x: angles in rad at the steering
wheel, torque in N m, speeds in m/s, wheel speeds in rad/s.
"""
from __future__ import annotations

STEERING_REPORT = "dbw_mkz_msgs/msg/SteeringReport"
WHEEL_SPEED_REPORT = "dbw_mkz_msgs/msg/WheelSpeedReport"

MSG_TEXTS: dict[str, str] = {
    STEERING_REPORT: """\
std_msgs/Header header

# Steering Wheel
float32 steering_wheel_angle      # rad
float32 steering_wheel_angle_cmd  # rad
float32 steering_wheel_torque     # Nm

# Vehicle Speed
float32 speed                     # m/s

# Status
bool enabled  # Enabled
bool override # Driver override
bool driver   # Driver activity

# Watchdog Counter
bool fault_wdc

# Faults
bool fault_bus1
bool fault_bus2
bool fault_calibration
bool fault_connector # This fault can be ignored
""",
    WHEEL_SPEED_REPORT: """\
std_msgs/Header header

# Wheel speeds (rad/s)
float32 front_left
float32 front_right
float32 rear_left
float32 rear_right
""",
}
"""Message type -> .msg text (dependencies are std_msgs, present in every rosbags typestore)."""


def typestore(ros1: bool = False):
    """A rosbags typestore (ROS 2 Humble, or ROS 1 Noetic) with the dbw_mkz_msgs types registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    types: dict = {}
    for name, text in MSG_TEXTS.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store
