#!/usr/bin/env python3
"""Benchmark peer: the simplest rclpy thrust allocator for the ukwial ROV.

Subscribes `wrench` (geometry_msgs/WrenchStamped), allocates with a precomputed
Moore-Penrose pseudo-inverse of the horizontal thrust matrix (surge, sway, yaw
-> hfl, hfr, hrl, hrr) plus the vertical thruster for heave, clips to the
thruster limits and publishes `thrust_command` (rov_thrust_allocator_msgs/
ThrustCommand) with the input stamp copied; where the params file maps a
thruster through a quadratic curve (f = K n|n|) the command is n in its unit,
like the Rust node. One callback, no timers, no sleeps: its cost is rclpy's own
overhead plus a 4x3 matrix-vector product and a few vector ops.

    . tests/ros2/env.sh
    python tests/ros2/peer_node.py [--params params/ukwial.yaml] [--qos reliable|best_effort] \
        [--ros-args -r __node:=peer -r __ns:=/bench]

Limits (min_thrust/max_thrust), curves and body_frame come from the params file
when it has them (thrusters.<name>.min_thrust, ...); otherwise thrust is not
clipped and command = thrust in N.
"""

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rov_thrust_allocator_msgs.msg import ThrustCommand

NAMES = ["hfl", "hfr", "hrl", "hrr", "vert"]
# ukwial horizontal thrust configuration matrix: rows surge (N), sway (N), yaw (N·m per N)
T_H = np.array([
    [0.875, 0.875, -0.875, -0.875],
    [0.485, -0.485, 0.485, -0.485],
    [0.332, -0.332, -0.332, 0.332],
])
P_H = np.linalg.pinv(T_H)  # 4x3, precomputed once


def load_config(path: Path):
    """(min[5], max[5], k_forward[5], k_reverse[5], units[5], body_frame) from a ROS
    params file; unlimited, k = 0 (no curve: command = thrust) and "N" if absent."""
    lo = np.full(len(NAMES), -math.inf)
    hi = np.full(len(NAMES), math.inf)
    kf = np.zeros(len(NAMES))
    kr = np.zeros(len(NAMES))
    units = ["N"] * len(NAMES)
    frame = "base_link"
    if path and path.is_file():
        import yaml

        doc = yaml.safe_load(path.read_text()) or {}
        params = next((v["ros__parameters"] for v in doc.values()
                       if isinstance(v, dict) and "ros__parameters" in v), {}) or {}
        frame = params.get("body_frame", frame)
        thr = params.get("thrusters", {}) or {}
        curves = params.get("curves", {}) or {}
        for i, n in enumerate(NAMES):
            t = thr.get(n, {}) or {}
            lo[i] = float(t.get("min_thrust", lo[i]))
            hi[i] = float(t.get("max_thrust", hi[i]))
            c = curves.get(t.get("curve"), None)
            if c and c.get("type") == "quadratic":
                kf[i], kr[i] = float(c["k_forward"]), float(c["k_reverse"])
                units[i] = c.get("unit", "rev/s")
    return lo, hi, kf, kr, units, frame


class PeerAllocator(Node):
    def __init__(self, lo, hi, kf, kr, units, frame, qos):
        super().__init__("peer_allocator")
        self.lo, self.hi, self.frame, self.units = lo, hi, frame, units
        self.curve = kf > 0
        # n = sign(f) sqrt(|f| / K), K per direction; 1/K precomputed (0 where no curve)
        self.inv_kf = np.divide(1.0, kf, out=np.zeros_like(kf), where=kf > 0)
        self.inv_kr = np.divide(1.0, kr, out=np.zeros_like(kr), where=kr > 0)
        self.pub = self.create_publisher(ThrustCommand, "thrust_command", qos)
        self.create_subscription(WrenchStamped, "wrench", self.on_wrench, qos)

    def on_wrench(self, msg: WrenchStamped):
        w = msg.wrench
        f = np.empty(len(NAMES))
        f[:4] = P_H @ (w.force.x, w.force.y, w.torque.z)
        f[4] = w.force.z
        clipped = np.clip(f, self.lo, self.hi)
        inv_k = np.where(clipped >= 0.0, self.inv_kf, self.inv_kr)
        command = np.where(self.curve, np.copysign(np.sqrt(np.abs(clipped) * inv_k), clipped), clipped)
        out = ThrustCommand()
        out.header.stamp = msg.header.stamp
        out.header.frame_id = self.frame
        out.name = NAMES
        out.thrust = clipped.tolist()
        out.command = command.tolist()
        out.command_unit = self.units
        out.saturated = (clipped != f).tolist()
        self.pub.publish(out)


def main(argv=None):
    argv = sys.argv if argv is None else argv
    args_wo_ros = rclpy.utilities.remove_ros_args(argv)
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--params", type=Path,
                    default=Path(__file__).resolve().parents[2] / "params" / "ukwial.yaml")
    ap.add_argument("--qos", choices=["reliable", "best_effort"], default="reliable")
    ap.add_argument("--depth", type=int, default=10)
    opts = ap.parse_args(args_wo_ros[1:])
    qos = QoSProfile(depth=opts.depth, reliability=(ReliabilityPolicy.RELIABLE if opts.qos == "reliable"
                                                    else ReliabilityPolicy.BEST_EFFORT))
    lo, hi, kf, kr, units, frame = load_config(opts.params)
    rclpy.init(args=argv)
    node = PeerAllocator(lo, hi, kf, kr, units, frame, qos)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
