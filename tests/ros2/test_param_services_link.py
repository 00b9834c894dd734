"""Parameter services of every shipped vehicle (and a 16-thruster test vehicle) from a
Fast DDS client (rclpy), calling them the way `ros2 param list/dump/describe` and
`ros2 param get` of many names do: list, describe, get and get_types of all parameters.

Loopback tier: every reply arrives.

Two-host tier (tests/ros2/twohost.sh, a 1500-byte-MTU link): this asserts TODAY's
behaviour with RustDDS 0.15.1 explicitly (docs/rustdds-datafrag-inline-qos.md):

* every reply that fits one datagram (at most rh.largest_unfragmented_reply(1500) =
  1372 bytes serialized) arrives, and equals the one assembled from one-name calls;
* every larger reply is sent fragmented, malformed, and never arrives; and a lost reply
  blocks every later reply to the same client.

The day a fixed RustDDS lands, the second point fails with a message saying so: then
drop the known-limitation branch here and in tests/node_e2e.rs, and the warning in docs/ros2.md and README.md.

The single-host setting (the node and the client on one host that has a 1500-MTU
interface besides loopback: topside of the two-host tier) is tested as well: the default
Fast DDS settings and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST lose the large replies; the
shipped Fast DDS profile docs/fastdds-localhost.xml, loaded through the variable that the
Fast DDS version in use reads, gets every reply, with and without LOCALHOST. On Fast DDS 2.x
(Jazzy) the profile in FASTDDS_DEFAULT_PROFILES_FILE, the Fast DDS 3 name, is not loaded.
"""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

import param_calls as pc
import ros_harness as rh

VEHICLES = [rh.REPO / "params/bluerov2.yaml", rh.REPO / "params/bluerov2_heavy.yaml",
            rh.REPO / "params/ukwial.yaml", rh.REPO / "tests/data/sixteen_thrusters.yaml"]
PROFILE = rh.REPO / "docs/fastdds-localhost.xml"
# How long a large reply is given before it counts as lost. On the test link a reply that
# can arrive does so within milliseconds (the small calls before it prove the path).
LOST_AFTER = 4.0
# Replies within this many bytes of the limit are not classified (CDR padding, rounding).
MARGIN = 16

KNOWN = ("RustDDS 0.15.1 writes a fragmented sample with inline QoS malformed "
         "(docs/rustdds-datafrag-inline-qos.md)")
FIXED = ("a reply larger than one datagram ARRIVED across the 1500-MTU link: RustDDS's DATA_FRAG "
         "bug looks fixed. Update this test, tests/node_e2e.rs's two-host branch, and docs/ros2.md's "
         "'Parameter services across a network' and README.md's 'Known limitations'")


def expect(results: dict, limit: int, where: str):
    """Assert today's outcome of each call of all parameters for replies of this limit."""
    for call, r in results.items():
        size = r["size"]
        if size <= limit - MARGIN:
            assert r["answered"], f"{where}: {call} of all parameters ({size} bytes, fits one " \
                                  f"datagram of limit {limit}) was not answered"
            assert r["matches"], f"{where}: {call} of all parameters answered differently from " \
                                 f"the one-name calls"
        elif size > limit + MARGIN:
            assert not r["answered"], f"{where}: {call} of all parameters ({size} bytes > {limit}): {FIXED}"


@pytest.fixture(params=VEHICLES, ids=lambda p: p.stem)
def vehicle(request, launcher, _harness):
    path = request.param
    proc = launcher(namespace=f"/link_{path.stem}", params=path)
    _harness.current_node = proc
    yield proc
    _harness.current_node = None
    launcher.stop(proc)


def test_parameter_services_of_all_parameters(h, vehicle):
    calls = pc.ParamCalls(h.node, h.executor, vehicle.fqn, rh.load_params_yaml(vehicle.params))
    try:
        names = calls.names_by_small_calls()
        expected = calls.expected_replies(names)
        results = calls.call_all(expected, LOST_AFTER if rh.tier() == "twohost" else 10.0)
    finally:
        calls.close()
    sizes = {c: r["size"] for c, r in results.items()}
    print(f"{vehicle.params.name}: {len(names)} parameters; reply sizes {sizes}")
    yaml_names = {n for n in rh.load_params_yaml(vehicle.params)}
    assert yaml_names <= set(names), f"names missing from the small listings: {sorted(yaml_names - set(names))}"
    limit = rh.largest_unfragmented_reply(rh.link_mtu())
    if rh.tier() == "loopback":
        for call, r in results.items():
            assert r["answered"] and r["matches"], f"{call} of all parameters ({r['size']} bytes) " \
                                                   f"failed on loopback: {r}"
    else:
        expect(results, limit, f"two-host {vehicle.params.name}")
    check_lost_reply_warning(vehicle, results, limit)


WARNING = "reply exceeds"
SERVICE = {"list": "list_parameters", "describe": "describe_parameters", "get": "get_parameters",
           "get_types": "get_parameter_types"}


def warnings_in_log(proc) -> list:
    return [line for line in proc.log_path.read_text(errors="replace").splitlines()
            if "[WARN]" in line and WARNING in line]


def check_lost_reply_warning(proc, results: dict, limit: int):
    """The node warns exactly once (per process) when a reply will be fragmented, naming the
    service, the size, the limit and docs/ros2.md; never when every reply fits (loopback)."""
    too_big = {SERVICE[c]: r["size"] for c, r in results.items() if r["size"] > limit}
    if not too_big:
        time.sleep(0.5)
        found = warnings_in_log(proc)
        assert not found, f"the node warned of a lost reply although every reply fits {limit} bytes: {found}"
        return
    deadline = time.monotonic() + 5.0
    while not warnings_in_log(proc) and time.monotonic() < deadline:
        time.sleep(0.1)
    found = warnings_in_log(proc)
    assert len(found) == 1, f"expected one lost-reply warning ({too_big} exceed {limit} bytes), got " \
                            f"{len(found)}:\n{proc.describe()}"
    line = found[0]
    named = [(c, sz) for c, sz in too_big.items() if f"{c}: this {sz}-byte reply" in line]
    assert named, f"the warning names none of {too_big} with its size: {line}"
    service, size = named[0]
    assert f"exceeds {limit} bytes" in line and "Parameter services across a network" in line, line
    print(f"warned once, for {service} ({size} bytes): {line}")


needs_twohost = pytest.mark.skipif(rh.tier() != "twohost",
                                   reason="the two-host tier's topside is the single host with a 1500-MTU interface")


@needs_twohost
def test_a_lost_reply_blocks_later_replies_to_the_same_client(h, launcher):
    proc = launcher(namespace="/link_block", params=rh.REPO / "tests/data/sixteen_thrusters.yaml")
    from rcl_interfaces.srv import ListParameters

    cli = h.client(ListParameters, f"{proc.fqn}/list_parameters")
    calls = pc.ParamCalls(h.node, h.executor, proc.fqn, {})
    big = calls._call(ListParameters, "list_parameters", ListParameters.Request(), LOST_AFTER, cli)
    assert big is None, f"list of all 16-thruster parameters: {FIXED}"
    small = ListParameters.Request()
    small.prefixes, small.depth = ["dof_priority"], 0
    after = calls._call(ListParameters, "list_parameters", small, LOST_AFTER, cli)
    assert after is None, ("a small reply on the client whose large reply was lost arrived: the "
                           "reliable reply writer no longer stalls on the lost sample (" + KNOWN + ")")
    fresh = calls._call(ListParameters, "list_parameters", small, 10.0)
    assert fresh is not None, "the same small request on a fresh client was not answered"
    launcher.stop(proc)


def client_process(fqn: str, params: Path, env_extra: dict) -> dict:
    env = dict(os.environ)
    env.update(env_extra)
    r = subprocess.run([sys.executable, str(Path(__file__).with_name("param_calls.py")), fqn, str(params),
                        str(LOST_AFTER)], env=env, capture_output=True, text=True, timeout=150,
                       cwd=str(Path(__file__).parent))
    assert r.returncode == 0, f"param_calls.py failed ({r.returncode}):\n{r.stdout}\n{r.stderr}"
    return json.loads(r.stdout.strip().splitlines()[-1])


# The variable Fast DDS reads the profile from: FASTDDS_DEFAULT_PROFILES_FILE from Fast DDS 3
# (Kilted) on, FASTRTPS_DEFAULT_PROFILES_FILE in 2.x (Jazzy, Humble), whose library does not
# know the newer name (`strings libfastrtps.so.2.14.5` has only FASTRTPS_DEFAULT_PROFILES_FILE).
PROFILE_VARIABLE = {3: "FASTDDS_DEFAULT_PROFILES_FILE", 2: "FASTRTPS_DEFAULT_PROFILES_FILE"}
CLIENTS = ["default", "localhost_range", "profile", "profile_localhost_range", "profile_in_fastdds3_variable"]


@needs_twohost
@pytest.mark.parametrize("client", CLIENTS)
def test_single_host(launcher, domain_id, client):
    """The node and the client on one host with a 1500-MTU interface (no vehicle)."""
    major = rh.fastdds_major()
    if client == "profile_in_fastdds3_variable" and major >= 3:
        pytest.skip("Fast DDS 3 reads FASTDDS_DEFAULT_PROFILES_FILE: that is the `profile` case here")
    params = rh.REPO / "params/ukwial.yaml"
    proc = launcher(namespace=f"/onehost_{client}", params=params, on_vehicle=False)
    env = {"ROS_DOMAIN_ID": str(domain_id)}
    if client.endswith("localhost_range"):
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if client.startswith("profile"):
        assert PROFILE.is_file(), f"{PROFILE} missing"
        var = PROFILE_VARIABLE[3] if client == "profile_in_fastdds3_variable" else PROFILE_VARIABLE[major]
        env[var] = str(PROFILE)
    try:
        results = client_process(proc.fqn, params, env)
    finally:
        launcher.stop(proc)
    print(f"single host, Fast DDS {major}, client {client} ({env}): {results}")
    names = results.pop("names")
    assert names > 30
    if client in ("profile", "profile_localhost_range"):
        for call, r in results.items():
            assert r["answered"] and r["matches"], f"with {PROFILE.name} in {var} (Fast DDS {major}, " \
                                                   f"{env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'no discovery range')}): " \
                                                   f"{call} of all parameters ({r['size']} bytes) was not answered: {results}"
    else:
        # Fast DDS advertises the 1500-MTU interface's address even with LOCALHOST, so the
        # node sends its replies to it in datagrams of that MTU: the large ones are lost.
        # Fast DDS 2.x does not read FASTDDS_DEFAULT_PROFILES_FILE, so the same happens with
        # the profile named there: why docs/ros2.md names the variable per version.
        expect(results, rh.largest_unfragmented_reply(rh.link_mtu()), f"single host, {client}")
        assert any(not r["answered"] for r in results.values()), \
            f"single host with client {client} (Fast DDS {major}): every reply arrived: " + \
            ("Fast DDS 2 now reads FASTDDS_DEFAULT_PROFILES_FILE: update docs/ros2.md and "
             "docs/fastdds-localhost.xml" if client == "profile_in_fastdds3_variable" else FIXED)
