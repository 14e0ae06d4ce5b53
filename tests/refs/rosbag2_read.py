"""Reads a rosbag2 bag with the independent `rosbags` library (PyPI) and prints, as JSON, what
the export test compares: every message deserialised with the ROS 2 Humble type store, per
topic its type, count and whether its log times and header stamps are monotone, the joint
states, the transforms of the first /tf message and the sub-task markers.

usage: rosbag2_read.py BAG_DIR
"""
import json
import sys
from pathlib import Path

from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

store = get_typestore(Stores.ROS2_HUMBLE)
out = {"topics": {}, "joint_states": [], "first_tf": None, "subtask": [], "image_magic": None}
last = {}
with Reader(Path(sys.argv[1])) as reader:
    out["message_count"] = reader.message_count
    for conn, t, raw in reader.messages():
        msg = store.deserialize_cdr(raw, conn.msgtype)
        topic = out["topics"].setdefault(
            conn.topic, {"type": conn.msgtype, "count": 0, "monotone": True}
        )
        topic["count"] += 1
        header = getattr(msg, "header", None)
        if header is None and conn.msgtype == "tf2_msgs/msg/TFMessage" and msg.transforms:
            header = msg.transforms[0].header
        stamp = header.stamp.sec * 10**9 + header.stamp.nanosec if header else t
        if conn.topic in last and (t < last[conn.topic][0] or stamp < last[conn.topic][1]):
            topic["monotone"] = False
        last[conn.topic] = (t, stamp)
        if conn.msgtype == "sensor_msgs/msg/JointState":
            out["joint_states"].append(
                {"t": stamp, "name": list(msg.name), "position": [float(x) for x in msg.position]}
            )
        elif conn.msgtype == "tf2_msgs/msg/TFMessage" and out["first_tf"] is None:
            out["first_tf"] = [
                {
                    "parent": x.header.frame_id,
                    "child": x.child_frame_id,
                    "translation": [x.transform.translation.x, x.transform.translation.y, x.transform.translation.z],
                    "rotation": [x.transform.rotation.x, x.transform.rotation.y, x.transform.rotation.z, x.transform.rotation.w],
                }
                for x in msg.transforms
            ]
        elif conn.msgtype == "std_msgs/msg/String":
            out["subtask"].append(msg.data)
        elif conn.msgtype == "sensor_msgs/msg/CompressedImage":
            out["image_magic"] = bytes(msg.data[:4]).hex()
print(json.dumps(out))
