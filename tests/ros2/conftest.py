"""pytest fixtures: one ROS domain per session, one rclpy client node, and the
Rust node under test (target/release/thrust_allocator or $THRUST_ALLOCATOR_BIN)
launched as a subprocess and stopped with SIGINT."""

import os
import random
import warnings

import pytest

import ros_harness as rh

# One random domain per pytest session, shared by rclpy (read at rclpy.init)
# and the node subprocess. ROV_TEST_DOMAIN_ID pins it (for debugging).
DOMAIN_ID = int(os.environ.get("ROV_TEST_DOMAIN_ID") or random.SystemRandom().randint(1, 200))
os.environ["ROS_DOMAIN_ID"] = str(DOMAIN_ID)


def pytest_configure(config):
    # ROV_ROS_DISTRO picks the venv (tests/ros2/env.sh); the rclpy actually imported must be
    # that distribution's, or every distribution-aware assertion would be made for the wrong one.
    want = os.environ.get("ROV_ROS_DISTRO")
    if want and want != rh.ros_distro():
        raise pytest.UsageError(f"ROV_ROS_DISTRO={want} but the rclpy imported is {rh.ros_versions()['rclpy']} "
                                f"({rh.ros_distro()}) from {os.environ.get('VIRTUAL_ENV')}: "
                                f"unset ROS2_VENV, or run through tests/ros2/run.sh")


def pytest_report_header(config):
    v = rh.ros_versions()
    return [f"ROS 2 {rh.ros_distro()}: rclpy {v['rclpy']}, rmw_fastrtps_cpp {v['rmw_fastrtps_cpp']}, "
            f"Fast DDS {v.get('fastdds', '?')}",
            f"ROS_DOMAIN_ID={DOMAIN_ID} node binary={rh.allocator_bin()} params={rh.params_file()} "
            f"netns={'yes' if os.environ.get('ROV_NETNS') == '1' else 'no (host network)'} tier={rh.tier()}"
            + (f" (node on the vehicle, link MTU {rh.link_mtu()})" if rh.tier() == "twohost" else "")]


@pytest.fixture(scope="session")
def domain_id():
    return DOMAIN_ID


@pytest.fixture(scope="session")
def ros_context():
    if os.environ.get("ROV_NETNS") != "1" and os.environ.get("ROV_ALLOW_HOST_NETWORK") != "1":
        pytest.fail("refusing to run DDS on the host network: run these tests through tests/ros2/run.sh "
                    "(it uses a loopback-only network namespace, or with ROV_TIER=twohost the two-host "
                    "namespaces of tests/ros2/twohost.sh), or tests/ros2/netns.sh pytest ..., "
                    "or set ROV_ALLOW_HOST_NETWORK=1", pytrace=False)
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.shutdown(context=ctx)


@pytest.fixture(scope="session")
def _harness(ros_context):
    import rclpy

    node = rclpy.create_node("rov_test_client", context=ros_context)
    h = rh.Harness(node)
    yield h
    h.executor.shutdown()
    node.destroy_node()


@pytest.fixture
def h(_harness):
    """The session's client node; subscriptions/publishers/clients made in a test
    through it are destroyed when the test ends."""
    yield _harness
    _harness.cleanup()


@pytest.fixture(scope="session")
def node_log_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("node-logs")


@pytest.fixture(scope="session")
def launcher(_harness, domain_id, node_log_dir):
    """launcher(name=None, namespace=None) -> started AllocatorProcess that is in the ROS graph.
    Every process started is stopped (SIGINT) at the latest at session end."""
    started = []

    def launch(name=None, namespace=None, **kw):
        __tracebackhide__ = True
        proc = rh.AllocatorProcess(node_log_dir, domain_id, name=name, namespace=namespace, **kw).start()
        started.append(proc)
        try:
            _harness.wait_node_in_graph(proc)
        except BaseException:
            stop(proc)
            raise
        return proc

    def stop(proc):
        if proc.exit_code is not None or proc.proc is None:
            return
        was_alive = proc.alive()
        code = proc.stop()
        if was_alive and code is None:
            warnings.warn(f"{proc.fqn} did not exit within 5 s of SIGINT and was killed; log {proc.log_path}")
        elif was_alive and code not in (0, -2, 130):
            warnings.warn(f"{proc.fqn} exited with code {code} after SIGINT; log {proc.log_path}")

    launch.stop = stop
    yield launch
    for p in started:
        stop(p)


@pytest.fixture(scope="session")
def params():
    """Flat parameters of the params file the node is started with."""
    return rh.load_params_yaml(rh.params_file())


@pytest.fixture(scope="module")
def allocator(launcher, _harness):
    """The node with default name/namespace, one instance per test module."""
    proc = launcher()
    _harness.current_node = proc
    yield proc
    _harness.current_node = None
    launcher.stop(proc)
