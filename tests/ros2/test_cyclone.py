"""The node against a Cyclone DDS peer speaking rmw_cyclonedds_cpp's wire format
(cyclone_peer.py, on the `cyclonedds` binding from PyPI): wrenches in, every output out, and
every parameter service called with rmw_cyclonedds_cpp's request header and reply matching,
alone and at the same time as a Fast DDS client (rclpy over rmw_fastrtps_cpp)."""

import time

import pytest
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters

import cyclone_peer as cp
import ros_harness as rh
from ros_harness import PAPER_THRUST, PAPER_TOL, PAPER_WRENCH, UKWIAL_NAMES

# Stamps of this module's wrenches: after any rclpy streamer's (ros_harness.WrenchStreamer).
STAMP_BASE = 900_000_000


@pytest.fixture(scope="module")
def cyc(domain_id):
    return cp.CycloneNode(domain_id)


def wrench(k: int) -> cp.WrenchStamped:
    w = PAPER_WRENCH
    return cp.WrenchStamped(
        header=cp.Header(stamp=cp.Time(sec=STAMP_BASE + k, nanosec=1000 + k), frame_id=""),
        wrench=cp.Wrench(force=cp.Vector3(w["fx"], w["fy"], w["fz"]),
                         torque=cp.Vector3(w["tx"], w["ty"], w["tz"])))


def stamp(h: cp.Header) -> tuple:
    return (h.stamp.sec, h.stamp.nanosec)


def test_a_cyclone_wrench_is_allocated_and_every_output_arrives(cyc, allocator):
    readers = {
        "thrust_command": cyc.reader("rt" + allocator.topic("thrust_command"), cp.ThrustCommand,
                                     reliable=False, depth=100),
        "allocation_status": cyc.reader("rt" + allocator.topic("allocation_status"),
                                        cp.AllocationStatus, reliable=False, depth=100),
        "achieved_wrench": cyc.reader("rt" + allocator.topic("achieved_wrench"), cp.WrenchStamped,
                                      reliable=False, depth=100),
        "diagnostics": cyc.reader("rt/diagnostics", cp.DiagnosticArray, reliable=False, depth=10),
    }
    got = {k: [] for k in readers}
    writer = cyc.writer("rt" + allocator.topic("wrench"), cp.WrenchStamped)  # ros2 topic pub's QoS
    cp.wait(lambda: writer.get_publication_matched_status().current_count > 0, 10.0,
            f"the node never matched the Cyclone writer on rt{allocator.topic('wrench')}")
    sent = set()

    def answered():
        for name, rd in readers.items():
            got[name].extend(s for s in rd.take(N=100) if hasattr(s, "header"))
        tcs = [m for m in got["thrust_command"] if stamp(m.header) in sent
               and rh.close(list(m.thrust), PAPER_THRUST, PAPER_TOL)]
        if not tcs:
            return None
        key = stamp(tcs[-1].header)
        st = [m for m in got["allocation_status"] if stamp(m.header) == key]
        aw = [m for m in got["achieved_wrench"] if stamp(m.header) == key]
        diag = [s for m in got["diagnostics"] for s in m.status if allocator.name in s.name]
        return (tcs[-1], st[-1], aw[-1], diag[-1]) if st and aw and diag else None

    k = 0
    end = time.monotonic() + 10.0
    result = None
    while result is None and time.monotonic() < end:
        msg = wrench(k)
        writer.write(msg)
        sent.add(stamp(msg.header))
        k += 1
        for _ in range(10):
            result = answered()
            if result is not None:
                break
            time.sleep(0.01)
    assert result is not None, (
        f"from the Cyclone peer's {k} wrenches, the outputs never all came back: "
        f"{ {n: len(v) for n, v in got.items()} } samples taken; thrust_command stamps "
        f"{[stamp(m.header) for m in got['thrust_command'][-3:]]}; node log:\n{allocator.log_tail()}")
    tc, st, aw, diag = result
    assert list(tc.name) == UKWIAL_NAMES
    assert st.status in (0, 1), f"status {st.status}: {st.status_text}"
    assert rh.close([st.desired.force.x, st.desired.force.y, st.desired.torque.z],
                    [PAPER_WRENCH["fx"], PAPER_WRENCH["fy"], PAPER_WRENCH["tz"]], 1e-9)
    achieved = [aw.wrench.force.x, aw.wrench.force.y, aw.wrench.force.z,
                aw.wrench.torque.x, aw.wrench.torque.y, aw.wrench.torque.z]
    assert rh.close(achieved, rh.wrench_vec(st.achieved), 1e-9), \
        f"achieved_wrench {achieved} differs from allocation_status.achieved"
    assert diag.values, "the node's diagnostic status came without values"


@pytest.fixture
def clients(cyc, allocator):
    made = {}

    def client(service):
        if service not in made:
            made[service] = cyc.client(allocator.fqn, service)
            made[service].wait_for_service()
        return made[service]
    return client


def test_every_parameter_service_answers_a_cyclone_client(clients, params):
    lister = clients("list_parameters")
    one = lister.call(prefixes=["thrusters.hfl"], depth=0).result.names
    assert "thrusters.hfl.max_thrust" in one and all(n.startswith("thrusters.hfl.") for n in one), \
        f"list_parameters(prefixes=[thrusters.hfl]) to a Cyclone client: {list(one)}"
    if rh.tier() == "loopback":
        # The full list (1.9 kB) is larger than one datagram at the two-host link's MTU 1500,
        # which RustDDS cannot send (docs/ros2.md, Known limitations).
        listed = lister.call(prefixes=[], depth=0).result.names
        assert "method" in listed and "thrusters.hfl.max_thrust" in listed, \
            f"list_parameters to a Cyclone client: {list(listed)[:20]}..."

    (value,) = clients("get_parameters").call(names=["method"]).values
    assert (value.type, value.string_value) == (cp.PARAMETER_STRING, params["method"])

    types = clients("get_parameter_types").call(names=["method", "wrench_timeout", "no_such_xyz"]).types
    assert list(types) == [cp.PARAMETER_STRING, cp.PARAMETER_DOUBLE, cp.PARAMETER_NOT_SET]

    (d,) = clients("describe_parameters").call(names=["thruster_names"]).descriptors
    assert (d.name, d.type) == ("thruster_names", cp.PARAMETER_STRING_ARRAY)


def test_a_refusal_comes_back_to_a_cyclone_client_with_its_reason(clients, params):
    setp = clients("set_parameters")
    (r,) = setp.call(parameters=[cp.Parameter("method", cp.string_value("nonsense"))]).results
    assert not r.successful, "set_parameters accepted method='nonsense' from a Cyclone client"
    assert "nonsense" in r.reason and "method" in r.reason, f"refusal reason: {r.reason!r}"
    (value,) = clients("get_parameters").call(names=["method"]).values
    assert value.string_value == params["method"], "method changed although the set was refused"

    (r,) = setp.call(parameters=[cp.Parameter("method", cp.string_value("pseudoinverse"))]).results
    assert r.successful, f"set method=pseudoinverse from a Cyclone client refused: {r.reason!r}"
    try:
        (value,) = clients("get_parameters").call(names=["method"]).values
        assert value.string_value == "pseudoinverse"
    finally:
        (r,) = setp.call(parameters=[cp.Parameter("method", cp.string_value(params["method"]))]).results
        assert r.successful, f"could not restore method: {r.reason!r}"


def test_fast_dds_and_cyclone_clients_at_once_each_get_their_own_reply_only(h, cyc, allocator):
    """Each round, two Cyclone clients and an rclpy client ask get_parameters for different
    names at the same moment. Both Cyclone clients read every reply on the topic (one reader
    each), and keep only those with their own header guid, as rmw_cyclonedds_cpp does."""
    a = cyc.client(allocator.fqn, "get_parameters")
    b = cyc.client(allocator.fqn, "get_parameters")
    for c in (a, b):
        c.wait_for_service()
    fast = h.client(GetParameters, allocator.fqn + "/get_parameters")
    h.spin_until(fast.service_is_ready, 10.0, "get_parameters never became available to rclpy")
    rounds = 20
    for i in range(rounds):
        req = GetParameters.Request()
        req.names = ["method"]
        fut = fast.call_async(req)
        sa = a.send(names=["wrench_timeout"])
        sb = b.send(names=["thruster_names", "method"])
        h.spin_until(fut.done, 5.0, f"round {i}: rclpy's get_parameters never answered")
        ra, rb = a.result(sa), b.result(sb)
        (fv,) = fut.result().values
        assert fv.type == ParameterType.PARAMETER_STRING, f"round {i}: rclpy got {fut.result()}"
        assert [v.type for v in ra.values] == [cp.PARAMETER_DOUBLE], f"round {i}: client a got {ra}"
        assert [v.type for v in rb.values] == [cp.PARAMETER_STRING_ARRAY, cp.PARAMETER_STRING], \
            f"round {i}: client b got {rb}"
    time.sleep(0.3)
    for c, other in ((a, b), (b, a)):
        c.poll()
        assert sorted(c.mine) == list(range(1, rounds + 1)), f"replies by seq: {sorted(c.mine)}"
        assert all(len(v) == 1 for v in c.mine.values()), "a request was answered twice"
        assert any(g == other.guid for g, _, _ in c.replies), \
            "a Cyclone client never saw the other's replies: the guid filter was not exercised"


def undecodable_count(cyc, allocator, at_least: int, timeout: float = 5.0) -> int:
    """`undecodable_request_count` of the node's /diagnostics, once it is at least `at_least`."""
    rd = cyc.reader("rt/diagnostics", cp.DiagnosticArray, reliable=False, depth=10)
    seen = []

    def count():
        for m in rd.take(N=10):
            for s in getattr(m, "status", []):
                if allocator.name in s.name:
                    seen.extend(int(kv.value) for kv in s.values if kv.key == "undecodable_request_count")
        return seen and seen[-1] >= at_least and seen[-1]
    return cp.wait(count, timeout, lambda: f"/diagnostics never counted {at_least} undecodable requests "
                                           f"(undecodable_request_count seen: {seen})")


def test_a_request_in_neither_form_is_logged_once_per_client_and_others_are_still_answered(
        domain_id, cyc, clients, allocator):
    # A participant of its own: one participant cannot give a topic two types.
    broken = cp.CycloneNode(domain_id).client(allocator.fqn, "get_parameters", request_type=cp.HeaderOnly)
    broken.wait_for_service()
    for _ in range(3):
        broken.send()
    what = "request from client"
    cp.wait(lambda: what in allocator.log_path.read_text(errors="replace"), 5.0,
            lambda: f"the node never logged the header-only request; log:\n{allocator.log_tail()}")
    (value,) = clients("get_parameters").call(names=["method"]).values
    assert value.type == cp.PARAMETER_STRING
    time.sleep(0.5)
    lines = [l for l in allocator.log_path.read_text(errors="replace").splitlines() if what in l]
    assert len(lines) == 1, f"logged {len(lines)} times for one client: {lines}"
    assert "get_parameters" in lines[0] and "not decodable" in lines[0], lines[0]
    broken.poll()
    assert not broken.mine, f"a header-only request got a reply: {broken.mine}"
    assert undecodable_count(cyc, allocator, 3) == 3, "each header-only request counts once"
