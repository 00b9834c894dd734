"""Helpers for the rclpy integration tests of the Rust `thrust_allocator` node.

Everything here waits with an explicit, bounded timeout and, on expiry, raises
an AssertionError that says what never happened (plus the node's log tail).
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,
                       ReliabilityPolicy)

REPO = Path(__file__).resolve().parents[2]

# The thrusters of params/ukwial.yaml in params-file order, and the thrust (N)
# the paper example (force.x=300, force.y=-50, torque.z=10) must produce.
UKWIAL_NAMES = ["hfl", "hfr", "hrl", "hrr", "vert"]
PAPER_WRENCH = dict(fx=300.0, fy=-50.0, fz=0.0, tx=0.0, ty=0.0, tz=10.0)
PAPER_THRUST = [67.471, 103.957, -119.018, -52.411, 0.0]
PAPER_TOL = 1e-3

# `ros2 topic pub` default QoS: reliable, keep-last 10, volatile.
ROS2_TOPIC_PUB_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    durability=DurabilityPolicy.VOLATILE,
)
# For listening: best-effort + volatile matches both reliable and best-effort
# publishers, whatever the node uses.
LISTEN_QOS = QoSProfile(
    reliability=ReliabilityPolicy.BEST_EFFORT,
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    durability=DurabilityPolicy.VOLATILE,
)

NODE_START_TIMEOUT = float(os.environ.get("ROV_TEST_NODE_START_TIMEOUT", "20"))


# ----------------------------------------------------------------------- tier
def tier() -> str:
    """'twohost' inside tests/ros2/twohost.sh (the node on the "vehicle" namespace, this
    process on "topside", a 1500-byte-MTU link between), else 'loopback'."""
    return "twohost" if os.environ.get("ROV_TIER") == "twohost" else "loopback"


# The distribution is read from the rclpy wheel actually imported (each distribution's venv
# pins its own: tests/ros2/setup_env.sh), not from a variable that could disagree with it.
RCLPY_MAJOR_TO_DISTRO = {9: "kilted", 7: "jazzy"}


def ros_versions() -> dict:
    """Versions of the ROS 2 wheels in use: rclpy, rmw_fastrtps_cpp and Fast DDS (its wheel is
    ros-fastdds from 3.0 on, ros-fastrtps before)."""
    import importlib.metadata as md

    out = {"rclpy": md.version("ros-rclpy"), "rmw_fastrtps_cpp": md.version("ros-rmw-fastrtps-cpp")}
    for dist in ("ros-fastdds", "ros-fastrtps"):
        try:
            out["fastdds"] = md.version(dist)
            break
        except md.PackageNotFoundError:
            pass
    return out


def ros_distro() -> str:
    """'kilted' or 'jazzy': the distribution of the rclpy in use (rclpy 9.x or 7.x)."""
    v = ros_versions()["rclpy"]
    major = int(v.split(".")[0])
    if major not in RCLPY_MAJOR_TO_DISTRO:
        raise AssertionError(f"rclpy {v} belongs to no distribution these tests know "
                             f"({RCLPY_MAJOR_TO_DISTRO}); add it to ros_harness.RCLPY_MAJOR_TO_DISTRO")
    return RCLPY_MAJOR_TO_DISTRO[major]


def fastdds_major() -> int:
    """Major version of the Fast DDS library under rclpy: 3 on Kilted, 2 on Jazzy."""
    return int(ros_versions()["fastdds"].split(".")[0])


def vehicle_launcher() -> list:
    """Command prefix that runs a program on the vehicle (two-host tier), or []."""
    return os.environ.get("ROV_NODE_LAUNCHER", "").split() if tier() == "twohost" else []


def link_mtu() -> int:
    """MTU of the interface between this process and the node: the two-host link, or
    loopback's 65536."""
    return int(os.environ["ROV_LINK_MTU"]) if tier() == "twohost" else 65536


def largest_unfragmented_reply(mtu: int) -> int:
    """Largest serialized reply (CDR with its 4-byte encapsulation header) that RustDDS
    0.15.1 sends as one DATA submessage from a reliable writer to a reader reached over an
    interface of this MTU: datagram budget mtu - 48 (payload_budget_for_mtu,
    src/rtps/constant.rs), less a HEARTBEAT (32) and the DATA overhead (48)
    (max_unfragmented_serialized_payload, src/rtps/writer.rs). Anything larger is sent as
    DATA_FRAG, which 0.15.1 writes malformed when it carries inline QoS, as every service
    reply does (docs/rustdds-datafrag-inline-qos.md)."""
    return mtu - 48 - 32 - 48


def allocator_bin() -> Path:
    return Path(os.environ.get("THRUST_ALLOCATOR_BIN", REPO / "target/release/thrust_allocator"))


def params_file() -> Path:
    return Path(os.environ.get("THRUST_ALLOCATOR_PARAMS", REPO / "params/ukwial.yaml"))


# --------------------------------------------------------------------- params
def flatten_params(d: dict, prefix: str = "") -> dict:
    """Nested YAML dicts -> ROS dotted parameter names (as rcl does)."""
    out = {}
    for k, v in d.items():
        name = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            out.update(flatten_params(v, name))
        else:
            out[name] = v
    return out


def load_params_yaml(path: Path, node_name: str = "thrust_allocator") -> dict:
    """Flat {param: value} of the node's ros__parameters in a params file
    (section of the node's name, or '/**', or the only section)."""
    import yaml

    doc = yaml.safe_load(path.read_text()) or {}
    sections = {}
    for key, val in doc.items():
        if isinstance(val, dict) and "ros__parameters" in val:
            sections[str(key).lstrip("/")] = val["ros__parameters"] or {}
    for key in (node_name, "**"):
        if key in sections:
            return flatten_params(sections[key])
    if len(sections) == 1:
        return flatten_params(next(iter(sections.values())))
    raise AssertionError(f"{path}: no ros__parameters section for {node_name!r} "
                         f"(sections: {sorted(sections)})")


# ------------------------------------------------------------ node process
class AllocatorProcess:
    """The Rust node as a subprocess: `thrust_allocator --ros-args ...`."""

    def __init__(self, log_dir: Path, domain_id: int, name: Optional[str] = None,
                 namespace: Optional[str] = None, extra_ros_args=(), params: Optional[Path] = None,
                 on_vehicle: bool = True, extra_env: Optional[dict] = None):
        self.binary = allocator_bin()
        self.params = params or params_file()
        self.name = name or "thrust_allocator"
        self.namespace = namespace or "/"
        self.domain_id = domain_id
        tag = (self.namespace.strip("/").replace("/", "_") + "_" if self.namespace != "/" else "") + self.name
        self.log_path = log_dir / f"{tag}-{int(time.time() * 1000)}.log"
        args = [str(self.binary), "--ros-args", "--params-file", str(self.params)]
        if namespace:
            args += ["-r", f"__ns:={namespace}"]
        if name:
            args += ["-r", f"__node:={name}"]
        args += list(extra_ros_args)
        self.args = args
        # In the two-host tier the node runs on the vehicle unless a test wants it beside
        # itself (on_vehicle=False: the single-host setting, on topside).
        self.launcher = vehicle_launcher() if on_vehicle else []
        self.extra_env = dict(extra_env or {})
        self.proc: Optional[subprocess.Popen] = None
        self.exit_code: Optional[int] = None

    @property
    def fqn(self) -> str:
        return ("" if self.namespace == "/" else self.namespace.rstrip("/")) + "/" + self.name

    def topic(self, rel: str) -> str:
        """Absolute name of a topic relative to the node's namespace."""
        return ("" if self.namespace == "/" else self.namespace.rstrip("/")) + "/" + rel

    def start(self) -> "AllocatorProcess":
        if not self.binary.is_file() or not os.access(self.binary, os.X_OK):
            raise AssertionError(
                f"node binary {self.binary} does not exist or is not executable: build it with "
                f"`cargo build --release` or point THRUST_ALLOCATOR_BIN at it")
        if not self.params.is_file():
            raise AssertionError(f"params file {self.params} does not exist (THRUST_ALLOCATOR_PARAMS)")
        env = dict(os.environ)
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        env.setdefault("RUST_LOG", "info")
        env.update(self.extra_env)
        self._log = open(self.log_path, "wb")
        # nsenter (the launcher) execs the node in place: self.proc.pid is the node's.
        self.proc = subprocess.Popen(self.launcher + self.args, cwd=str(REPO), env=env,
                                     stdin=subprocess.DEVNULL, stdout=self._log,
                                     stderr=subprocess.STDOUT)
        return self

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def log_tail(self, n: int = 40) -> str:
        try:
            lines = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return "(no log)"
        return "\n".join(lines[-n:]) if lines else "(log empty)"

    def describe(self) -> str:
        state = "running" if self.alive() else f"exited with code {self.proc.returncode if self.proc else None}"
        where = f"on the vehicle via `{' '.join(self.launcher)}`, " if self.launcher else ""
        return (f"node {self.fqn} (`{' '.join(self.args)}`, {where}ROS_DOMAIN_ID={self.domain_id}) {state}; "
                f"log {self.log_path}:\n{self.log_tail()}")

    def stop(self, timeout: float = 5.0) -> Optional[int]:
        """SIGINT, then SIGKILL after `timeout`. Returns the exit code, or None if it had to be killed."""
        if self.proc is None:
            return None
        code: Optional[int]
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                code = self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
                code = None
        else:
            code = self.proc.returncode
        self.exit_code = code
        self._log.close()
        return code


# ----------------------------------------------------------------- harness
@dataclass
class Recorder:
    """Keeps every message of one subscription with its arrival time."""
    topic: str
    msgs: list = field(default_factory=list)  # (monotonic time, msg)

    def __call__(self, msg):
        self.msgs.append((time.monotonic(), msg))

    def since(self, t: float) -> list:
        return [m for (tm, m) in self.msgs if tm >= t]

    def last(self):
        return self.msgs[-1][1] if self.msgs else None

    def clear(self):
        self.msgs.clear()


class Harness:
    """One rclpy client node, spun from the test's thread."""

    def __init__(self, node: Node):
        self.node = node
        self.executor = SingleThreadedExecutor(context=node.context)
        self.executor.add_node(node)
        self.current_node: Optional[AllocatorProcess] = None
        self._owned: list = []  # (kind, entity) created through this harness, see cleanup()

    def spin_for(self, seconds: float):
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return
            self.executor.spin_once(timeout_sec=min(left, 0.02))

    def spin_until(self, cond: Callable[[], Any], timeout: float, what,
                   proc: Optional[AllocatorProcess] = None) -> Any:
        """Spin until cond() is truthy; return its value. On timeout raise with `what`
        (a str or a callable giving one, phrased as the thing that never happened)
        and the node's state/log."""
        __tracebackhide__ = True
        proc = proc or self.current_node
        end = time.monotonic() + timeout
        while True:
            val = cond()
            if val:
                return val
            if proc is not None and not proc.alive():
                msg = what() if callable(what) else what
                raise AssertionError(f"{msg}: the node process died while waiting.\n{proc.describe()}")
            if time.monotonic() >= end:
                msg = what() if callable(what) else what
                detail = f"\n{proc.describe()}" if proc is not None else ""
                raise AssertionError(f"timed out after {timeout:g} s: {msg}{detail}")
            self.executor.spin_once(timeout_sec=0.02)

    def record(self, msg_type, topic: str, qos: QoSProfile = LISTEN_QOS) -> Recorder:
        rec = Recorder(topic)
        sub = self.node.create_subscription(msg_type, topic, rec, qos)
        self._owned.append(("sub", sub))
        return rec

    def streamer(self, topic: str, **kw) -> "WrenchStreamer":
        ws = WrenchStreamer(self, topic, **kw)
        self._owned.append(("streamer", ws))
        return ws

    def client(self, srv_type, name: str):
        cli = self.node.create_client(srv_type, name)
        self._owned.append(("client", cli))
        return cli

    def cleanup(self):
        """Destroy everything a test created through this harness."""
        for kind, ent in reversed(self._owned):
            try:
                if kind == "sub":
                    self.node.destroy_subscription(ent)
                elif kind == "client":
                    self.node.destroy_client(ent)
                elif kind == "pub":
                    self.node.destroy_publisher(ent)
                elif kind == "streamer":
                    ent.close()
            except Exception:  # noqa: BLE001 - best effort at teardown
                pass
        self._owned.clear()

    def wait_node_in_graph(self, proc: AllocatorProcess, timeout: float = NODE_START_TIMEOUT):
        __tracebackhide__ = True
        want = (proc.name, proc.namespace)

        def present():
            return want in self.node.get_node_names_and_namespaces()

        self.spin_until(present, timeout,
                        lambda: f"node {proc.name!r} in namespace {proc.namespace!r} never appeared in the "
                                f"ROS graph (get_node_names_and_namespaces() = "
                                f"{self.node.get_node_names_and_namespaces()})", proc)

    def wait_matched(self, pub, what: str, timeout: float = 10.0):
        __tracebackhide__ = True
        self.spin_until(lambda: pub.get_subscription_count() > 0, timeout,
                        f"no subscription ever matched our publisher on {pub.topic_name} ({what})")

    def call(self, client, request, timeout: float = 5.0):
        __tracebackhide__ = True
        srv = client.srv_name
        self.spin_until(client.service_is_ready, timeout,
                        f"service {srv} never became available")
        fut = client.call_async(request)
        self.spin_until(fut.done, timeout, f"service {srv} never answered a request")
        exc = fut.exception()
        if exc is not None:
            raise AssertionError(f"service {srv} call raised {exc!r}")
        return fut.result()


# ----------------------------------------------------------- msg helpers
def wrench_msg(stamp_sec: int, stamp_nsec: int = 0, frame_id: str = "", fx=0.0, fy=0.0, fz=0.0,
               tx=0.0, ty=0.0, tz=0.0):
    from geometry_msgs.msg import WrenchStamped

    m = WrenchStamped()
    m.header.stamp.sec = int(stamp_sec)
    m.header.stamp.nanosec = int(stamp_nsec)
    m.header.frame_id = frame_id
    w = m.wrench
    w.force.x, w.force.y, w.force.z = float(fx), float(fy), float(fz)
    w.torque.x, w.torque.y, w.torque.z = float(tx), float(ty), float(tz)
    return m


def stamp_key(header) -> tuple:
    return (header.stamp.sec, header.stamp.nanosec)


def wrench_vec(w) -> list:
    return [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z]


def all_finite(xs) -> bool:
    return all(math.isfinite(x) for x in xs)


class WrenchStreamer:
    """Publishes a wrench at `rate_hz` from a timer on the harness node with a fresh,
    unique stamp each time (like `ros2 topic pub -r RATE`), remembering the stamps.

    Each streamer's stamps start after those of the streamers made before it in this process
    (one autopilot clock that only goes forward): the node does not allocate a wrench
    stamped before the last one it allocated (docs/ros2.md, Policies)."""

    _next_base = 1_000_000  # seconds; 10^5 s of stamps per streamer

    def __init__(self, h: Harness, topic: str, rate_hz: float = 10.0, qos: QoSProfile = ROS2_TOPIC_PUB_QOS,
                 stamp_base: int = None, **wrench):
        from geometry_msgs.msg import WrenchStamped

        self.h = h
        self.pub = h.node.create_publisher(WrenchStamped, topic, qos)
        self.wrench = dict(wrench)
        self.frame_id = self.wrench.pop("frame_id", "")
        if stamp_base is None:
            stamp_base = WrenchStreamer._next_base
            WrenchStreamer._next_base += 100_000
        self.stamp_base = stamp_base
        self.sent: list = []  # stamp keys
        self.last_publish = None  # time.monotonic() of the last publish
        self.period = 1.0 / rate_hz
        self.timer = None

    def publish_once(self, **override):
        w = dict(self.wrench)
        w.update(override)
        frame = w.pop("frame_id", self.frame_id)
        k = len(self.sent)
        msg = wrench_msg(self.stamp_base + k, 123_000 + k, frame, **w)
        self.pub.publish(msg)
        self.last_publish = time.monotonic()
        self.sent.append(stamp_key(msg.header))
        return stamp_key(msg.header)

    def start(self):
        if self.timer is None:
            self.timer = self.h.node.create_timer(self.period, lambda: self.publish_once())
        return self

    def stop(self):
        if self.timer is not None:
            self.h.node.destroy_timer(self.timer)
            self.timer = None

    def close(self):
        self.stop()
        self.h.node.destroy_publisher(self.pub)


# ------------------------------------------------------- common scenarios
def close(a, b, tol) -> bool:
    return len(a) == len(b) and all(abs(x - y) <= tol for x, y in zip(a, b))


def fmt(xs) -> str:
    return "[" + ", ".join(f"{x:.4f}" for x in xs) + "]"


def wait_thrust(h: Harness, tc: Recorder, ws: WrenchStreamer, expected, tol=PAPER_TOL, timeout=10.0,
                what="thrust_command"):
    """Wait for a ThrustCommand that answers one of `ws`'s wrenches (same stamp) with
    thrust == expected (± tol); return it. Rate limits may make the first ones differ."""
    __tracebackhide__ = True

    def answers():
        return [m for _, m in tc.msgs if stamp_key(m.header) in sent]

    sent = set()

    def cond():
        sent.update(ws.sent)
        for m in reversed(answers()):
            if close(list(m.thrust), expected, tol):
                return m
        return None

    def why():
        ans = answers()
        last = ans[-1] if ans else None
        return (f"no {what} carrying the stamp of a published WrenchStamped ever had thrust "
                f"{fmt(expected)} ±{tol:g} N ({len(ws.sent)} wrenches published on {ws.pub.topic_name}, "
                f"{len(tc.msgs)} thrust_command received, {len(ans)} with a matching stamp; last "
                f"matching: {None if last is None else (list(last.name), fmt(last.thrust))}; last any: "
                f"{None if tc.last() is None else (stamp_key(tc.last().header), fmt(tc.last().thrust))})")

    return h.spin_until(cond, timeout, why)


def diag_value_map(status) -> dict:
    return {kv.key: kv.value for kv in status.values}


def diag_level(status) -> int:
    lv = status.level
    return lv[0] if isinstance(lv, (bytes, bytearray)) else int(lv)
