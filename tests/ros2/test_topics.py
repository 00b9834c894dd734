"""The node driven over real ROS 2 topics by rclpy (Kilted, rmw_fastrtps_cpp):
wrench in (published like `ros2 topic pub`), thrust_command / allocation_status /
achieved_wrench / diagnostics out."""

import math
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rov_thrust_allocator_msgs.msg import AllocationStatus, ThrustCommand

import ros_harness as rh
from ros_harness import PAPER_THRUST, PAPER_TOL, PAPER_WRENCH, UKWIAL_NAMES

DESIRED = [PAPER_WRENCH[k] for k in ("fx", "fy", "fz", "tx", "ty", "tz")]
REQUIRED_DIAG_KEYS = {"method", "saturated", "worst_residual", "input_rate_hz", "solve_time_us",
                      "rejected_count", "skipped_count", "stale_count", "wrench_publishers",
                      "config_generation", "watchdog"}


@pytest.fixture(scope="module")
def expect(params):
    """What the params file says the node should report."""
    names = params.get("thruster_names", UKWIAL_NAMES)
    return dict(
        names=list(names),
        method=params.get("method"),
        body_frame=params.get("body_frame", "base_link"),
        wrench_timeout=float(params.get("wrench_timeout", 0.5)),
        enabled=[bool(params.get(f"thrusters.{n}.enabled", True)) for n in names],
    )


def test_params_file_is_the_ukwial_example(expect):
    assert expect["names"] == UKWIAL_NAMES, "params file thruster_names differ from the paper's ukwial set"


def _recorders(h, node):
    return (h.record(ThrustCommand, node.topic("thrust_command")),
            h.record(AllocationStatus, node.topic("allocation_status")),
            h.record(WrenchStamped, node.topic("achieved_wrench")))


def _start_paper_stream(h, node, frame_id="", **kw):
    ws = h.streamer(node.topic("wrench"), frame_id=frame_id, **PAPER_WRENCH, **kw)
    h.wait_matched(ws.pub, f"{node.fqn} never subscribed to {node.topic('wrench')}")
    return ws.start()


def _status_after(h, st, t, cond, timeout, what):
    def find():
        for m in reversed(st.since(t)):
            if cond(m):
                return m
        return None

    def why():
        last = st.last()
        return (f"{what} (allocation_status received: {len(st.msgs)}; last: "
                f"{None if last is None else (last.status, last.status_text, last.rejected_count)})")

    return h.spin_until(find, timeout, why)


def _curve_command(params, name, f):
    """Expected actuator command of thruster `name` for thrust f (N) from the params file's
    curve, or None if the file gives no (supported) curve."""
    curve = params.get(f"thrusters.{name}.curve")
    if not curve:
        return ("N", f)
    kind = params.get(f"curves.{curve}.type")
    if kind != "quadratic":
        return None
    k = float(params[f"curves.{curve}.k_forward" if f >= 0 else f"curves.{curve}.k_reverse"])
    return (params.get(f"curves.{curve}.unit", "rev/s"), math.copysign(math.sqrt(abs(f) / k), f))


@pytest.mark.parametrize("frame", ["", "body_frame"], ids=["frame_empty", "frame_body"])
def test_paper_example_outputs(h, allocator, expect, params, frame):
    frame_id = expect["body_frame"] if frame == "body_frame" else frame
    tc, st, aw = _recorders(h, allocator)
    ws = _start_paper_stream(h, allocator, frame_id=frame_id)

    cmd = rh.wait_thrust(h, tc, ws, PAPER_THRUST)
    key = rh.stamp_key(cmd.header)

    # ThrustCommand
    assert cmd.header.frame_id == expect["body_frame"]
    assert list(cmd.name) == expect["names"]
    n = len(cmd.name)
    assert (len(cmd.thrust), len(cmd.command), len(cmd.command_unit), len(cmd.saturated)) == (n, n, n, n), \
        "ThrustCommand arrays differ in length"
    assert rh.all_finite(cmd.thrust) and rh.all_finite(cmd.command)
    for name, f, c, unit in zip(cmd.name, cmd.thrust, cmd.command, cmd.command_unit):
        assert unit, f"empty command_unit for {name}"
        if unit == "N":
            assert c == pytest.approx(f, abs=1e-9), f"{name}: command_unit N but command {c} != thrust {f}"
        want = _curve_command(params, name, f)
        if want is not None:
            assert unit == want[0], f"{name}: command_unit {unit!r}, params file says {want[0]!r}"
            assert c == pytest.approx(want[1], rel=1e-6, abs=1e-6), \
                f"{name}: command {c} {unit} for {f} N, expected {want[1]} from the curve"
    assert not any(cmd.saturated), f"paper example must not saturate: {list(cmd.saturated)}"

    # achieved_wrench with the same stamp
    ach = h.spin_until(lambda: next((m for _, m in aw.msgs if rh.stamp_key(m.header) == key), None), 5.0,
                       f"no achieved_wrench with the input stamp {key} arrived "
                       f"({len(aw.msgs)} achieved_wrench received)")
    assert ach.header.frame_id == expect["body_frame"]
    assert rh.close(rh.wrench_vec(ach.wrench), DESIRED, PAPER_TOL), \
        f"achieved_wrench {rh.fmt(rh.wrench_vec(ach.wrench))} != desired {rh.fmt(DESIRED)}"

    # allocation_status for the same input (matched by stamp if the node copies it, else the
    # latest one received after the converged command)
    h.spin_for(0.3)
    stamped = [m for _, m in st.msgs if rh.stamp_key(m.header) == key]
    s = stamped[-1] if stamped else st.last()
    assert s is not None, "no allocation_status received at all while driving the node"
    assert s.status == AllocationStatus.STATUS_OK, f"status {s.status} ({s.status_text!r}), expected STATUS_OK"
    if expect["method"] is not None:
        assert s.method == expect["method"]
    assert s.method_used, "method_used empty"
    assert s.method_used == s.method, f"no fallback expected, but method_used={s.method_used!r}"
    assert rh.close(rh.wrench_vec(s.desired), DESIRED, 1e-9), f"desired {rh.fmt(rh.wrench_vec(s.desired))}"
    assert rh.close(rh.wrench_vec(s.achieved), DESIRED, PAPER_TOL), \
        f"achieved {rh.fmt(rh.wrench_vec(s.achieved))} != desired {rh.fmt(DESIRED)}"
    unalloc = rh.wrench_vec(s.unallocated)
    assert rh.close(unalloc, [d - a for d, a in zip(DESIRED, rh.wrench_vec(s.achieved))], 1e-6), \
        "unallocated != desired - achieved"
    assert rh.close(unalloc, [0.0] * 6, PAPER_TOL)
    assert list(s.name) == expect["names"]
    assert len(s.saturated) == len(s.name) and not any(s.saturated)
    assert list(s.enabled) == expect["enabled"]
    assert math.isfinite(s.solve_time_us) and s.solve_time_us >= 0.0
    assert all(isinstance(d, str) and d for d in s.uncontrollable_dofs)
    assert s.header.frame_id == expect["body_frame"]
    # The counters after rejected_count, and the configuration's identity, in .msg order.
    fields = list(AllocationStatus.get_fields_and_field_types())
    assert fields[fields.index("rejected_count"):] == [
        "rejected_count", "skipped_count", "stale_count", "uncontrollable_dofs", "config_generation",
        "supply_voltage", "current", "total_current", "max_current", "min_thrust", "max_thrust"], fields
    # The paper's vehicle has no measured curve: no current, and its own limits in force.
    n = len(s.name)
    assert (len(s.current), len(s.min_thrust), len(s.max_thrust)) == (n, n, n)
    assert s.total_current == 0.0 and s.max_current == 0.0 and math.isfinite(s.supply_voltage)
    assert all(lo < 0.0 < hi for lo, hi in zip(s.min_thrust, s.max_thrust))
    # The module's node has served earlier streams whose stamps start over (a restarted
    # autopilot): those are counted stale until the watchdog trips, never allocated.
    assert isinstance(s.stale_count, int) and isinstance(s.config_generation, int)


def test_diagnostics(h, allocator, expect):
    diag = h.record(DiagnosticArray, "/diagnostics")
    tc = h.record(ThrustCommand, allocator.topic("thrust_command"))
    ws = _start_paper_stream(h, allocator)
    rh.wait_thrust(h, tc, ws, PAPER_THRUST)
    t0 = time.monotonic()

    def ours(arr):
        return [s for s in arr.status if "allocation" in s.name and allocator.name in s.name]

    def rate_ok():
        for arr in reversed(diag.since(t0)):
            for s in ours(arr):
                try:
                    rate = float(rh.diag_value_map(s).get("input_rate_hz", "nan"))
                except ValueError:
                    continue
                if 5.0 <= rate <= 20.0:
                    return s
        return None

    def why():
        names = sorted({s.name for _, a in diag.msgs for s in a.status})
        last = [ours(a) for _, a in diag.msgs if ours(a)]
        return (f"no /diagnostics DiagnosticStatus named like '{allocator.name}: allocation' reported "
                f"input_rate_hz near the 10 Hz we publish ({len(diag.msgs)} DiagnosticArray received; "
                f"status names seen: {names}; last ours: "
                f"{None if not last else rh.diag_value_map(last[-1][0])})")

    s = h.spin_until(rate_ok, 8.0, why)
    kv = rh.diag_value_map(s)
    missing = REQUIRED_DIAG_KEYS - set(kv)
    assert not missing, f"diagnostic key/values missing {sorted(missing)}; have {sorted(kv)}"
    assert rh.diag_level(s) == 0, f"level {rh.diag_level(s)} ({s.message!r}), expected OK while allocating fine"
    if expect["method"] is not None:
        assert kv["method"] == expect["method"]
    assert int(kv["rejected_count"]) >= 0
    assert kv["stale_count"].isdigit() and kv["config_generation"].isdigit(), kv
    assert int(kv["wrench_publishers"]) >= 1, f"publishers on wrench: {kv['wrench_publishers']}, and we publish"
    assert float(kv["solve_time_us"]) >= 0.0
    assert math.isfinite(float(kv["worst_residual"]))
    assert float(kv["worst_residual"]) <= 1e-2, f"worst_residual {kv['worst_residual']} for a feasible wrench"
    # 1 Hz publication
    h.spin_for(2.2)
    n = len([a for a in diag.since(t0) if ours(a)])
    assert n >= 2, f"only {n} diagnostics from the node in ~{time.monotonic() - t0:.1f} s, expected about 1 Hz"


@pytest.mark.parametrize("bad", [dict(fx=math.nan), dict(tz=math.inf), dict(frame_id="odom")],
                         ids=["nan", "inf", "wrong_frame"])
def test_bad_wrench_rejected(h, allocator, bad):
    tc, st, _ = _recorders(h, allocator)
    ws = _start_paper_stream(h, allocator)
    good = rh.wait_thrust(h, tc, ws, PAPER_THRUST)
    ok = _status_after(h, st, 0.0, lambda m: m.status == AllocationStatus.STATUS_OK, 5.0,
                       "no allocation_status with STATUS_OK while streaming the paper wrench")
    before = ok.rejected_count
    ws.stop()
    h.spin_for(0.05)
    t_bad = time.monotonic()
    ws.publish_once(**bad)

    rej = _status_after(
        h, st, t_bad,
        lambda m: m.status == AllocationStatus.STATUS_REJECTED_INPUT and m.rejected_count >= before + 1,
        3.0, f"after publishing a wrench with {bad} the node never published allocation_status "
             f"STATUS_REJECTED_INPUT with rejected_count > {before}")
    assert rej.status_text, "rejection without a status_text reason"

    cmds = tc.since(t_bad)
    for m in cmds:
        assert rh.all_finite(m.thrust) and rh.all_finite(m.command), f"non-finite thrust published: {m.thrust}"
    # "previous command stands" until the watchdog takes over
    for m in [m for t, m in tc.msgs if t_bad <= t < t_bad + 0.3]:
        assert rh.close(list(m.thrust), list(good.thrust), PAPER_TOL), \
            f"thrust changed after a rejected wrench: {rh.fmt(m.thrust)} vs {rh.fmt(good.thrust)}"


def test_watchdog_zeroes_thrust(h, allocator, expect):
    tc, st, _ = _recorders(h, allocator)
    ws = _start_paper_stream(h, allocator)
    rh.wait_thrust(h, tc, ws, PAPER_THRUST)
    ws.stop()
    t_last = ws.last_publish
    timeout = expect["wrench_timeout"]

    def zero_cmd():
        for t, m in tc.msgs:
            if t >= t_last and len(m.thrust) == len(UKWIAL_NAMES) and all(f == 0.0 for f in m.thrust):
                return (t, m)
        return None

    t_zero, _ = h.spin_until(zero_cmd, timeout + 3.0,
                             f"no all-zero thrust_command within {timeout + 3.0:g} s after the last wrench "
                             f"(wrench_timeout {timeout:g} s)")
    wd = _status_after(h, st, t_last, lambda m: m.status == AllocationStatus.STATUS_WATCHDOG, 3.0,
                       "no allocation_status STATUS_WATCHDOG after the wrenches stopped")
    assert wd.status_text
    dt = t_zero - t_last
    assert dt >= timeout - 0.1, f"watchdog fired {dt:.3f} s after the last wrench, before wrench_timeout {timeout}"
    assert dt <= timeout + 0.4, f"watchdog took {dt:.3f} s after the last wrench (wrench_timeout {timeout})"

    # and a fresh wrench brings allocation back
    ws.start()
    rh.wait_thrust(h, tc, ws, PAPER_THRUST, what="thrust_command after the watchdog")
