"""Fresh clients' first replies come without the 3 s repair: each round a fresh client calls
list, get and describe, each through its own client, as `ros2 param dump` and rqt_reconfigure
do (first_replies.py). Before src/ros/late_writers.rs, a fresh rclpy client's first request was
dropped by RustDDS in most rounds and repaired only at Fast DDS's next periodic heartbeat, so
its reply took 3.0 s (25 of 25 rounds over 250 ms). The bound below, 1.5 s, is half that
heartbeat period: a reply under it came without the periodic repair, whatever the machine's
load. The figures themselves are measured by first_replies.py (README, docs/ros2.md)."""

import first_replies as fr
import ros_harness as rh

ROUNDS = 8
# Half of rmw_fastrtps's heartbeat period (3 s): a reply that needed the periodic repair
# cannot come sooner.
WITHOUT_PERIODIC_REPAIR = 1.5


def list_prefix():
    """Across the two-host link the node's reply to a full list is lost (RustDDS's fragmented
    replies, docs/ros2.md Known limitations, tested in test_param_services_link.py): list a
    prefix whose reply fits one datagram there."""
    return "dof_priority" if rh.tier() == "twohost" else None


def check(per):
    for name, samples in per.items():
        lost = [i for i, s in enumerate(samples) if s is None]
        assert not lost, f"first {name} reply lost (> {fr.TIMEOUT} s) in rounds {lost}: {samples}"
        late = [(i, round(s, 3)) for i, s in enumerate(samples) if s >= WITHOUT_PERIODIC_REPAIR]
        assert not late, f"first {name} reply took a heartbeat repair (round, s): {late}"


def test_a_fresh_fast_dds_clients_first_replies_need_no_heartbeat_repair(allocator, ros_context):
    check(fr.rclpy_rounds(allocator.fqn, ROUNDS, ros_context, list_prefix()))


def test_a_fresh_cyclone_clients_first_replies_come_too(allocator, domain_id):
    check(fr.cyclone_rounds(allocator.fqn, ROUNDS, domain_id, list_prefix()))
