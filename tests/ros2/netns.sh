#!/usr/bin/env bash
# Run a command in a fresh network namespace that has only loopback (with
# multicast enabled on it, for DDS discovery), so ROS 2 / DDS traffic of the
# tests never leaves this machine:  tests/ros2/netns.sh CMD [ARGS...]
#
# Uses `unshare --net` (root) or `unshare --net --map-root-user` (unprivileged
# user namespaces). Already inside such a namespace (ROV_NETNS=1) it just runs
# CMD. If no namespace can be made it refuses, unless ROV_ALLOW_HOST_NETWORK=1,
# in which case CMD runs in the host namespace with
# ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (rclpy side only).
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: netns.sh CMD [ARGS...]" >&2; exit 2; }
if [ "${ROV_NETNS:-}" = 1 ]; then exec "$@"; fi

inner='set -e
ip link set lo up
ip link set lo multicast on
ip route add 224.0.0.0/4 dev lo 2>/dev/null || true
export ROV_NETNS=1
exec "$@"'

if command -v unshare >/dev/null && command -v ip >/dev/null; then
  if [ "$(id -u)" -eq 0 ] && unshare --net true 2>/dev/null; then
    exec unshare --net -- bash -c "$inner" netns "$@"
  elif unshare --net --map-root-user true 2>/dev/null; then
    exec unshare --net --map-root-user -- bash -c "$inner" netns "$@"
  fi
fi
if [ "${ROV_ALLOW_HOST_NETWORK:-}" = 1 ]; then
  echo "netns.sh: WARNING: cannot create a network namespace; running on the host network" >&2
  export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  exec "$@"
fi
echo "netns.sh: ERROR: cannot create a loopback-only network namespace (need unshare + ip, as root or with user namespaces); set ROV_ALLOW_HOST_NETWORK=1 to run on the host network anyway" >&2
exit 1
