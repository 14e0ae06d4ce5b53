"""Writes, with the independent `rosbags` library (PyPI), the rosbag2 bag a real arm's
`ros2 bag record /joint_states` would give: only sensor_msgs/msg/JointState, no sub-task
markers, the arm and the fingers published by separate nodes (the arm at the source's rate, the
fingers at half of it), the arm's joints under the robot's own names (`PREFIX` + URDF name),
stamps on the wall clock with the log time 2 ms after each stamp, two messages delivered out of
order and one twice. The joint states come from SOURCE, a bag (read with the same library).
With MARKER_TOPIC, the source's sub-task markers are written there too as an operator's
button would give them: std_msgs/msg/String naming the sub-task that starts, `end` at the end.

usage: rosbag2_write.py SOURCE_BAG OUT_BAG PREFIX STORAGE(mcap|sqlite3) [MARKER_TOPIC]
prints, as JSON, the messages written and the joint names used
"""
import json
import sys
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

source, out, prefix, storage = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3], sys.argv[4]
store = get_typestore(Stores.ROS2_HUMBLE)
JointState = store.types["sensor_msgs/msg/JointState"]
Header = store.types["std_msgs/msg/Header"]
Time = store.types["builtin_interfaces/msg/Time"]
EPOCH_NS = 1_766_200_000_123_456_789  # 2025-12-20, an arbitrary wall-clock start

samples, markers = [], []
with Reader(source) as reader:
    for conn, t, raw in reader.messages():
        if conn.topic == "/subtask":
            event, name = store.deserialize_cdr(raw, conn.msgtype).data.split(" ", 1)
            markers.append((t, event, name))
        if conn.topic == "/joint_states":
            m = store.deserialize_cdr(raw, conn.msgtype)
            stamp = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
            samples.append((stamp, list(m.name), [float(x) for x in m.position]))


def joint_state(stamp, names, positions):
    header = Header(stamp=Time(sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id="")
    empty = np.array([], dtype=np.float64)
    return JointState(
        header=header, name=names, position=np.array(positions, dtype=np.float64),
        velocity=empty, effort=empty,
    )


messages = []  # (stamp, message), in delivery order
for k, (stamp, names, q) in enumerate(samples):
    wall = EPOCH_NS + stamp
    arm = [(n, x) for n, x in zip(names, q) if not n.startswith("finger")]
    fingers = [(n, x) for n, x in zip(names, q) if n.startswith("finger")]
    messages.append((wall, joint_state(wall, [prefix + n for n, _ in arm], [x for _, x in arm])))
    if k % 2 == 0 and fingers:
        messages.append((wall, joint_state(wall, [n for n, _ in fingers], [x for _, x in fingers])))
# Two arm messages swapped in delivery, one delivered twice.
messages[201], messages[203] = messages[203], messages[201]
messages.insert(400, messages[400])

plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
with Writer(out, version=9, storage_plugin=plugin) as writer:
    conn = writer.add_connection("/joint_states", JointState.__msgtype__, typestore=store)
    log = 0
    for stamp, msg in messages:
        log = max(log + 1, stamp + 2_000_000)
        writer.write(conn, log, store.serialize_cdr(msg, JointState.__msgtype__))
    if len(sys.argv) > 5:
        String = store.types["std_msgs/msg/String"]
        button = writer.add_connection(sys.argv[5], String.__msgtype__, typestore=store)
        for k, (t, event, name) in enumerate(markers):
            last = k + 1 == len(markers)
            if event == "begin" or last:
                data = name if event == "begin" else "end"
                msg = store.serialize_cdr(String(data=data), String.__msgtype__)
                writer.write(button, EPOCH_NS + t + 2_000_000, msg)
names = sorted({n for _, m in messages for n in m.name})
print(json.dumps({"messages": len(messages), "names": names}))
