#!/usr/bin/env python3
"""The latency bench's node-versus-rclcpp comparison, driven by an rclpy probe instead of the
Rust one: what a ROS 2 user's own Python tool sees.

    tests/benches/rclcpp_peer/build.sh        # once: the rclcpp peer (/tmp/rclcpp-venv)
    tests/ros2/setup_env.sh                   # once: the rclpy venv (target/ros2-venv)
    cargo build --release
    tests/ros2/netns.sh bash -c '. tests/ros2/env.sh && exec python tests/benches/rclpy_probe.py'

Rounds (3; --rounds) alternate the subjects, each started fresh on a domain of this run: the
node (target/release/thrust_allocator, params/ukwial.yaml, extra --node-arg's) and the rclcpp
peer (tests/benches/rclcpp_peer/peer_alloc.cpp, namespace /cpp). Each is driven at 400 Hz
and 1 kHz for --seconds (5) after a 1 s warm-up, by one rclpy node: a reliable keep-last-10
`wrench` publisher per subject, fed on a fixed schedule from the main thread (never two
wrenches closer than half a period), and reliable keep-last-1000 readers whose callbacks
stamp each reply's arrival (one SingleThreadedExecutor in a second thread), one output at a
time (a second reader would double the probe's own per-wrench work for the node only). The
node is timed at `thrust_command` and, in a second pass, at `achieved_wrench`, the peer at
`achieved_wrench` (its only output).
Printed: p50 / p99 / max per round, the replies lost (none within 100 ms), and the ratios
node / rclcpp peer per round and their median.
"""

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DROP_AFTER_NS = 100_000_000


def parse():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--node", default=str(REPO / "target/release/thrust_allocator"))
    ap.add_argument("--params", default=str(REPO / "params/ukwial.yaml"))
    ap.add_argument("--node-arg", action="append", default=[],
                    help="an extra argument after the node's --ros-args, repeated, with '=' "
                         "for one that starts with '-': --node-arg=-p --node-arg=realtime_priority:=40")
    ap.add_argument("--cpp-venv", default=os.environ.get("LATENCY_CPP_VENV", "/tmp/rclcpp-venv"))
    ap.add_argument("--domain", type=int, default=20 + os.getpid() % 80)
    return ap.parse_args()


def spawn(what, argv_or_script, log_path, env=None):
    shell = isinstance(argv_or_script, str)
    with open(log_path, "w") as log:
        p = subprocess.Popen(["bash", "-c", argv_or_script] if shell else argv_or_script,
                             stdout=log, stderr=subprocess.STDOUT, env=env,
                             start_new_session=True)
    p.what = what
    p.log_path = log_path
    return p


def stop(p):
    """SIGINT to the subject's process group, SIGKILL after 10 s; gone already is fine."""
    try:
        os.killpg(p.pid, signal.SIGINT)
        p.wait(10)
    except ProcessLookupError:
        pass
    except subprocess.TimeoutExpired:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    p.wait()


def pct(sorted_ns, q):
    return sorted_ns[round((len(sorted_ns) - 1) * q)] if sorted_ns else None


def main():
    args = parse()
    os.environ["ROS_DOMAIN_ID"] = str(args.domain)
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rov_thrust_allocator_msgs.msg import ThrustCommand

    cpp_bin = Path(args.cpp_venv) / "bin/peer_alloc"
    if not cpp_bin.is_file():
        sys.exit(f"no rclcpp peer at {cpp_bin}: build it with tests/benches/rclcpp_peer/build.sh")
    if not Path(args.node).is_file():
        sys.exit(f"no node binary at {args.node}: cargo build --release")
    logs = REPO / "target/tmp"
    logs.mkdir(parents=True, exist_ok=True)

    rclpy.init()
    probe = rclpy.create_node(f"latency_rclpy_probe_{os.getpid()}")
    pub_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST)
    sub_qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST)
    # Arrival (monotonic ns) of the first reply per (output, stamp).
    arrivals = {"node cmd": {}, "node ach": {}, "cpp ach": {}}
    lock = threading.Lock()

    def recorder(key):
        table = arrivals[key]

        def cb(msg):
            t = time.monotonic_ns()
            stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            with lock:
                table.setdefault(stamp, t)
        return cb

    wrench_pub = {"node": probe.create_publisher(WrenchStamped, "/wrench", pub_qos),
                  "cpp": probe.create_publisher(WrenchStamped, "/cpp/wrench", pub_qos)}
    # One output timed at a time: a second subscription would double the probe's own work per
    # wrench (its callbacks cost more than the subjects'), and only for the node.
    outputs = {"node cmd": (ThrustCommand, "/thrust_command"),
               "node ach": (WrenchStamped, "/achieved_wrench"),
               "cpp ach": (WrenchStamped, "/cpp/achieved_wrench")}

    def subscribe(key):
        ty, topic = outputs[key]
        return probe.create_subscription(ty, topic, recorder(key), sub_qos)
    executor = SingleThreadedExecutor()
    executor.add_node(probe)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()

    msg = WrenchStamped()
    msg.header.frame_id = "base_link_frd"
    msg.wrench.force.y = -50.0
    msg.wrench.torque.z = 10.0
    tag = [1000]

    def send(subject, sec, seq):
        msg.header.stamp.sec = sec
        msg.header.stamp.nanosec = seq
        msg.wrench.force.x = 300.0 + seq % 7
        msg.wrench.force.z = float(seq % 5)
        t = time.monotonic_ns()
        wrench_pub[subject].publish(msg)
        return t

    def run_rate(subject, rate, seconds):
        tag[0] += 1
        sec = tag[0]
        n = round(rate * seconds)
        period = 1e9 / rate
        due = time.monotonic_ns() + 1_000_000
        sends = []
        for i in range(n):
            if sends:
                due = max(due + period, sends[-1] + period / 2)
            now = time.monotonic_ns()
            if due > now:
                time.sleep((due - now) / 1e9)
            sends.append(send(subject, sec, i))
        time.sleep(DROP_AFTER_NS / 1e9 + 0.2)
        return sec, sends

    def evaluate(key, sec, sends):
        with lock:
            table = dict(arrivals[key])
        lat = []
        lost = 0
        for i, t in enumerate(sends):
            at = table.get((sec, i))
            if at is None or at - t > DROP_AFTER_NS:
                lost += 1
            if at is not None:
                lat.append(at - t)
        lat.sort()
        return {"sent": len(sends), "answered": len(lat), "lost": lost,
                "p50": pct(lat, 0.5), "p99": pct(lat, 0.99), "max": lat[-1] if lat else None}

    def handshake(subject, key, proc, timeout=40.0):
        tag[0] += 1
        sec = tag[0]
        t0 = time.monotonic()
        seq = 0
        while time.monotonic() - t0 < timeout:
            if proc.poll() is not None:
                sys.exit(f"{proc.what} exited ({proc.returncode}); log {proc.log_path}:\n"
                         + Path(proc.log_path).read_text()[-2000:])
            send(subject, sec, seq)
            seq += 1
            time.sleep(0.05)
            with lock:
                if any((sec, i) in arrivals[key] for i in range(seq)):
                    return time.monotonic() - t0
        sys.exit(f"{proc.what} never answered within {timeout} s; log {proc.log_path}")

    def scenarios(subject, keys, proc):
        rows = []
        for key in keys:
            sub = subscribe(key)
            handshake(subject, key, proc)
            for label, rate in (("400 Hz", 400.0), ("1 kHz", 1000.0)):
                run_rate(subject, rate, 1.0)
                sec, sends = run_rate(subject, rate, args.seconds)
                rows.append((label, key, evaluate(key, sec, sends)))
            probe.destroy_subscription(sub)
        return rows

    env = dict(os.environ)
    results = []
    print(f"rclpy probe: domain {args.domain}, node {args.node} {' '.join(args.node_arg)}, "
          f"rclcpp peer {cpp_bin}; {args.rounds} rounds of 400 Hz and 1 kHz x {args.seconds:g} s")
    t_all = time.monotonic()
    for r in range(1, args.rounds + 1):
        node = spawn("node", [args.node, "--ros-args", "--params-file", args.params,
                              *args.node_arg], logs / f"rclpy-probe-{os.getpid()}-{r}-node.log", env)
        try:
            print(f"round {r}: node", flush=True)
            results += [(r, *row) for row in scenarios("node", ["node cmd", "node ach"], node)]
        finally:
            stop(node)
        cpp_env = {k: v for k, v in env.items() if k != "LD_LIBRARY_PATH"}
        cpp_env["VENV"] = args.cpp_venv
        script = (f'. "{REPO}/tests/benches/rclcpp_peer/env.sh" && '
                  f'exec "{cpp_bin}" --ros-args -r __ns:=/cpp')
        cpp = spawn("rclcpp peer", script, logs / f"rclpy-probe-{os.getpid()}-{r}-rclcpp.log",
                    cpp_env)
        try:
            print(f"round {r}: rclcpp peer", flush=True)
            results += [(r, *row) for row in scenarios("cpp", ["cpp ach"], cpp)]
        finally:
            stop(cpp)

    us = lambda ns: "-" if ns is None else f"{ns / 1e3:.0f}"
    names = {"node cmd": "node (thrust_command)", "node ach": "node (achieved_wrench)",
             "cpp ach": "rclcpp peer (achieved_wrench)"}
    print("\n| round | scenario | subject (output timed) | sent | answered | p50 (µs) | p99 (µs) | max (µs) | lost (> 100 ms or none) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r, label, key, s in results:
        print(f"| {r} | {label} x {args.seconds:g} s | {names[key]} | {s['sent']} | {s['answered']} | "
              f"{us(s['p50'])} | {us(s['p99'])} | {us(s['max'])} | {s['lost']} |")
    print("\nnode / rclcpp peer, per round (median):")
    for label in ("400 Hz", "1 kHz"):
        for key in ("node cmd", "node ach"):
            for q in ("p50", "p99"):
                ratios = []
                for r in range(1, args.rounds + 1):
                    n = next((s for rr, l, k, s in results if rr == r and l == label and k == key), None)
                    c = next((s for rr, l, k, s in results if rr == r and l == label and k == "cpp ach"), None)
                    if n and c and n[q] and c[q]:
                        ratios.append(n[q] / c[q])
                med = sorted(ratios)[len(ratios) // 2] if ratios else float("nan")
                print(f"  {label}, {names[key]}, {q}: {', '.join(f'{x:.2f}' for x in ratios)} ({med:.2f})")
    print(f"total {time.monotonic() - t_all:.1f} s")
    executor.shutdown(timeout_sec=2.0)
    spinner.join(2.0)
    probe.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
