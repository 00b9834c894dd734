"""The node in the ROS graph when remapped: `-r __ns:=/rov1 -r __node:=alloc`."""

import pytest
from rcl_interfaces.srv import GetParameters
from rov_thrust_allocator_msgs.msg import AllocationStatus, ThrustCommand

import ros_harness as rh
from ros_harness import PAPER_THRUST, PAPER_WRENCH

NS, NAME = "/rov1", "alloc"


def _params_for_renamed_node(tmp_dir):
    """The params file, or (if none of its sections applies to /rov1/alloc under ROS rules,
    e.g. it only has `thrust_allocator:`) a copy whose section is `/**`."""
    import yaml

    src = rh.params_file()
    doc = yaml.safe_load(src.read_text()) or {}
    if any(str(k) in ("/**", NAME, f"{NS}/{NAME}", f"{NS.strip('/')}/{NAME}") for k in doc):
        return src
    sections = [v for v in doc.values() if isinstance(v, dict) and "ros__parameters" in v]
    assert len(sections) == 1, f"{src}: cannot tell which section to give {NS}/{NAME}"
    out = tmp_dir / f"{src.stem}-all-nodes.yaml"
    out.write_text(yaml.safe_dump({"/**": sections[0]}, sort_keys=False))
    return out


@pytest.fixture(scope="module")
def alloc_ns(launcher, _harness, tmp_path_factory):
    proc = launcher(name=NAME, namespace=NS, params=_params_for_renamed_node(tmp_path_factory.mktemp("params")))
    _harness.current_node = proc
    yield proc
    _harness.current_node = None
    launcher.stop(proc)


def test_node_in_graph_under_name_and_namespace(h, alloc_ns):
    # the launcher already waited for it; check it is there under exactly that name
    assert (NAME, NS) in h.node.get_node_names_and_namespaces()


def _wait_entities(h, getter, wanted, what):
    def have():
        got = dict(getter(NAME, NS))
        return all(t in got and typ in got[t] for t, typ in wanted.items()) and got

    return h.spin_until(have, 10.0, lambda: f"{what} of {NS}/{NAME} never included {wanted}; "
                                           f"graph has {getter(NAME, NS)}")


def test_topics_are_namespaced(h, alloc_ns):
    _wait_entities(h, h.node.get_publisher_names_and_types_by_node, {
        "/rov1/thrust_command": "rov_thrust_allocator_msgs/msg/ThrustCommand",
        "/rov1/allocation_status": "rov_thrust_allocator_msgs/msg/AllocationStatus",
        "/rov1/achieved_wrench": "geometry_msgs/msg/WrenchStamped",
        "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    }, "publishers")
    _wait_entities(h, h.node.get_subscriber_names_and_types_by_node, {
        "/rov1/wrench": "geometry_msgs/msg/WrenchStamped",
    }, "subscriptions")


def test_parameter_services_are_under_the_remapped_name(h, alloc_ns):
    _wait_entities(h, h.node.get_service_names_and_types_by_node, {
        f"{NS}/{NAME}/{s}": f"rcl_interfaces/srv/{t}" for s, t in [
            ("get_parameters", "GetParameters"), ("set_parameters", "SetParameters"),
            ("list_parameters", "ListParameters"), ("describe_parameters", "DescribeParameters")]
    }, "services")
    cli = h.client(GetParameters, f"{NS}/{NAME}/get_parameters")
    req = GetParameters.Request()
    req.names = ["thruster_names"]
    res = h.call(cli, req)
    assert list(res.values[0].string_array_value) == rh.UKWIAL_NAMES


def test_idle_before_any_wrench(h, alloc_ns):
    # nothing has published on /rov1/wrench yet in this module
    st = h.record(AllocationStatus, alloc_ns.topic("allocation_status"))
    tc = h.record(ThrustCommand, alloc_ns.topic("thrust_command"))
    s = h.spin_until(lambda: next((m for _, m in st.msgs if m.status == AllocationStatus.STATUS_IDLE), None),
                     5.0, "the node never published allocation_status STATUS_IDLE before receiving a wrench "
                          f"(received {[m.status for _, m in st.msgs][-5:]})")
    assert s.status_text
    zero = h.spin_until(lambda: next((m for _, m in tc.msgs), None), 5.0,
                        "no thrust_command published while idle")
    assert list(zero.thrust) == [0.0] * len(rh.UKWIAL_NAMES), f"idle thrust {list(zero.thrust)} is not zero"


def test_drive_in_namespace(h, alloc_ns):
    tc = h.record(ThrustCommand, alloc_ns.topic("thrust_command"))
    ws = h.streamer(alloc_ns.topic("wrench"), **PAPER_WRENCH)
    h.wait_matched(ws.pub, f"{alloc_ns.fqn} never subscribed to /rov1/wrench")
    ws.start()
    rh.wait_thrust(h, tc, ws, PAPER_THRUST, what="/rov1/thrust_command")
