"""The node under `ros2 launch`: launch/thrust_allocator.launch.py and the command lines and
parameter files launch_ros (0.28) gives a process, fed to the real binary; and the repeated
SIGINT that Ctrl-C under `ros2 launch` delivers.

launch_ros is not on PyPI, so `launch_shim` evaluates the launch file against stand-ins of the
launch API it uses and renders its Node the way launch_ros does (see launch_shim's docstring).
Every name, namespace, remap and parameter is then checked over DDS from rclpy.
"""

import os
import signal
import stat
import time
from pathlib import Path

import pytest
import yaml
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters
from rov_thrust_allocator_msgs.msg import ThrustCommand

import launch_shim
import ros_harness as rh

# The package's share directory: the colcon install's (tests/colcon/run.sh sets it), else the
# source tree, which has the same layout (launch/, params/, urdf/).
SHARE = Path(os.environ.get("ROV_PKG_SHARE") or rh.REPO)
LAUNCH_FILE = SHARE / "launch" / "thrust_allocator.launch.py"
HEAVY = rh.load_params_yaml(SHARE / "params" / "bluerov2_heavy.yaml")
HEAVY_NAMES = HEAVY["thruster_names"]


# ------------------------------------------------------------------------------- helpers
@pytest.fixture
def start(h, domain_id, node_log_dir):
    """start(argv, name, namespace) -> the binary started with exactly `argv`, once it is in the
    graph as namespace/name. Stopped with SIGINT when the test ends, which must exit 0."""
    running = []

    def go(argv, name, namespace="/"):
        __tracebackhide__ = True
        proc = rh.AllocatorProcess(node_log_dir, domain_id, name=name, namespace=namespace)
        proc.args = [str(a) for a in argv]
        running.append(proc.start())
        h.current_node = proc
        h.wait_node_in_graph(proc)
        return proc

    yield go
    h.current_node = None
    codes = {p.fqn: p.stop() for p in running}
    assert all(c == 0 for c in codes.values()), f"exit codes after SIGINT: {codes}"


def get_params(h, proc, *names):
    cli = h.client(GetParameters, f"{proc.fqn}/get_parameters")
    req = GetParameters.Request()
    req.names = list(names)
    values = h.call(cli, req).values
    out = {}
    for n, v in zip(names, values):
        t = v.type
        out[n] = {
            ParameterType.PARAMETER_NOT_SET: None,
            ParameterType.PARAMETER_BOOL: v.bool_value,
            ParameterType.PARAMETER_INTEGER: v.integer_value,
            ParameterType.PARAMETER_DOUBLE: v.double_value,
            ParameterType.PARAMETER_STRING: v.string_value,
            ParameterType.PARAMETER_DOUBLE_ARRAY: list(v.double_array_value),
            ParameterType.PARAMETER_STRING_ARRAY: list(v.string_array_value),
        }.get(t, ("type", t))
    return out


def wait_answer(h, wrench_topic, command_topic, n_thrusters):
    """Streams wrenches on `wrench_topic` until a ThrustCommand answering one of them (same
    stamp) arrives on `command_topic`; returns it."""
    __tracebackhide__ = True
    tc = h.record(ThrustCommand, command_topic)
    ws = h.streamer(wrench_topic, rate_hz=20.0, fx=10.0).start()

    def answered():
        sent = set(ws.sent)
        return next((m for _, m in tc.msgs if rh.stamp_key(m.header) in sent), None)

    cmd = h.spin_until(answered, 15.0, lambda: f"no ThrustCommand on {command_topic} answered a wrench "
                                               f"published on {wrench_topic} ({len(ws.sent)} sent, "
                                               f"{len(tc.msgs)} ThrustCommand received)")
    ws.stop()
    assert len(cmd.thrust) == n_thrusters and rh.all_finite(cmd.thrust), cmd
    return cmd


def topics_of(h, proc):
    pubs = dict(h.node.get_publisher_names_and_types_by_node(proc.name, proc.namespace))
    subs = dict(h.node.get_subscriber_names_and_types_by_node(proc.name, proc.namespace))
    return pubs, subs


# ------------------------------------------------------ launch_ros's shapes, literally
def test_launch_ros_argv_shapes_all_take_effect(h, start, tmp_path):
    """The shapes launch_ros writes: a `ros_arguments` scope in front, `-r __node:=`/`__ns:=`,
    the shipped params file, a temporary params file (mode 0600, `/<ns>/<name>:` key, nested
    dict flattened, list tagged !!python/tuple), `-p name:=<YAML document>`, remaps."""
    params = {"method": "qp", "dof_priority": {"surge": 3.0, "yaw": 0.5},
              "dofs": ["surge", "sway", "heave", "roll", "pitch", "yaw"],
              "thrusters": {"front_port": {"max_thrust": 45.0}}}
    tmp = launch_shim.params_file_from_dict(launch_shim.normalize_parameter_dict(params),
                                            "/rov/alloc", True, tmp_dir=tmp_path)
    text = Path(tmp).read_text()
    assert stat.S_IMODE(os.stat(tmp).st_mode) == 0o600
    assert text.startswith("/rov/alloc:\n  ros__parameters:\n"), text
    assert "    dof_priority.surge: 3.0\n" in text and "dofs: !!python/tuple\n" in text, text
    wrench_timeout = "wrench_timeout:=" + yaml.dump(0.25)
    assert wrench_timeout == "wrench_timeout:=0.25\n...\n"
    argv = [rh.allocator_bin(), "--ros-args", "--log-level", "debug",
            "--ros-args", "-r", "__node:=alloc", "-r", "__ns:=/rov",
            "--params-file", SHARE / "params" / "bluerov2_heavy.yaml", "--params-file", tmp,
            "-p", wrench_timeout, "-p", "body_frame:=" + yaml.dump("hull"),
            "-p", "thrusters.rear_port.min_thrust:=" + yaml.dump(-35.0),
            "-r", "wrench:=/controller/wrench", "-r", "thrust_command:=thrusters/command"]
    proc = start(argv, "alloc", "/rov")
    got = get_params(h, proc, "method", "dof_priority.surge", "dof_priority.yaw", "dof_priority.heave",
                     "dofs", "thrusters.front_port.max_thrust", "wrench_timeout", "body_frame",
                     "thrusters.rear_port.min_thrust", "thruster_names")
    assert got == {"method": "qp", "dof_priority.surge": 3.0, "dof_priority.yaw": 0.5,
                   "dof_priority.heave": HEAVY["dof_priority.heave"], "dofs": params["dofs"],
                   "thrusters.front_port.max_thrust": 45.0, "wrench_timeout": 0.25, "body_frame": "hull",
                   "thrusters.rear_port.min_thrust": -35.0, "thruster_names": HEAVY_NAMES}
    pubs, subs = h.spin_until(lambda: "/controller/wrench" in topics_of(h, proc)[1] and topics_of(h, proc),
                              10.0, lambda: f"/rov/alloc never subscribed /controller/wrench: {topics_of(h, proc)}")
    assert "/rov/thrusters/command" in pubs and "/rov/thrust_command" not in pubs, pubs
    assert "/rov/allocation_status" in pubs, pubs
    wait_answer(h, "/controller/wrench", "/rov/thrusters/command", len(HEAVY_NAMES))


def test_launch_ros_shapes_without_node_name(h, start, tmp_path):
    """No name: no `__node:=`, the temporary file is keyed `/**`; a list `-p` is a block
    sequence tagged !!python/tuple."""
    tmp = launch_shim.params_file_from_dict({"method": "svd", "use_sim_time": True}, "", False,
                                            tmp_dir=tmp_path)
    assert Path(tmp).read_text().startswith("/**:\n  ros__parameters:\n")
    dofs = "dofs:=" + yaml.dump(("surge", "sway", "heave", "roll", "pitch", "yaw"))
    assert dofs.startswith("dofs:=!!python/tuple\n- surge\n"), dofs
    argv = [rh.allocator_bin(), "--ros-args", "-r", "__ns:=/rov2",
            "--params-file", SHARE / "params" / "bluerov2_heavy.yaml", "--params-file", tmp, "-p", dofs]
    proc = start(argv, "thrust_allocator", "/rov2")
    assert get_params(h, proc, "method", "use_sim_time", "dofs") == {
        "method": "svd", "use_sim_time": True, "dofs": ["surge", "sway", "heave", "roll", "pitch", "yaw"]}
    wait_answer(h, "/rov2/wrench", "/rov2/thrust_command", len(HEAVY_NAMES))


# --------------------------------------------------------------------- the launch file
def test_launch_file_declares_the_documented_arguments():
    args = launch_shim.declared_arguments(LAUNCH_FILE)
    assert list(args) == ["vehicle", "namespace", "node_name", "method", "wrench_topic", "use_sim_time",
                          "log_level", "urdf_file", "use_robot_description"]
    assert {k: a.default_value for k, a in args.items()} == {
        "vehicle": "bluerov2_heavy", "namespace": "", "node_name": "thrust_allocator", "method": "",
        "wrench_topic": "", "use_sim_time": "false", "log_level": "info", "urdf_file": "",
        "use_robot_description": "false"}
    assert all(a.description for a in args.values())


def test_launch_file_as_in_the_readme(h, start, tmp_path):
    """ros2 launch rov_thrust_allocator thrust_allocator.launch.py vehicle:=bluerov2_heavy
    namespace:=rov1 method:=qp wrench_topic:=/controller/wrench"""
    [node] = launch_shim.evaluate(LAUNCH_FILE, {"vehicle": "bluerov2_heavy", "namespace": "rov1",
                                                "method": "qp", "wrench_topic": "/controller/wrench"}, SHARE)
    assert (node.package, node.executable) == ("rov_thrust_allocator", "thrust_allocator")
    argv = launch_shim.render(node, rh.allocator_bin(), tmp_dir=tmp_path)
    assert argv[1:8] == ["--ros-args", "--log-level", "info", "--ros-args", "-r", "__node:=thrust_allocator",
                         "-r"] and argv[8] == "__ns:=/rov1", argv
    assert argv[9:11] == ["--params-file", str(SHARE / "params" / "bluerov2_heavy.yaml")], argv
    assert argv[-2:] == ["-r", "wrench:=/controller/wrench"], argv
    assert Path(argv[12]).read_text().startswith("/rov1/thrust_allocator:\n  ros__parameters:\n")
    proc = start(argv, "thrust_allocator", "/rov1")
    assert get_params(h, proc, "method", "use_sim_time", "thruster_names") == {
        "method": "qp", "use_sim_time": False, "thruster_names": HEAVY_NAMES}
    wait_answer(h, "/controller/wrench", "/rov1/thrust_command", len(HEAVY_NAMES))


def test_launch_file_vehicle_path_name_and_sim_time(h, start, tmp_path):
    """vehicle:=<path> node_name:=alloc use_sim_time:=true, no namespace, no method: the path's
    thrusters and method, the `/**` temporary file, the default `wrench` topic."""
    ukwial = SHARE / "params" / "ukwial.yaml"
    [node] = launch_shim.evaluate(LAUNCH_FILE, {"vehicle": str(ukwial), "node_name": "alloc",
                                                "use_sim_time": "true", "log_level": "warn"}, SHARE)
    argv = launch_shim.render(node, rh.allocator_bin(), tmp_dir=tmp_path)
    assert "__ns:=" not in " ".join(argv) and "-p" not in argv
    assert ["--params-file", str(ukwial)] == argv[argv.index("--params-file"):][:2]
    proc = start(argv, "alloc", "/")
    want_method = rh.load_params_yaml(ukwial)["method"]
    assert get_params(h, proc, "method", "use_sim_time", "thruster_names") == {
        "method": want_method, "use_sim_time": True, "thruster_names": rh.UKWIAL_NAMES}
    wait_answer(h, "/wrench", "/thrust_command", len(rh.UKWIAL_NAMES))


def test_launch_file_empty_node_name_and_unknown_vehicle(tmp_path):
    [node] = launch_shim.evaluate(LAUNCH_FILE, {"node_name": "", "vehicle": "bluerov2"}, SHARE)
    argv = launch_shim.render(node, "exe", tmp_dir=tmp_path)
    assert "__node:=" not in " ".join(argv)
    assert argv[argv.index("--params-file") + 1] == str(SHARE / "params" / "bluerov2.yaml")
    with pytest.raises(RuntimeError, match=r"vehicle:=nautilus: .*shipped vehicles: bluerov2, bluerov2_heavy, bluerov2_heavy_urdf, ukwial"):
        launch_shim.evaluate(LAUNCH_FILE, {"vehicle": "nautilus"}, SHARE)
    with pytest.raises(RuntimeError, match="use_sim_time"):
        launch_shim.evaluate(LAUNCH_FILE, {"use_sim_time": "maybe"}, SHARE)


def _overrides(node):
    flat = {}
    for p in node.parameters:
        if isinstance(p, dict):
            flat.update(p)
    return flat


def test_launch_file_passes_the_robot_description_choice(tmp_path):
    """urdf_file:= and use_robot_description:= override the params file's geometry source:
    each names its source and clears the other; both at once is refused."""
    urdf = tmp_path / "x.urdf"
    [node] = launch_shim.evaluate(LAUNCH_FILE, {"urdf_file": str(urdf)}, SHARE)
    assert _overrides(node) == {"use_sim_time": False, "urdf_file": str(urdf), "use_robot_description": False}
    [node] = launch_shim.evaluate(LAUNCH_FILE, {"use_robot_description": "true"}, SHARE)
    assert _overrides(node) == {"use_sim_time": False, "use_robot_description": True, "urdf_file": ""}
    [node] = launch_shim.evaluate(LAUNCH_FILE, {}, SHARE)
    assert _overrides(node) == {"use_sim_time": False}
    with pytest.raises(RuntimeError, match="two geometry sources"):
        launch_shim.evaluate(LAUNCH_FILE, {"urdf_file": str(urdf), "use_robot_description": "true"}, SHARE)


def test_launch_file_urdf_vehicle_and_urdf_file(h, start, tmp_path):
    """vehicle:=bluerov2_heavy_urdf urdf_file:=<share>/urdf/bluerov2_heavy.urdf: the node takes
    its eight thrusters from the URDF and answers wrenches."""
    urdf = SHARE / "urdf" / "bluerov2_heavy.urdf"
    [node] = launch_shim.evaluate(LAUNCH_FILE, {"vehicle": "bluerov2_heavy_urdf", "namespace": "rov3",
                                                "urdf_file": str(urdf)}, SHARE)
    argv = launch_shim.render(node, rh.allocator_bin(), tmp_dir=tmp_path)
    proc = start(argv, "thrust_allocator", "/rov3")
    got = get_params(h, proc, "urdf_file", "use_robot_description")
    assert got == {"urdf_file": str(urdf), "use_robot_description": False}, got
    wait_answer(h, "/rov3/wrench", "/rov3/thrust_command", len(HEAVY_NAMES))


def test_launch_file_use_robot_description_overrides_the_params_files_urdf(h, start, tmp_path):
    """vehicle:=bluerov2_heavy_urdf (whose params file names a URDF) use_robot_description:=true:
    the node starts and waits for robot_description instead of reading the file."""
    [node] = launch_shim.evaluate(LAUNCH_FILE, {"vehicle": "bluerov2_heavy_urdf", "namespace": "rov4",
                                                "use_robot_description": "true"}, SHARE)
    argv = launch_shim.render(node, rh.allocator_bin(), tmp_dir=tmp_path)
    proc = start(argv, "thrust_allocator", "/rov4")
    got = get_params(h, proc, "urdf_file", "use_robot_description")
    assert got == {"urdf_file": "", "use_robot_description": True}, got
    assert "waiting for robot_description" in proc.log_tail(200), proc.describe()


# ------------------------------------------------------------------- the second SIGINT
@pytest.mark.parametrize("gap_s", [0.0, 0.05])
def test_repeated_sigint_still_exits_zero_after_zero_thrust(h, domain_id, node_log_dir, gap_s):
    """Ctrl-C under `ros2 launch` reaches the node twice (from the terminal's process group
    and from launch): the zero command still goes out and the exit code is 0."""
    ns = f"/sigint{int(gap_s * 1000)}"
    argv = [rh.allocator_bin(), "--ros-args", "--params-file", rh.params_file(), "-r", f"__ns:={ns}",
            "-p", "wrench_timeout:=30.0"]
    proc = rh.AllocatorProcess(node_log_dir, domain_id, namespace=ns)
    proc.args = [str(a) for a in argv]
    proc.start()
    try:
        h.current_node = proc
        h.wait_node_in_graph(proc)
        tc = h.record(ThrustCommand, proc.topic("thrust_command"))
        ws = h.streamer(proc.topic("wrench"), **rh.PAPER_WRENCH).start()
        rh.wait_thrust(h, tc, ws, rh.PAPER_THRUST)
        ws.stop()
        signalled = time.monotonic()
        proc.proc.send_signal(signal.SIGINT)
        if gap_s:
            time.sleep(gap_s)
        proc.proc.send_signal(signal.SIGINT)
        h.current_node = None  # it is meant to exit now
        zero = h.spin_until(lambda: next((m for m in tc.since(signalled) if all(f == 0.0 for f in m.thrust)), None),
                            5.0, "no zero ThrustCommand after two SIGINTs", proc=None)
        assert len(zero.thrust) == len(rh.UKWIAL_NAMES)
        code = proc.proc.wait(5.0)
        assert code == 0, f"exit code {code} after two SIGINTs\n{proc.describe()}"
        assert "shutting down" in proc.log_tail(200), proc.describe()
    finally:
        h.current_node = None
        proc.stop()
