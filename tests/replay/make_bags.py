"""Writes the replay tests' bags with the real `rosbags` package (PyPI), in both storages.

    python tests/replay/make_bags.py OUT_DIR

makes, for STORAGE in mcap and sqlite3:
  OUT_DIR/dive_STORAGE/           a rosbag2 directory: /wrench (geometry_msgs/msg/WrenchStamped,
                                  200 messages at 50 Hz, stamped; some saturate the BlueROV2 Heavy,
                                  one NaN, one in frame "odom", one with an empty frame, one
                                  4-byte message that is not a WrenchStamped, a 1 s gap), /depth
                                  (std_msgs/msg/Float64) and /note (std_msgs/msg/String)
  OUT_DIR/zero_stamps_STORAGE/    /wrench with every header stamp zero (receive times 20 ms apart)
and OUT_DIR/battery_dive/ (mcap): a 60 s dive on a 4S pack, /wrench at 20 Hz (a manoeuvre that
saturates the BlueROV2 Heavy now and then) and /battery_state (sensor_msgs/msg/BatteryState,
2 Hz) falling from 16.8 V to 13.0 V with 0.4 V of sag under full load, one NaN and one 0 V
reading among them;
and OUT_DIR/dive_wrenches.json: each /wrench message of the dive, {index, stamp (s), frame,
wrench [fx, fy, fz, mx, my, mz] or null where undecodable or not finite}.
"""

import json
import math
import sys
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

TS = get_typestore(Stores.ROS2_HUMBLE)
T = TS.types
WS = "geometry_msgs/msg/WrenchStamped"
T0_NS = 1_700_000_000_000_000_000  # receive times start here


def wrench_msg(sec, nanosec, frame, w):
    v3 = T["geometry_msgs/msg/Vector3"]
    return T[WS](
        header=T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=frame
        ),
        wrench=T["geometry_msgs/msg/Wrench"](force=v3(*w[:3]), torque=v3(*w[3:])),
    )


def dive():
    """(receive_ns, sec, nanosec, frame, wrench or None for undecodable bytes)."""
    out = []
    for i in range(200):
        t = i * 0.02 + (1.0 if i >= 150 else 0.0)  # a 1 s gap (watchdog) before message 150
        # A slow manoeuvre that reaches past the thrust limits in surge and yaw.
        w = [
            150.0 * math.sin(0.5 * t),
            25.0 * math.cos(0.3 * t),
            -30.0 + 10.0 * math.sin(t),
            2.0 * math.sin(0.7 * t),
            -1.5 * math.cos(0.9 * t),
            12.0 * math.sin(0.4 * t + 1.0),
        ]
        frame = "base_link"
        if i == 40:
            w[2] = float("nan")
        if i == 41:
            frame = "odom"
        if i == 42:
            frame = ""
        sec, ns = 100 + int(t), round((t % 1.0) * 1e9) % 1_000_000_000
        recv = T0_NS + round(t * 1e9) + 3_000_000  # 3 ms transport delay
        out.append((recv, sec, ns, frame, None if i == 77 else w))
    return out


def write_bag(path, storage, messages, extra_topics=True):
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=8, storage_plugin=plugin) as bag:
        conn = bag.add_connection("/wrench", WS, typestore=TS)
        if extra_topics:
            depth = bag.add_connection("/depth", "std_msgs/msg/Float64", typestore=TS)
            note = bag.add_connection("/note", "std_msgs/msg/String", typestore=TS)
            bag.write(note, T0_NS, TS.serialize_cdr(T["std_msgs/msg/String"](data="start"), "std_msgs/msg/String"))
        for k, (recv, sec, ns, frame, w) in enumerate(messages):
            if w is None:
                data = bytes([0, 1, 0, 0])  # an encapsulation header and nothing else
            else:
                data = TS.serialize_cdr(wrench_msg(sec, ns, frame, w), WS)
            bag.write(conn, recv, bytes(data))
            if extra_topics and k % 10 == 0:
                d = T["std_msgs/msg/Float64"](data=12.5 + k * 0.01)
                bag.write(depth, recv + 1, TS.serialize_cdr(d, "std_msgs/msg/Float64"))


BS = "sensor_msgs/msg/BatteryState"


def battery_msg(sec, nanosec, volts):
    return T[BS](
        header=T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id="battery"
        ),
        voltage=volts, temperature=float("nan"), current=float("nan"), charge=float("nan"),
        capacity=float("nan"), design_capacity=float("nan"), percentage=float("nan"),
        power_supply_status=2, power_supply_health=1, power_supply_technology=3, present=True,
        cell_voltage=__import__("numpy").array([volts / 4] * 4, dtype="float32"),
        cell_temperature=__import__("numpy").array([], dtype="float32"),
        location="main", serial_number="",
    )


def battery_dive(path):
    """The 60 s dive of the module doc, a rosbag2 directory (mcap)."""
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as bag:
        wrench = bag.add_connection("/wrench", WS, typestore=TS)
        battery = bag.add_connection("/battery_state", BS, typestore=TS)
        for i in range(1200):
            t = i * 0.05
            load = max(0.0, math.sin(0.35 * t))
            w = [160.0 * math.sin(0.35 * t), 0.0, -20.0, 0.0, 0.0, 8.0 * math.cos(0.5 * t)]
            sec, ns = 200 + int(t), round((t % 1.0) * 1e9) % 1_000_000_000
            recv = T0_NS + round(t * 1e9)
            bag.write(wrench, recv, bytes(TS.serialize_cdr(wrench_msg(sec, ns, "base_link", w), WS)))
            if i % 10 == 0:
                volts = 16.8 - 3.8 * t / 60.0 - 0.4 * load
                if i == 300:
                    volts = float("nan")
                if i == 600:
                    volts = 0.0
                data = TS.serialize_cdr(battery_msg(sec, ns, volts), BS)
                bag.write(battery, recv + 1, bytes(data))


def main():
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    d = dive()
    zero = [(T0_NS + i * 20_000_000, 0, 0, "base_link", [30.0 * i, 0, 0, 0, 0, 0]) for i in range(20)]
    for storage in ("mcap", "sqlite3"):
        write_bag(out / f"dive_{storage}", storage, d)
        write_bag(out / f"zero_stamps_{storage}", storage, zero, extra_topics=False)
    listed = [
        {
            "index": i,
            "stamp": sec + ns * 1e-9,
            "frame": frame,
            # null where the node rejects it: undecodable, or not finite
            "wrench": w if w is not None and all(math.isfinite(x) for x in w) else None,
        }
        for i, (_, sec, ns, frame, w) in enumerate(d)
    ]
    (out / "dive_wrenches.json").write_text(json.dumps(listed))
    battery_dive(out / "battery_dive")


if __name__ == "__main__":
    main()
