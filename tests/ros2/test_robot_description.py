"""use_robot_description over DDS: the node waits (zero thrust, IDLE, "waiting for
robot_description"), takes the geometry from a transient_local std_msgs/String as
robot_state_publisher publishes it (also when the node joins late), and refuses a bad
description while keeping the geometry it has."""

import json
import subprocess
import time

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rov_thrust_allocator_msgs.msg import AllocationStatus, ThrustCommand
from std_msgs.msg import String

import ros_harness as rh

URDF = rh.REPO / "urdf" / "bluerov2_heavy.urdf"
VEHICLE = rh.REPO / "params" / "bluerov2_heavy_urdf.yaml"
WRENCH = dict(fx=50.0, fy=-10.0, fz=20.0, tx=0.0, ty=0.0, tz=5.0)
# robot_state_publisher's QoS for robot_description.
LATCHED = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture(scope="module")
def topic_params(tmp_path_factory):
    """The shipped URDF vehicle with the geometry from the topic instead of the file."""
    doc = yaml.safe_load(VEHICLE.read_text())
    p = doc["/**"]["ros__parameters"]
    del p["urdf_file"]
    p["use_robot_description"] = True
    # The copy lives elsewhere: its T200 tables by absolute path.
    for table in p["curves"]["t200"]["tables"].values():
        table["file"] = str((VEHICLE.parent / table["file"]).resolve())
    path = tmp_path_factory.mktemp("urdf") / "topic.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.fixture(scope="module")
def expected():
    """What the offline allocator gives for WRENCH on the same vehicle: (names, thrust)."""
    w = "surge={fx},sway={fy},heave={fz},roll={tx},pitch={ty},yaw={tz}".format(**WRENCH)
    out = subprocess.run([str(rh.allocator_bin()), "allocate", "--params-file", str(VEHICLE), "--json",
                          "--wrench", w], cwd=str(rh.REPO), check=True, capture_output=True, text=True)
    v = json.loads(out.stdout)
    return v["thrusters"], v["thrust"]


def _publish_description(h, topic, text):
    pub = h.node.create_publisher(String, topic, LATCHED)
    h._owned.append(("pub", pub))
    pub.publish(String(data=text))
    return pub


def _wait_status(h, st, t, cond, what, timeout=10.0):
    def find():
        return next((m for m in reversed(st.since(t)) if cond(m)), None)
    return h.spin_until(find, timeout, lambda: f"{what} (last status: "
                        f"{None if st.last() is None else (st.last().status, st.last().status_text)})")


def test_waits_with_zero_thrust_then_allocates_and_keeps_its_geometry_on_a_bad_description(
        h, launcher, topic_params, expected):
    node = launcher(name="urdf_waiting", params=topic_params)
    h.current_node = node
    tc = h.record(ThrustCommand, node.topic("thrust_command"))
    st = h.record(AllocationStatus, node.topic("allocation_status"))
    diag = h.record(DiagnosticArray, "/diagnostics")
    # Waiting: zero thrust (no thrusters yet), IDLE, the documented text; a wrench changes nothing.
    ws = h.streamer(node.topic("wrench"), **WRENCH)
    h.wait_matched(ws.pub, f"{node.fqn} never subscribed to its wrench topic")
    ws.start()
    t0 = time.monotonic()
    s = _wait_status(h, st, t0, lambda m: m.status == AllocationStatus.STATUS_IDLE
                     and m.status_text == "waiting for robot_description",
                     "the waiting node never reported IDLE 'waiting for robot_description'")
    assert list(s.name) == []
    h.spin_until(lambda: tc.since(t0), 5.0, "no zero thrust_command while waiting")
    h.spin_for(1.0)
    assert all(len(m.thrust) == 0 or all(f == 0.0 for f in m.thrust) for m in tc.since(t0)), \
        "thrust was commanded before a robot_description arrived"

    # The description (latched, as robot_state_publisher sends it): the right thrust.
    names, thrust = expected
    _publish_description(h, node.topic("robot_description"), URDF.read_text())
    m = rh.wait_thrust(h, tc, ws, thrust, timeout=15.0, what="thrust_command after the description")
    assert list(m.name) == names

    # A bad description (a zero axis) is refused: the geometry stays, the reason is in diagnostics.
    bad = URDF.read_text().replace('<axis xyz="1 0 0"/>', '<axis xyz="0 0 0"/>', 1)
    t1 = time.monotonic()
    _publish_description(h, node.topic("robot_description"), bad)

    def refused():
        for d in diag.since(t1):
            for s in d.status:
                if s.name.startswith("urdf_waiting") and any(
                        kv.key == "robot_description" and "zero axis" in kv.value for kv in s.values):
                    return s
        return None
    s = h.spin_until(refused, 10.0, "diagnostics never showed the refused robot_description")
    assert rh.diag_level(s) >= 1 and "robot_description refused" in s.message
    t2 = time.monotonic()
    h.spin_until(lambda: [m for m in tc.since(t2) if rh.close(list(m.thrust), thrust, rh.PAPER_TOL)],
                 5.0, "the old geometry did not stay after the refused description")
    assert "robot_description refused" in node.log_tail(200)
    ws.stop()
    launcher.stop(node)
    h.current_node = None


def test_a_late_joining_node_gets_the_latched_description(h, launcher, topic_params, expected):
    # Published before the node exists: transient_local delivers it when the node joins.
    _publish_description(h, "/late/robot_description", URDF.read_text())
    h.spin_for(0.5)
    node = launcher(name="urdf_late", namespace="/late", params=topic_params)
    h.current_node = node
    tc = h.record(ThrustCommand, node.topic("thrust_command"))
    ws = h.streamer(node.topic("wrench"), **WRENCH)
    h.wait_matched(ws.pub, f"{node.fqn} never subscribed to its wrench topic")
    ws.start()
    names, thrust = expected
    m = rh.wait_thrust(h, tc, ws, thrust, timeout=15.0, what="thrust_command of the late joiner")
    assert list(m.name) == names
    ws.stop()
    launcher.stop(node)
    h.current_node = None
