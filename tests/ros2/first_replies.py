"""First replies of fresh clients: each round, a fresh client node calls list_parameters,
then get_parameters, then describe_parameters, each through its own client after it sees
the service (as `ros2 param dump` and rqt_reconfigure do), and the time from each call to its
reply is measured. A reply that has not come within the timeout counts as lost.

    tests/ros2/netns.sh $ROS2_VENV/bin/python tests/ros2/first_replies.py [--rounds N]
        [--peer node|rclpy] [--mapping fastdds|cyclone|both] [--verbose]

Run inside tests/ros2/netns.sh or twohost.sh after `. tests/ros2/env.sh`. With `--peer
rclpy` the server is an rclpy node (tests/ros2/peer_node.py, its parameter services rclpy's own) instead of the
thrust_allocator, to compare against (Fast DDS clients only: an rmw_fastrtps server does not
speak rmw_cyclonedds_cpp's mapping). Prints one line per mapping: p50, p90, max, and how
many replies took over 250 ms or were lost.
"""

import argparse
import os
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

TIMEOUT = 5.0
VERBOSE = False
SLOW = 0.25


def summary(label, samples):
    got = sorted(s for s in samples if s is not None)
    lost = sum(1 for s in samples if s is None)
    slow = sum(1 for s in got if s > SLOW)
    if not got:
        return f"{label}: {len(samples)} replies, all lost"
    p = lambda q: got[min(len(got) - 1, int(q * len(got)))] * 1000
    return (f"{label}: {len(samples)} replies: p50 {statistics.median(got) * 1000:.1f} ms, p90 {p(0.9):.1f} ms, "
            f"max {got[-1] * 1000:.1f} ms; {slow} over {SLOW * 1000:.0f} ms, {lost} lost (> {TIMEOUT:g} s)")


def rclpy_rounds(fqn, rounds, ctx, list_prefix=None):
    import rclpy
    from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters

    per = {"list": [], "get": [], "describe": []}
    for i in range(rounds):
        node = rclpy.create_node(f"first_reply_probe_{os.getpid()}_{i}", context=ctx)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        try:
            for name, srv, fill in (("list", ListParameters, lambda r: setattr(r, "prefixes", [list_prefix] if list_prefix else [])),
                                    ("get", GetParameters, lambda r: setattr(r, "names", ["method"])),
                                    ("describe", DescribeParameters, lambda r: setattr(r, "names", ["method"]))):
                cli = node.create_client(srv, f"{fqn}/{name}_parameters")
                end = time.monotonic() + 10
                while not cli.service_is_ready() and time.monotonic() < end:
                    ex.spin_once(timeout_sec=0.01)
                req = srv.Request()
                fill(req)
                t0 = time.monotonic()
                sent = time.time()
                fut = cli.call_async(req)
                while not fut.done() and time.monotonic() - t0 < TIMEOUT:
                    ex.spin_once(timeout_sec=0.005)
                per[name].append(time.monotonic() - t0 if fut.done() else None)
                if VERBOSE:
                    print(f"    round {i} {name}: sent at {sent:.6f}, reply after "
                          f"{per[name][-1] if per[name][-1] is None else round(per[name][-1] * 1000, 1)} ms")
        finally:
            ex.shutdown()
            node.destroy_node()
    return per


def cyclone_rounds(fqn, rounds, domain, list_prefix=None):
    import cyclone_peer as cp

    per = {"list": [], "get": [], "describe": []}
    for i in range(rounds):
        node = cp.CycloneNode(domain)
        for name, fields in (("list", dict(prefixes=[list_prefix] if list_prefix else [], depth=0)), ("get", dict(names=["method"])),
                             ("describe", dict(names=["method"]))):
            c = node.client(fqn, f"{name}_parameters")
            c.wait_for_service()
            t0 = time.monotonic()
            seq = c.send(**fields)
            try:
                c.result(seq, TIMEOUT, poll=0.0005)  # the rclpy rounds wake on the reply itself
                per[name].append(time.monotonic() - t0)
            except AssertionError:
                per[name].append(None)
        del node
    return per


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=25)
    ap.add_argument("--peer", choices=["node", "rclpy"], default="node")
    ap.add_argument("--mapping", choices=["fastdds", "cyclone", "both"], default="both")
    ap.add_argument("--list-prefix", default=None,
                    help="list only the parameters under this prefix (a reply that fits one datagram: across "
                         "a real link, the node's reply to a full list is lost, docs/ros2.md Known limitations)")
    ap.add_argument("--verbose", action="store_true", help="print each call's wall-clock send time")
    args = ap.parse_args()
    global VERBOSE
    VERBOSE = args.verbose
    domain = int(os.environ.get("ROV_TEST_DOMAIN_ID") or random.SystemRandom().randint(1, 200))
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    import rclpy
    from rclpy.context import Context

    import ros_harness as rh

    ctx = Context()
    rclpy.init(context=ctx)
    logs = Path(tempfile.mkdtemp(prefix="first-replies-"))
    if args.peer == "node":
        proc = rh.AllocatorProcess(logs, domain).start()
        fqn = proc.fqn
        stop = proc.stop
    else:
        import subprocess
        fqn = "/first_reply_peer"
        # On the vehicle in the two-host tier, as the node would be.
        p = subprocess.Popen(rh.vehicle_launcher() + [sys.executable, str(HERE / "peer_node.py"), "--ros-args", "-r", "__node:=first_reply_peer"],
                             env=dict(os.environ), stdout=open(logs / "peer.log", "wb"), stderr=subprocess.STDOUT)
        stop = lambda: (p.terminate(), p.wait(5))
    try:
        time.sleep(2.0)
        print(f"peer {args.peer} ({fqn}), {args.rounds} rounds, domain {domain}, tier {rh.tier()}")
        if args.mapping in ("fastdds", "both"):
            per = rclpy_rounds(fqn, args.rounds, ctx, args.list_prefix)
            for k, v in per.items():
                print(summary(f"  Fast DDS (rclpy) first {k}", v))
        # An rclpy server is rmw_fastrtps's: a Cyclone client cannot call it (other mapping).
        if args.mapping in ("cyclone", "both") and args.peer == "node":
            per = cyclone_rounds(fqn, args.rounds, domain, args.list_prefix)
            for k, v in per.items():
                print(summary(f"  Cyclone DDS first {k}", v))
    finally:
        stop()
        rclpy.shutdown(context=ctx)


if __name__ == "__main__":
    main()
