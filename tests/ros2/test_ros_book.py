"""The node "by the ROS book", from rclpy: simulated time (/clock, use_sim_time), parameter
descriptors with ranges, /parameter_events QoS, parameters that apply, type hashes."""

import time

import pytest
from rcl_interfaces.msg import ParameterType, ParameterValue
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

import ros_harness as rh
from test_params import Params

SIM_SEC = 4242
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"


def bool_value(b):
    return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=b)


class ClockPublisher:
    """/clock as a simulator publishes it (ros_gz_bridge: reliable, keep last 10), at 20 Hz,
    seconds fixed at SIM_SEC."""

    def __init__(self, h):
        from rosgraph_msgs.msg import Clock

        self.h, self.n = h, 0
        qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10,
                         durability=DurabilityPolicy.VOLATILE)
        self.pub = h.node.create_publisher(Clock, "/clock", qos)
        self.msg = Clock()

        def tick():
            self.n += 1
            self.msg.clock.sec, self.msg.clock.nanosec = SIM_SEC, 1000 * self.n
            self.pub.publish(self.msg)

        self.timer = h.node.create_timer(0.05, tick)

    def close(self):
        self.h.node.destroy_timer(self.timer)
        self.h.node.destroy_publisher(self.pub)


@pytest.fixture
def clock(h):
    c = ClockPublisher(h)
    yield c
    c.close()


def clock_subscriptions(h, proc):
    infos = h.node.get_subscriptions_info_by_topic("/clock")
    return [(i.node_name, i.node_namespace, i.topic_type) for i in infos]


def ours(subs, proc):
    return [s for s in subs if s[0] == proc.name]


def diagnostics_of(rec, proc):
    from_node = []
    for _, m in rec.msgs:
        if any(s.name.startswith(f"{proc.name}:") for s in m.status):
            from_node.append(m)
    return from_node


def wait_stamps(h, rec, proc, pred, what, timeout=8.0):
    def cond():
        return next((m for m in reversed(diagnostics_of(rec, proc)) if pred(m.header.stamp)), None)

    return h.spin_until(cond, timeout, lambda: f"{what} (diagnostics stamps seen: "
                        f"{[rh.stamp_key(m.header) for m in diagnostics_of(rec, proc)][-5:]})", proc)


def sim(stamp):
    return stamp.sec == SIM_SEC


def wall(stamp):
    return abs(stamp.sec - time.time()) < 60


def test_no_mistyped_clock_subscription_without_sim_time(h, launcher):
    proc = launcher(name="wallclock")
    h.current_node = proc
    try:
        h.spin_for(1.5)
        subs = clock_subscriptions(h, proc)
        assert not any(t == "builtin_interfaces/msg/Time" for _, _, t in subs), \
            f"a /clock subscription typed builtin_interfaces/msg/Time exists: {subs}"
        assert not ours(subs, proc), f"use_sim_time is false, yet the node subscribes /clock: {subs}"
    finally:
        h.current_node = None
        launcher.stop(proc)


def test_use_sim_time_from_the_command_line_stamps_with_clock(h, launcher, clock):
    from diagnostic_msgs.msg import DiagnosticArray
    from rov_thrust_allocator_msgs.msg import ThrustCommand

    proc = launcher(name="simtime", extra_ros_args=["-p", "use_sim_time:=true"])
    h.current_node = proc
    try:
        h.spin_until(lambda: ours(clock_subscriptions(h, proc), proc), 10.0,
                     lambda: f"the node never subscribed /clock: {clock_subscriptions(h, proc)}")
        subs = ours(clock_subscriptions(h, proc), proc)
        assert all(t == CLOCK_TYPE for _, _, t in subs), subs
        diag = h.record(DiagnosticArray, "/diagnostics")
        tc = h.record(ThrustCommand, proc.topic("thrust_command"))
        wait_stamps(h, diag, proc, sim, f"no diagnostics stamped with /clock ({SIM_SEC} s)")
        # The watchdog's zero command after a wrench stream stops carries /clock time too.
        ws = h.streamer(proc.topic("wrench"), rate_hz=20.0, fx=10.0)
        ws.start()
        h.spin_until(lambda: any(rh.stamp_key(m.header) in set(ws.sent) for _, m in tc.msgs), 10.0,
                     "no thrust_command answered the wrenches")
        ws.stop()
        t0 = time.monotonic()
        h.spin_until(lambda: [m for m in tc.since(t0) if sim(m.header.stamp)], 5.0,
                     lambda: f"no watchdog command stamped with /clock after the wrenches stopped "
                             f"(last: {[rh.stamp_key(m.header) for m in tc.since(t0)][-3:]})")
    finally:
        h.current_node = None
        launcher.stop(proc)


def test_use_sim_time_set_at_run_time(h, launcher, clock):
    from diagnostic_msgs.msg import DiagnosticArray

    proc = launcher(name="switchtime")
    h.current_node = proc
    try:
        p = Params(h, proc)
        diag = h.record(DiagnosticArray, "/diagnostics")
        wait_stamps(h, diag, proc, wall, "no diagnostics stamped with wall-clock time")
        r = p.set(use_sim_time=bool_value(True))[0]
        assert r.successful, f"setting use_sim_time true was refused: {r.reason}"
        h.spin_until(lambda: ours(clock_subscriptions(h, proc), proc), 10.0,
                     lambda: f"use_sim_time true, yet no /clock subscription: {clock_subscriptions(h, proc)}")
        assert all(t == CLOCK_TYPE for _, _, t in ours(clock_subscriptions(h, proc), proc))
        wait_stamps(h, diag, proc, sim, f"after use_sim_time true, no diagnostics stamped {SIM_SEC} s")
        r = p.set(use_sim_time=bool_value(False))[0]
        assert r.successful, f"setting use_sim_time false was refused: {r.reason}"
        diag.clear()
        wait_stamps(h, diag, proc, wall, "after use_sim_time false, no diagnostics stamped with wall-clock time")
        assert p.get1("use_sim_time") is False
    finally:
        h.current_node = None
        launcher.stop(proc)


RANGES = {  # from src/config/docs.rs (the constants the validators use)
    "wrench_timeout": (0.0, 1.7976931348623157e308),
    "dof_priority.surge": (0.0, 1e4),
    "svd_floor": (0.0, 1.0),
    "thrusters.hfl.weight": (1e-6, 1e6),
    "thrusters.hfl.max_rate": (0.0, 1.7976931348623157e308),
    "thrusters.hfl.max_thrust": (0.0, 1e7),
    "thrusters.hfl.min_thrust": (-1e7, 0.0),
}


def test_descriptors_carry_ranges_and_the_default_in_the_description(h, allocator):
    p = Params(h, allocator)
    names = list(RANGES) + ["method", "thrusters.hfl.enabled"]
    # One name per call, as `ros2 param describe` of one parameter: a describe of many does not
    # cross the two-host link (docs/ros2.md, Known limitations).
    d = {n: p.describe(n)[0] for n in names}
    for name, (lo, hi) in RANGES.items():
        r = d[name].floating_point_range
        assert len(r) == 1 and (r[0].from_value, r[0].to_value, r[0].step) == (lo, hi, 0.0), \
            f"{name}: floating_point_range {list(r)}, expected [{lo}, {hi}]"
        assert not d[name].integer_range
    for name in names:
        assert d[name].additional_constraints == "", f"{name}: {d[name].additional_constraints!r}"
        assert "Default: " in d[name].description, f"{name}: {d[name].description!r}"
    assert "Default: wls." in d["method"].description
    assert not d["method"].floating_point_range and not d["thrusters.hfl.enabled"].floating_point_range
    # An integer parameter carries an integer range, step 1, and is read-only.
    rt = p.describe("realtime_priority")[0]
    assert rt.type == ParameterType.PARAMETER_INTEGER, rt
    assert [(r.from_value, r.to_value, r.step) for r in rt.integer_range] == [(0, 99, 1)], rt
    assert not rt.floating_point_range and rt.read_only, rt
    assert "Default: 0." in rt.description, rt.description


def test_todays_parameter_events_qos_and_type_hashes(h, allocator):
    """Known limitations (docs/ros2.md): ros2-client fixes /parameter_events at TRANSIENT_LOCAL and
    RustDDS announces no type hash. This asserts today's behaviour; it fails, saying so, when
    either changes."""
    def infos():
        return [i for i in h.node.get_publishers_info_by_topic("/parameter_events")
                if i.node_name == allocator.name]

    found = h.spin_until(infos, 10.0, "no /parameter_events publisher of the node in the graph")
    assert found[0].qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL, \
        f"/parameter_events is now {found[0].qos_profile.durability}: update docs/ros2.md's Known limitations"
    # The control: an rclpy publisher of the same type does announce a RIHS01 hash, on Kilted
    # and Jazzy alike, so the check below can see one.
    from rov_thrust_allocator_msgs.msg import ThrustCommand

    own = h.node.create_publisher(ThrustCommand, "/rov_test_type_hash_control", 10)
    try:
        mine = h.spin_until(lambda: h.node.get_publishers_info_by_topic("/rov_test_type_hash_control"),
                            10.0, "our own ThrustCommand publisher never appeared in the graph")
        assert str(mine[0].topic_type_hash).startswith("RIHS01_"), \
            f"rclpy announces no RIHS01 hash for its own publisher ({mine[0].topic_type_hash}): the check below proves nothing"
    finally:
        h.node.destroy_publisher(own)
    pubs = [i for i in h.node.get_publishers_info_by_topic(allocator.topic("thrust_command"))
            if i.node_name == allocator.name]
    assert pubs, "no thrust_command publisher of the node in the graph"
    hashes = [str(i.topic_type_hash) for i in pubs]
    print(f"type hashes announced: {hashes} (rclpy's own: {mine[0].topic_type_hash})")
    assert all("RIHS01_" not in x for x in hashes), \
        f"a RIHS01 type hash is announced now ({hashes}): update docs/ros2.md's Known limitations"
