"""A Cyclone DDS peer that speaks rmw_cyclonedds_cpp's wire format, from the `cyclonedds`
Python binding (PyPI, bundling the C library): what `ros2 topic pub`, `ros2 topic echo` and
`ros2 param` put on the wire with RMW_IMPLEMENTATION=rmw_cyclonedds_cpp.

The wire format, from ros2/rmw_cyclonedds (rmw_cyclonedds_cpp/src, commit 854b89d5):

* Topic and type names: `rt/<topic>`, `rq/<service>Request`, `rr/<service>Reply`
  (rmw_node.cpp:2441 and 5010-5027, `make_fqtopic`); types `<pkg>::msg::dds_::<Type>_`
  (MessageTypeSupport_impl.hpp:44), `<pkg>::srv::dds_::<Srv>_Request_` and `_Response_`
  (ServiceTypeSupport_impl.hpp:49 and 69).
* Encoding: XCDR1 only (serdata.cpp:707, `allowed_data_representation =
  DDS_DATA_REPRESENTATION_FLAG_XCDR1`), so little-endian plain CDR (encapsulation 0x0001).
* Service header: `cdds_request_header_t {uint64_t guid; int64_t seq;}` (serdata.hpp:73-77),
  written into the CDR stream right before the request or reply (serdata.cpp:130-136, the
  "inject the service invocation header data into the CDR stream" serializer) and read back
  before it (serdata.cpp:370-374, the `prefix` lambda). A client sets `guid` to its request
  writer's instance handle and `seq` to a counter (rmw_node.cpp:4877-4879,
  `rmw_send_request`); a service copies both into the reply (rmw_node.cpp:4809-4820,
  `rmw_send_response`), and a client takes only replies whose `guid` is its own
  (rmw_node.cpp:4639, `srcfilter == wrap.header.guid`, called with `info->client.pub->pubiid`
  at rmw_node.cpp:4662).
* Endpoint user data: `clientid=<id>;` on both endpoints of a client (`serviceid=` on a
  service's; rmw_node.cpp:5062-5064), the id written as dot-separated hex bytes
  (rmw_node.cpp:4596-4605, `csid_to_string`), followed by `typehash=...;`
  (rmw_node.cpp:2247-2257). This peer leaves the type hash out.
* QoS (rmw_node.cpp:2150-2258, `create_readwrite_qos`): keep last `depth`, reliable with an
  infinite max blocking time (or best effort), volatile, automatic liveliness, no autodispose.
  Services and `ros2 topic pub` use reliable, volatile, keep last 10.
"""


import itertools
import os
import time
from dataclasses import dataclass, field

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, int64, sequence, uint8, uint32, uint64
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


# ------------------------------------------------------------------------------- messages
def _ros(pkg: str, kind: str, name: str) -> str:
    return f"{pkg}::{kind}::dds_::{name}_"


@dataclass
class Time(IdlStruct, typename=_ros("builtin_interfaces", "msg", "Time")):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename=_ros("std_msgs", "msg", "Header")):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Vector3(IdlStruct, typename=_ros("geometry_msgs", "msg", "Vector3")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Wrench(IdlStruct, typename=_ros("geometry_msgs", "msg", "Wrench")):
    force: Vector3 = field(default_factory=Vector3)
    torque: Vector3 = field(default_factory=Vector3)


@dataclass
class WrenchStamped(IdlStruct, typename=_ros("geometry_msgs", "msg", "WrenchStamped")):
    header: Header = field(default_factory=Header)
    wrench: Wrench = field(default_factory=Wrench)


@dataclass
class ThrustCommand(IdlStruct, typename=_ros("rov_thrust_allocator_msgs", "msg", "ThrustCommand")):
    header: Header
    name: sequence[str]
    thrust: sequence[float64]
    command: sequence[float64]
    command_unit: sequence[str]
    saturated: sequence[bool]


@dataclass
class AllocationStatus(IdlStruct, typename=_ros("rov_thrust_allocator_msgs", "msg", "AllocationStatus")):
    header: Header
    method: str
    method_used: str
    desired: Wrench
    achieved: Wrench
    unallocated: Wrench
    name: sequence[str]
    saturated: sequence[bool]
    enabled: sequence[bool]
    status: uint8
    status_text: str
    solve_time_us: float64
    iterations: uint32
    rejected_count: uint64
    skipped_count: uint64
    stale_count: uint64
    uncontrollable_dofs: sequence[str]
    config_generation: uint64
    supply_voltage: float64
    current: sequence[float64]
    total_current: float64
    max_current: float64
    min_thrust: sequence[float64]
    max_thrust: sequence[float64]


@dataclass
class KeyValue(IdlStruct, typename=_ros("diagnostic_msgs", "msg", "KeyValue")):
    key: str
    value: str


@dataclass
class DiagnosticStatus(IdlStruct, typename=_ros("diagnostic_msgs", "msg", "DiagnosticStatus")):
    level: uint8
    name: str
    message: str
    hardware_id: str
    values: sequence[KeyValue]


@dataclass
class DiagnosticArray(IdlStruct, typename=_ros("diagnostic_msgs", "msg", "DiagnosticArray")):
    header: Header
    status: sequence[DiagnosticStatus]


# rcl_interfaces/msg
PARAMETER_NOT_SET, PARAMETER_BOOL, PARAMETER_INTEGER, PARAMETER_DOUBLE, PARAMETER_STRING = 0, 1, 2, 3, 4
PARAMETER_STRING_ARRAY = 9


@dataclass
class ParameterValue(IdlStruct, typename=_ros("rcl_interfaces", "msg", "ParameterValue")):
    type: uint8 = PARAMETER_NOT_SET
    bool_value: bool = False
    integer_value: int64 = 0
    double_value: float64 = 0.0
    string_value: str = ""
    byte_array_value: sequence[uint8] = field(default_factory=list)
    bool_array_value: sequence[bool] = field(default_factory=list)
    integer_array_value: sequence[int64] = field(default_factory=list)
    double_array_value: sequence[float64] = field(default_factory=list)
    string_array_value: sequence[str] = field(default_factory=list)


@dataclass
class Parameter(IdlStruct, typename=_ros("rcl_interfaces", "msg", "Parameter")):
    name: str
    value: ParameterValue


@dataclass
class SetParametersResult(IdlStruct, typename=_ros("rcl_interfaces", "msg", "SetParametersResult")):
    successful: bool
    reason: str


@dataclass
class ListParametersResult(IdlStruct, typename=_ros("rcl_interfaces", "msg", "ListParametersResult")):
    names: sequence[str]
    prefixes: sequence[str]


@dataclass
class FloatingPointRange(IdlStruct, typename=_ros("rcl_interfaces", "msg", "FloatingPointRange")):
    from_value: float64
    to_value: float64
    step: float64


@dataclass
class IntegerRange(IdlStruct, typename=_ros("rcl_interfaces", "msg", "IntegerRange")):
    from_value: int64
    to_value: int64
    step: uint64


@dataclass
class ParameterDescriptor(IdlStruct, typename=_ros("rcl_interfaces", "msg", "ParameterDescriptor")):
    name: str
    type: uint8
    description: str
    additional_constraints: str
    read_only: bool
    dynamic_typing: bool
    floating_point_range: sequence[FloatingPointRange, 1]
    integer_range: sequence[IntegerRange, 1]


# The service types as rmw_cyclonedds_cpp puts them on the wire: the header's two fields
# first (serdata.hpp:73-77), then the request's or reply's own fields, in one CDR stream.
def _srv(name: str, suffix: str) -> str:
    return f"rcl_interfaces::srv::dds_::{name}_{suffix}_"


@dataclass
class GetParametersRequest(IdlStruct, typename=_srv("GetParameters", "Request")):
    guid: uint64
    seq: int64
    names: sequence[str]


@dataclass
class GetParametersReply(IdlStruct, typename=_srv("GetParameters", "Response")):
    guid: uint64
    seq: int64
    values: sequence[ParameterValue]


@dataclass
class GetParameterTypesRequest(IdlStruct, typename=_srv("GetParameterTypes", "Request")):
    guid: uint64
    seq: int64
    names: sequence[str]


@dataclass
class GetParameterTypesReply(IdlStruct, typename=_srv("GetParameterTypes", "Response")):
    guid: uint64
    seq: int64
    types: sequence[uint8]


@dataclass
class SetParametersRequest(IdlStruct, typename=_srv("SetParameters", "Request")):
    guid: uint64
    seq: int64
    parameters: sequence[Parameter]


@dataclass
class SetParametersReply(IdlStruct, typename=_srv("SetParameters", "Response")):
    guid: uint64
    seq: int64
    results: sequence[SetParametersResult]


@dataclass
class ListParametersRequest(IdlStruct, typename=_srv("ListParameters", "Request")):
    guid: uint64
    seq: int64
    prefixes: sequence[str]
    depth: uint64


@dataclass
class ListParametersReply(IdlStruct, typename=_srv("ListParameters", "Response")):
    guid: uint64
    seq: int64
    result: ListParametersResult


@dataclass
class DescribeParametersRequest(IdlStruct, typename=_srv("DescribeParameters", "Request")):
    guid: uint64
    seq: int64
    names: sequence[str]


@dataclass
class DescribeParametersReply(IdlStruct, typename=_srv("DescribeParameters", "Response")):
    guid: uint64
    seq: int64
    descriptors: sequence[ParameterDescriptor]


@dataclass
class HeaderOnly(IdlStruct, typename=_srv("GetParameters", "Request")):
    """A request that is the header and nothing else: decodes in neither form."""
    guid: uint64
    seq: int64


SERVICES = {
    "get_parameters": (GetParametersRequest, GetParametersReply),
    "get_parameter_types": (GetParameterTypesRequest, GetParameterTypesReply),
    "set_parameters": (SetParametersRequest, SetParametersReply),
    "list_parameters": (ListParametersRequest, ListParametersReply),
    "describe_parameters": (DescribeParametersRequest, DescribeParametersReply),
}


# ------------------------------------------------------------------------------------ QoS
def ros_qos(depth: int = 10, reliable: bool = True, user_data: bytes = b"") -> Qos:
    """rmw_cyclonedds_cpp's `create_readwrite_qos` for a volatile, keep-last profile."""
    policies = [
        Policy.History.KeepLast(depth),
        Policy.Reliability.Reliable(duration(infinite=True)) if reliable else Policy.Reliability.BestEffort,
        Policy.Durability.Volatile,
        Policy.Liveliness.Automatic(duration(infinite=True)),
        Policy.WriterDataLifecycle(autodispose=False),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    ]
    if user_data:
        policies.append(Policy.Userdata(user_data))
    return Qos(*policies)


def wait(cond, timeout: float, what, poll: float = 0.01):
    """Poll cond() until truthy; return its value, or raise saying what never happened."""
    __tracebackhide__ = True
    end = time.monotonic() + timeout
    while True:
        val = cond()
        if val:
            return val
        if time.monotonic() >= end:
            raise AssertionError(f"timed out after {timeout:g} s: {what() if callable(what) else what}")
        time.sleep(poll)


# --------------------------------------------------------------------------------- peer
class CycloneNode:
    """One Cyclone DDS participant in the test's domain, as an rmw_cyclonedds_cpp node."""

    def __init__(self, domain_id: int):
        self.dp = DomainParticipant(int(domain_id))
        self._csid = itertools.count(1)

    def client_id(self) -> bytes:
        """`clientid=<id>;` as rmw_cyclonedds_cpp makes it (rmw_node.cpp:4928-4947): the
        participant's GUID prefix, then a big-endian counter, as dot-separated hex."""
        prefix = self.dp.guid.bytes[:12]
        x = next(self._csid)
        raw = prefix + x.to_bytes(4, "big")
        return b"clientid=" + ".".join(f"{b:x}" for b in raw).encode() + b";"

    def writer(self, topic: str, msg_type, **qos) -> DataWriter:
        return DataWriter(self.dp, Topic(self.dp, topic, msg_type), qos=ros_qos(**qos))

    def reader(self, topic: str, msg_type, **qos) -> DataReader:
        return DataReader(self.dp, Topic(self.dp, topic, msg_type), qos=ros_qos(**qos))

    def client(self, fqn: str, service: str, **kw) -> "CycloneClient":
        return CycloneClient(self, fqn, service, **kw)


class CycloneClient:
    """A service client as rmw_cyclonedds_cpp makes it: request writer and reply reader with
    the same `clientid=` user data; the header's guid is the request writer's instance
    handle, its seq a counter; a reply is this client's only if its header guid is."""

    def __init__(self, node: CycloneNode, fqn: str, service: str, request_type=None):
        req_t, rep_t = SERVICES[service]
        self.service = service
        self.request_type = request_type or req_t
        ud = node.client_id()
        self.writer = node.writer(f"rq{fqn}/{service}Request", self.request_type, user_data=ud)
        self.reader = node.reader(f"rr{fqn}/{service}Reply", rep_t, user_data=ud)
        self.guid = self.writer.instance_handle & 0xFFFF_FFFF_FFFF_FFFF  # uint64 on the wire
        self.seq = 0
        self.replies = []  # every reply taken: (header guid, header seq, sample)
        self.mine = {}     # seq -> reply, for this client's header guid

    def wait_for_service(self, timeout: float = 10.0):
        """Both of the server's endpoints matched, as `wait_for_service` would have it."""
        wait(lambda: (self.writer.get_publication_matched_status().current_count > 0
                      and self.reader.get_subscription_matched_status().current_count > 0),
             timeout, f"the node's {self.service} server never matched the Cyclone client's "
                      f"request writer and reply reader")

    def send(self, **fields) -> int:
        self.seq += 1
        self.writer.write(self.request_type(guid=self.guid, seq=self.seq, **fields))
        return self.seq

    def poll(self):
        for s in self.reader.take(N=64):
            if not hasattr(s, "guid"):  # invalid sample (a disposal): no data
                continue
            self.replies.append((s.guid, s.seq, s))
            if s.guid == self.guid:
                self.mine.setdefault(s.seq, []).append(s)

    def result(self, seq: int, timeout: float = 5.0, poll: float = 0.01):
        def got():
            self.poll()
            return self.mine.get(seq)
        replies = wait(got, timeout, lambda: f"no reply to {self.service} request seq {seq} with this "
                                             f"client's header guid {self.guid:#x} ({len(self.replies)} "
                                             f"replies taken, headers {[(hex(g), q) for g, q, _ in self.replies[-5:]]})", poll)
        return replies[0]

    def call(self, timeout: float = 5.0, **fields):
        return self.result(self.send(**fields), timeout)


def string_value(s: str) -> ParameterValue:
    return ParameterValue(type=PARAMETER_STRING, string_value=s)


def domain_id() -> int:
    return int(os.environ["ROS_DOMAIN_ID"])
