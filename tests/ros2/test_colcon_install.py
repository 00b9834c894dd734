"""The colcon install tree of rov_thrust_allocator (built by tests/colcon/run.sh, which sets
ROV_COLCON_WS and sources install/setup.bash; skipped otherwise).

What `ros2 pkg prefix`, `ros2 run` and `ros2 launch` rely on, checked without them (the ros2
command line is not on PyPI): the ament index, `<prefix>/lib/<package>/<executable>`,
`<prefix>/share/<package>/...`; then the installed executable, started as the README's
`ros2 run` line starts it, comes up over DDS; and the source tree stays clean.
"""

import hashlib
import os
import subprocess
from pathlib import Path

import pytest
from rov_thrust_allocator_msgs.msg import ThrustCommand

import ros_harness as rh

WS = os.environ.get("ROV_COLCON_WS")
pytestmark = pytest.mark.skipif(not WS, reason="needs the colcon workspace of tests/colcon/run.sh")

PKG, MSGS, EXE = "rov_thrust_allocator", "rov_thrust_allocator_msgs", "thrust_allocator"


def prefix(pkg):
    """`ros2 pkg prefix PKG`: ament_index_python over AMENT_PREFIX_PATH (from setup.bash)."""
    from ament_index_python.packages import get_package_prefix

    return Path(get_package_prefix(pkg))


def test_both_packages_are_in_the_ament_index_of_the_workspace():
    install = Path(WS).resolve() / "install"
    for pkg in (PKG, MSGS):
        p = prefix(pkg)
        assert p.resolve().is_relative_to(install), f"{pkg} found at {p}, not in {install}"
        marker = p / "share" / "ament_index" / "resource_index" / "packages" / pkg
        assert marker.is_file(), f"no ament index marker {marker}"
    assert (prefix(MSGS) / "share/ament_index/resource_index/rosidl_interfaces" / MSGS).is_file()


def test_executable_where_ros2_run_looks():
    # ros2run.api.get_executable_path: <prefix>/lib/<package>/<executable>, executable file
    exe = prefix(PKG) / "lib" / PKG / EXE
    assert exe.is_file() and os.access(exe, os.X_OK), f"{exe} missing or not executable"


def test_share_has_package_xml_launch_params_urdf():
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory(PKG))  # ros2 pkg prefix --share
    assert share == prefix(PKG) / "share" / PKG
    xml = (share / "package.xml").read_text()
    assert f"<name>{PKG}</name>" in xml and "<build_type>ament_cargo</build_type>" in xml
    assert (share / "launch" / "thrust_allocator.launch.py").is_file()
    assert sorted(p.name for p in (share / "params").glob("*.yaml")) == \
        ["bluerov2.yaml", "bluerov2_heavy.yaml", "bluerov2_heavy_urdf.yaml", "ukwial.yaml"]
    assert (share / "urdf").is_dir()
    # bluerov2_heavy_urdf.yaml names ../urdf/bluerov2_heavy.urdf, relative to itself.
    # The BlueROV2 files name ../data/t200/*.csv (the T200's measured tables), relative too.
    for f in ("params/bluerov2_heavy.yaml", "params/bluerov2_heavy_urdf.yaml",
              "urdf/bluerov2_heavy.urdf", "launch/thrust_allocator.launch.py",
              "data/t200/t200_10V.csv", "data/t200/t200_16V.csv", "data/t200/t200_20V.csv",
              "data/t200/README.md"):
        assert (share / f).read_bytes() == (rh.REPO / f).read_bytes(), f"installed {f} differs from the source"


def test_installed_node_comes_up_as_ros2_run_starts_it(h, domain_id, node_log_dir):
    """ros2 run rov_thrust_allocator thrust_allocator --ros-args --params-file
    $(ros2 pkg prefix --share rov_thrust_allocator)/params/bluerov2_heavy.yaml"""
    share = prefix(PKG) / "share" / PKG
    params = share / "params" / "bluerov2_heavy.yaml"
    proc = rh.AllocatorProcess(node_log_dir, domain_id, params=params)
    proc.args = [str(prefix(PKG) / "lib" / PKG / EXE), "--ros-args", "--params-file", str(params)]
    proc.start()
    try:
        h.current_node = proc
        h.wait_node_in_graph(proc)  # /thrust_allocator
        names = rh.load_params_yaml(params)["thruster_names"]
        tc = h.record(ThrustCommand, "/thrust_command")
        ws = h.streamer("/wrench", rate_hz=20.0, fx=10.0).start()
        cmd = h.spin_until(lambda: next((m for _, m in tc.msgs if rh.stamp_key(m.header) in set(ws.sent)), None),
                           15.0, "no /thrust_command answered a /wrench")
        ws.stop()
        assert list(cmd.name) == names and len(cmd.thrust) == len(names) and rh.all_finite(cmd.thrust)
    finally:
        h.current_node = None
        code = proc.stop()
    assert code == 0, f"exit code {code} after SIGINT\n{proc.describe()}"


def test_source_tree_stays_clean():
    """The build writes its .cargo/ (colcon-ros-cargo) into the workspace, and leaves
    Cargo.lock as it was and no .cargo/, build/, install/ or log/ in the source tree
    (tests/colcon/run.sh recorded the same state before the build)."""
    before = os.environ.get("ROV_COLCON_SOURCE_TREE_BEFORE")
    if not before or not Path(before).is_file():
        pytest.skip("not a git checkout, or no state recorded before the build")
    status = subprocess.run(["git", "-C", str(rh.REPO), "status", "--porcelain", "--ignored", "--",
                             "Cargo.lock", ".cargo", "build", "install", "log"],
                            capture_output=True, text=True, check=True).stdout
    lock = hashlib.sha256((rh.REPO / "Cargo.lock").read_bytes()).hexdigest()
    assert f"{status}{lock}  Cargo.lock\n" == Path(before).read_text(), \
        "the colcon build changed Cargo.lock or left .cargo/, build/, install/ or log/ in the source tree"
    assert (Path(WS) / ".cargo" / "config.toml").is_file()
