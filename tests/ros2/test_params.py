"""Parameters of the node through the standard rcl_interfaces services, called
from rclpy: /<node>/list_parameters, get_parameters, set_parameters,
describe_parameters."""

import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import (DescribeParameters, GetParameters,
                                ListParameters, SetParameters)
from rov_thrust_allocator_msgs.msg import AllocationStatus, ThrustCommand

import ros_harness as rh
from ros_harness import PAPER_THRUST, PAPER_WRENCH, UKWIAL_NAMES

# every thruster has these (enabled defaults to true); position/direction/effectiveness/
# max_rate/curve are listed only where the params file gives them (checked below)
THRUSTER_FIELDS = ["min_thrust", "max_thrust", "weight", "enabled"]
TOP_LEVEL = ["method", "dofs", "thruster_names", "wrench_timeout", "body_frame", "saturation"]


def value_of(pv: ParameterValue):
    t = pv.type
    return {
        ParameterType.PARAMETER_NOT_SET: lambda: None,
        ParameterType.PARAMETER_BOOL: lambda: pv.bool_value,
        ParameterType.PARAMETER_INTEGER: lambda: pv.integer_value,
        ParameterType.PARAMETER_DOUBLE: lambda: pv.double_value,
        ParameterType.PARAMETER_STRING: lambda: pv.string_value,
        ParameterType.PARAMETER_BYTE_ARRAY: lambda: list(pv.byte_array_value),
        ParameterType.PARAMETER_BOOL_ARRAY: lambda: list(pv.bool_array_value),
        ParameterType.PARAMETER_INTEGER_ARRAY: lambda: list(pv.integer_array_value),
        ParameterType.PARAMETER_DOUBLE_ARRAY: lambda: list(pv.double_array_value),
        ParameterType.PARAMETER_STRING_ARRAY: lambda: list(pv.string_array_value),
    }[t]()


class Params:
    def __init__(self, h, node):
        self.h, self.node = h, node
        base = node.fqn
        self.list_cli = h.client(ListParameters, f"{base}/list_parameters")
        self.get_cli = h.client(GetParameters, f"{base}/get_parameters")
        self.set_cli = h.client(SetParameters, f"{base}/set_parameters")
        self.desc_cli = h.client(DescribeParameters, f"{base}/describe_parameters")

    def list(self, prefixes=(), depth=0):
        req = ListParameters.Request()
        req.prefixes = list(prefixes)
        req.depth = depth
        return self.h.call(self.list_cli, req).result

    def get(self, *names):
        req = GetParameters.Request()
        req.names = list(names)
        res = self.h.call(self.get_cli, req)
        assert len(res.values) == len(names), \
            f"get_parameters returned {len(res.values)} values for {len(names)} names"
        return res.values

    def get1(self, name):
        return value_of(self.get(name)[0])

    def set(self, **values):
        req = SetParameters.Request()
        for name, pv in values.items():
            req.parameters.append(Parameter(name=name, value=pv))
        res = self.h.call(self.set_cli, req)
        assert len(res.results) == len(values)
        return res.results

    def describe(self, *names):
        req = DescribeParameters.Request()
        req.names = list(names)
        return self.h.call(self.desc_cli, req).descriptors


def string_value(s):
    return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=s)


@pytest.fixture
def p(h, allocator):
    return Params(h, allocator)


def test_list_parameters(p, params):
    if rh.tier() == "twohost":
        # Across the 1500-MTU link this reply (~1.7 KB) is sent fragmented and never arrives
        # (RustDDS 0.15.1; asserted in test_param_services_link.py): list in small pieces.
        import param_calls

        calls = param_calls.ParamCalls(p.h.node, p.h.executor, p.node.fqn, params)
        try:
            names = set(calls.names_by_small_calls())
        finally:
            calls.close()
    else:
        names = set(p.list().names)
    expected = set(TOP_LEVEL) | {f"thrusters.{n}.{f}" for n in UKWIAL_NAMES for f in THRUSTER_FIELDS}
    missing = expected - names
    assert not missing, f"list_parameters lacks {sorted(missing)}; it returned {sorted(names)}"
    ours = [n for n in params if n in TOP_LEVEL or n.startswith(("thrusters.", "dof_priority.", "curves."))]
    missing_from_file = set(ours) - names
    assert not missing_from_file, f"parameters of the params file not listed: {sorted(missing_from_file)}"
    # Only the parameters that apply: ukwial controls surge, sway, heave and yaw.
    priorities = sorted(n for n in names if n.startswith("dof_priority."))
    assert priorities == ["dof_priority.heave", "dof_priority.surge", "dof_priority.sway",
                          "dof_priority.yaw"], priorities


def test_list_parameters_with_prefix(p):
    res = p.list(prefixes=["thrusters.hfl"], depth=0)
    assert "thrusters.hfl.max_thrust" in res.names, f"prefix listing returned {list(res.names)}"
    stray = [n for n in res.names if not n.startswith("thrusters.hfl.")]
    assert not stray, f"prefix 'thrusters.hfl' listing returned names outside it: {stray}"


def test_get_parameters(p, params):
    vals = p.get("method", "thruster_names", "wrench_timeout", "body_frame", "saturation",
                 "thrusters.hfl.max_thrust", "thrusters.vert.enabled")
    types = [v.type for v in vals]
    assert types == [ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_STRING_ARRAY,
                     ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_STRING,
                     ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_DOUBLE,
                     ParameterType.PARAMETER_BOOL], f"types {types}"
    method, names, timeout, frame, sat, hfl_max, vert_en = [value_of(v) for v in vals]
    if "method" in params:
        assert method == params["method"]
    assert method in ("qp", "wls", "pseudoinverse", "svd", "walsh")
    assert names == UKWIAL_NAMES
    assert timeout == pytest.approx(float(params.get("wrench_timeout", 0.5)))
    assert frame == params.get("body_frame", "base_link")
    assert sat in ("clip", "scale", "redistribute")
    if "thrusters.hfl.max_thrust" in params:
        assert hfl_max == pytest.approx(float(params["thrusters.hfl.max_thrust"]))
    assert vert_en == bool(params.get("thrusters.vert.enabled", True))


def test_get_undeclared_parameter(p):
    # rclcpp and rclpy answer an undeclared name with an empty response (or NOT_SET)
    req = GetParameters.Request()
    req.names = ["no_such_parameter_xyz"]
    res = p.h.call(p.get_cli, req)
    assert [v.type for v in res.values] in ([], [ParameterType.PARAMETER_NOT_SET]), \
        f"undeclared parameter answered with {list(res.values)}"


def test_describe_parameters(p):
    names = ["method", "wrench_timeout", "thruster_names", "thrusters.hrr.max_thrust"]
    ds = p.describe(*names)
    assert [d.name for d in ds] == names
    assert [d.type for d in ds] == [ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_DOUBLE,
                                    ParameterType.PARAMETER_STRING_ARRAY, ParameterType.PARAMETER_DOUBLE]


def test_set_method_refused_keeps_value(p):
    before = p.get1("method")
    (r,) = p.set(method=string_value("nonsense"))
    assert not r.successful, "set_parameters accepted method='nonsense'"
    assert r.reason.strip(), "refusal of method='nonsense' came without a reason"
    assert p.get1("method") == before, "method changed although the set was refused"


def test_set_wrong_type_refused(p):
    before = p.get1("method")
    (r,) = p.set(method=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=3))
    assert not r.successful, "set_parameters accepted an integer for the string parameter 'method'"
    assert r.reason.strip()
    assert p.get1("method") == before


def test_set_method_accepted_and_used(h, p, allocator):
    before = p.get1("method")
    (r,) = p.set(method=string_value("pseudoinverse"))
    assert r.successful, f"set method=pseudoinverse refused: {r.reason!r}"
    assert p.get1("method") == "pseudoinverse"
    try:
        tc = h.record(ThrustCommand, allocator.topic("thrust_command"))
        st = h.record(AllocationStatus, allocator.topic("allocation_status"))
        ws = h.streamer(allocator.topic("wrench"), **PAPER_WRENCH)
        h.wait_matched(ws.pub, f"{allocator.fqn} never subscribed to wrench")
        ws.start()
        rh.wait_thrust(h, tc, ws, PAPER_THRUST, what="thrust_command with method=pseudoinverse")
        h.spin_until(lambda: any(m.method == "pseudoinverse" and m.method_used == "pseudoinverse"
                                 for _, m in st.msgs), 5.0,
                     lambda: "allocation_status never reported method/method_used 'pseudoinverse' after the "
                             f"parameter change (last: {None if st.last() is None else (st.last().method, st.last().method_used)})")
        ws.stop()
    finally:
        if before != "pseudoinverse":
            (r2,) = p.set(method=string_value(before))
            assert r2.successful, f"could not restore method={before!r}: {r2.reason!r}"
