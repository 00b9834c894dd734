"""The parameter-service calls that `ros2 param list/dump/describe/get` make, for all
parameters of a node at once, and the size of each reply.

Used in-process by test_param_services_link.py, and as a program (a client process of
its own, so that it can have its own Fast DDS settings, e.g. a profile in
FASTDDS_DEFAULT_PROFILES_FILE or, on Fast DDS 2.x, FASTRTPS_DEFAULT_PROFILES_FILE):

    python tests/ros2/param_calls.py /ns/thrust_allocator PARAMS_YAML TIMEOUT_S

prints one JSON object {call: {"size": bytes, "answered": bool}}.

Every call of all parameters gets a client of its own: the node's reply writers are
reliable, so one reply that never arrives blocks every later reply to the same client.
The names of all parameters are gathered with small calls first (top level, then one
prefix per thruster, curve and `dof_priority`), so that the expected size of each large
reply is known even when the reply itself never arrives.
"""

from __future__ import annotations

import json
import sys
import time

from rclpy.serialization import serialize_message
from rcl_interfaces.srv import (DescribeParameters, GetParameters, GetParameterTypes,
                                ListParameters)

ALL_CALLS = ("list", "describe", "get", "get_types")


class ParamCalls:
    def __init__(self, node, executor, fqn: str, yaml_params: dict, timeout: float = 5.0):
        self.node, self.executor, self.fqn = node, executor, fqn
        self.yaml_params = yaml_params
        self.timeout = timeout
        self._small_clients = {}

    # ------------------------------------------------------------------ plumbing
    def _call(self, srv_type, service: str, req, timeout: float, client=None):
        """The response, or None if none came within `timeout` (after the service is ready)."""
        own = client is None
        cli = client or self.node.create_client(srv_type, f"{self.fqn}/{service}")
        try:
            end = time.monotonic() + max(timeout, 15.0)
            while not cli.service_is_ready():
                if time.monotonic() > end:
                    raise AssertionError(f"service {self.fqn}/{service} never became available")
                self.executor.spin_once(timeout_sec=0.02)
            fut = cli.call_async(req)
            end = time.monotonic() + timeout
            while not fut.done() and time.monotonic() < end:
                self.executor.spin_once(timeout_sec=0.02)
            return fut.result() if fut.done() else None
        finally:
            if own:
                self.node.destroy_client(cli)

    def small(self, srv_type, service: str, req):
        """A call whose reply fits one datagram: it must be answered. One client per
        service serves all of them (no small reply is lost, so none blocks the next)."""
        if service not in self._small_clients:
            self._small_clients[service] = self.node.create_client(srv_type, f"{self.fqn}/{service}")
        res = self._call(srv_type, service, req, self.timeout, self._small_clients[service])
        if res is None:
            raise AssertionError(f"{self.fqn}/{service} did not answer a small request "
                                 f"(reply of {reply_size_hint(req)}) within {self.timeout:g} s")
        return res

    def close(self):
        for cli in self._small_clients.values():
            self.node.destroy_client(cli)
        self._small_clients.clear()

    # ------------------------------------------------------------- all the names
    def names_by_small_calls(self) -> list:
        """Every parameter name of the node, from replies that each fit one datagram."""
        def listed(prefixes, depth):
            req = ListParameters.Request()
            req.prefixes, req.depth = list(prefixes), depth
            return list(self.small(ListParameters, "list_parameters", req).result.names)

        # Depth 2: the top level and one level below it (dof_priority.*, urdf.*,
        # thruster_defaults.*); each thruster's and curve's block on its own.
        names = set(listed([], 2))
        req = GetParameters.Request()
        req.names = ["thruster_names"]
        thrusters = list(self.small(GetParameters, "get_parameters", req).values[0].string_array_value)
        groups = [f"thrusters.{t}" for t in thrusters]
        groups += sorted({f"curves.{k.split('.')[1]}" for k in self.yaml_params
                          if k.startswith("curves.")})
        for g in groups:
            names.update(listed([g], 0))
        return sorted(names)

    # -------------------------------------------- the replies for all parameters
    def expected_replies(self, names: list) -> dict:
        """{call: (service type, service, request, the expected response)} for all `names`,
        the expected response assembled from one small call per name."""
        got, desc, types = [], [], []
        for n in names:
            r = GetParameters.Request()
            r.names = [n]
            got += list(self.small(GetParameters, "get_parameters", r).values)
            r = DescribeParameters.Request()
            r.names = [n]
            desc += list(self.small(DescribeParameters, "describe_parameters", r).descriptors)
            r = GetParameterTypes.Request()
            r.names = [n]
            types += list(self.small(GetParameterTypes, "get_parameter_types", r).types)
        out = {}
        lr = ListParameters.Response()
        lr.result.names = list(names)
        prefixes = []
        for n in names:  # as the node answers: each name's prefix once, in name order
            if "." in n and n.rsplit(".", 1)[0] not in prefixes:
                prefixes.append(n.rsplit(".", 1)[0])
        lr.result.prefixes = prefixes
        out["list"] = (ListParameters, "list_parameters", ListParameters.Request(), lr)
        req = DescribeParameters.Request()
        req.names = list(names)
        out["describe"] = (DescribeParameters, "describe_parameters", req,
                           DescribeParameters.Response(descriptors=desc))
        req = GetParameters.Request()
        req.names = list(names)
        out["get"] = (GetParameters, "get_parameters", req, GetParameters.Response(values=got))
        req = GetParameterTypes.Request()
        req.names = list(names)
        out["get_types"] = (GetParameterTypes, "get_parameter_types", req,
                            GetParameterTypes.Response(types=types))
        return out

    def call_all(self, expected: dict, timeout: float) -> dict:
        """{call: {"size", "answered", "matches"}}: each call of all parameters, on a client
        of its own, and whether its answer equals the one assembled from small calls."""
        out = {}
        for call, (srv_type, service, req, want) in expected.items():
            res = self._call(srv_type, service, req, timeout)
            out[call] = {
                "size": len(serialize_message(want)),
                "answered": res is not None,
                "matches": res is not None and same_answer(call, res, want),
            }
        return out


def same_answer(call: str, res, want) -> bool:
    if call == "list":
        return sorted(res.result.names) == sorted(want.result.names)
    if call == "describe":
        return [d.name for d in res.descriptors] == [d.name for d in want.descriptors]
    if call == "get":
        return [v.type for v in res.values] == [v.type for v in want.values]
    return list(res.types) == list(want.types)


def reply_size_hint(req) -> str:
    return f"request {len(serialize_message(req))} bytes"


def main(argv) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    import ros_harness as rh

    fqn, yaml_path, timeout = argv[1], argv[2], float(argv[3])
    rclpy.init()
    node = rclpy.create_node("rov_param_calls")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    try:
        pc = ParamCalls(node, ex, fqn, rh.load_params_yaml(rh.Path(yaml_path)), timeout)
        names = pc.names_by_small_calls()
        result = pc.call_all(pc.expected_replies(names), timeout)
        result["names"] = len(names)
        print(json.dumps(result))
        pc.close()
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
