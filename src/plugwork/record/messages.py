"""The ROS 2 interfaces a recording uses, as `ros2msg` schemas (each followed by the
definitions it depends on, as rosbag2 writes them), and the QoS each topic is offered with."""

from __future__ import annotations

_SEP = "=" * 80 + "\n"


def _schema(main: str, *deps: tuple[str, str]) -> str:
    return main + "".join(f"{_SEP}MSG: {name}\n{text}" for name, text in deps)


_TIME = ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n")
_HEADER = ("std_msgs/Header", "builtin_interfaces/Time stamp\nstring frame_id\n")
_VECTOR3 = ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n")
_POINT = ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n")
_QUATERNION = ("geometry_msgs/Quaternion", "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n")
_TRANSFORM = ("geometry_msgs/Transform", "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n")
_TRANSFORM_STAMPED = ("geometry_msgs/TransformStamped",
                      "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n")

JOINT_STATE = "sensor_msgs/msg/JointState"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
STRING = "std_msgs/msg/String"
POINT_STAMPED = "geometry_msgs/msg/PointStamped"

SCHEMAS = {
    JOINT_STATE: _schema("std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
                         "float64[] effort\n", _HEADER, _TIME),
    TF_MESSAGE: _schema("geometry_msgs/TransformStamped[] transforms\n", _TRANSFORM_STAMPED, _HEADER, _TIME,
                        _TRANSFORM, _VECTOR3, _QUATERNION),
    STRING: "string data\n",
    POINT_STAMPED: _schema("std_msgs/Header header\ngeometry_msgs/Point point\n", _HEADER, _TIME, _POINT),
}


def qos(latched: bool) -> str:
    """`offered_qos_profiles`, which the ros2 MCAP profile requires of every channel, in
    rosbag2's YAML: reliable, keep-last; latched topics (the robot description, static
    transforms) transient-local, so that a late subscriber gets them on playback."""
    never = "    sec: 2147483647\n    nsec: 4294967295\n"
    return (f"- history: 1\n  depth: {1 if latched else 1000}\n  reliability: 1\n  durability: {1 if latched else 2}\n"
            f"  deadline:\n{never}  lifespan:\n{never}  liveliness: 1\n  liveliness_lease_duration:\n{never}"
            "  avoid_ros_namespace_conventions: false\n")


#: topic -> (type, latched)
TOPICS = {
    "/joint_states": (JOINT_STATE, False),  # measured: q, v and the drives' torque, every cycle
    "/plugwork/joint_commands": (JOINT_STATE, False),  # the torques the loop commanded (effort), every cycle
    "/tf": (TF_MESSAGE, False),  # the moving joints' transforms, parent link to child link
    "/tf_static": (TF_MESSAGE, True),  # the fixed ones (mounts, tool frames), once per model
    "/robot_description": (STRING, True),  # the URDF, again after every reconfiguration
    "/plugwork/events": (STRING, False),  # what the runtime did: reconfigurations, holds, faults
    "/plugwork/service/events": (STRING, False),  # what the service did: modes, moves, drawings
    "/plugwork/drawing/reference": (POINT_STAMPED, False),  # the pen's reference while it draws (base frame)
    "/plugwork/drawing/tip": (POINT_STAMPED, False),  # where that reference took the pen, measured a cycle later
}
