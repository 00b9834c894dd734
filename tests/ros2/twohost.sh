#!/usr/bin/env bash
# The two-host test tier: run CMD on a "topside" host that reaches a "vehicle" host over
# an Ethernet-like link with a 1500-byte MTU, as a pilot's laptop reaches the ROV's
# computer on its tether.
#
#   tests/ros2/twohost.sh CMD [ARGS...]
#
# Both hosts are network namespaces made here and nowhere else:
#
#   topside  (CMD runs here)           vehicle (the node under test runs here)
#   lo + rovtop 10.213.0.2/30  <-veth->  rovveh 10.213.0.1/30 + lo
#                 MTU 1500                  MTU 1500
#
# The addresses exist only inside these two namespaces; each has a multicast route
# (224.0.0.0/4) on its end of the link for DDS discovery and no other route, so no
# packet can leave them. CMD gets, in its environment:
#
#   ROV_TIER=twohost
#   ROV_NODE_LAUNCHER   command prefix that runs a program on the vehicle
#                       ("nsenter --net=/proc/PID/ns/net --"); the test harnesses
#                       (tests/support/mod.rs, tests/ros2/ros_harness.py) start the
#                       node under test through it
#   ROV_VEHICLE_ADDR, ROV_TOPSIDE_ADDR, ROV_LINK_MTU, ROV_LINK_IF (topside's interface)
#   ROV_NETNS=1         (so tests/ros2/netns.sh and the pytest guard run CMD as it is)
#
# ROV_NETEM="delay 20ms loss 1%" (optional) puts a netem qdisc with these arguments on
# both ends of the link; the kernel must have sch_netem (this one is checked first).
#
# ROV_LINK_IMPAIR=1 (optional) makes the link faulty on demand, standing in for netem on
# kernels without sch_netem (the test machine's): a third namespace, "link", sits between
# the two, joined to each by a veth pair (MTU 1500), and tests/ros2/impair_link.py there
# forwards every Ethernet frame both ways with the loss, delay and jitter, duplication,
# reordering or partition written to the control file:
#
#   topside rovtop <-veth-> lnktop [link: impair_link.py] lnkveh <-veth-> rovveh vehicle
#
# CMD then also gets ROV_LINK_CTL (the control file: `loss=5 delay_ms=50 ...`, see
# impair_link.py; empty = a clean link) and ROV_LINK_STATS (the forwarder's counters, JSON).
#
# Needs the same as tests/ros2/netns.sh: `unshare`, `nsenter` and `ip` (util-linux,
# iproute2), and root or unprivileged user namespaces. Without them it exits 3 and says
# so; there is no host-network fallback for this tier. On exit (CMD's end, a signal, or
# this shell being killed) the vehicle's processes are stopped and both namespaces go
# away within about a second.
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: twohost.sh CMD [ARGS...]" >&2; exit 2; }
if [ "${ROV_TIER:-}" = twohost ]; then exec "$@"; fi

# ----------------------------------------------------------------------- topside side
# Runs as `bash -c "$inner" twohost CMD...` in the topside namespace.
inner='set -euo pipefail
[ -n "${ROV_TWOHOST_TRACE:-}" ] && { PS4="+ \$(date +%s.%N) "; set -x; }
VEH_ADDR=10.213.0.1 TOP_ADDR=10.213.0.2 PREFIX=30 MTU=1500 TOP_IF=rovtop VEH_IF=rovveh
ip link set lo up
ip link set lo multicast on
me=$$
# The vehicle: a namespace held open by a process that ends within 0.5 s of this shell.
unshare --net -- bash -c "while kill -0 $me 2>/dev/null; do sleep 0.5; done" &
holder=$!
own_ns=$(readlink /proc/self/ns/net)
for _ in $(seq 100); do
  veh_ns=$(readlink /proc/$holder/ns/net 2>/dev/null || true)
  [ -n "$veh_ns" ] && [ "$veh_ns" != "$own_ns" ] && break
  sleep 0.02
done
[ -n "$veh_ns" ] && [ "$veh_ns" != "$own_ns" ] || { echo "twohost.sh: ERROR: the vehicle namespace did not appear" >&2; exit 3; }
VEH="nsenter --net=/proc/$holder/ns/net --"
namespaces=("$veh_ns")
if [ "${ROV_LINK_IMPAIR:-}" = 1 ]; then
  # The link: a third namespace, held open the same way.
  unshare --net -- bash -c "while kill -0 $me 2>/dev/null; do sleep 0.5; done" &
  link_holder=$!
  for _ in $(seq 100); do
    link_ns=$(readlink /proc/$link_holder/ns/net 2>/dev/null || true)
    [ -n "$link_ns" ] && [ "$link_ns" != "$own_ns" ] && break
    sleep 0.02
  done
  [ -n "$link_ns" ] && [ "$link_ns" != "$own_ns" ] || { echo "twohost.sh: ERROR: the link namespace did not appear" >&2; exit 3; }
  LNK="nsenter --net=/proc/$link_holder/ns/net --"
  namespaces+=("$link_ns")
fi

cleanup() {
  # Stop what the tests left running on the vehicle and the link (only processes in those
  # namespaces, which this script made), then the holders; the namespaces go with their
  # last process.
  local pids=() p ns
  in_ours() {
    local n; n=$(readlink "$1/ns/net" 2>/dev/null) || return 1
    for ns in "${namespaces[@]}"; do [ "$n" = "$ns" ] && return 0; done
    return 1
  }
  for p in /proc/[0-9]*; do
    in_ours "$p" && pids+=("${p#/proc/}")
  done
  ((${#pids[@]})) || return 0
  kill -TERM "${pids[@]}" 2>/dev/null || true
  for _ in $(seq 20); do  # a zombie has left the namespace: readlink fails for it
    local alive=()
    for p in "${pids[@]}"; do
      in_ours "/proc/$p" && alive+=("$p")
    done
    ((${#alive[@]})) || return 0
    sleep 0.1
  done
  kill -KILL "${alive[@]}" 2>/dev/null || true
  return 0
}
trap cleanup EXIT
trap "exit 130" INT
trap "exit 143" TERM

if [ -n "${link_holder:-}" ]; then
  ip link add "$TOP_IF" mtu "$MTU" type veth peer name lnktop mtu "$MTU" netns "/proc/$link_holder/ns/net"
  $LNK ip link add lnkveh mtu "$MTU" type veth peer name "$VEH_IF" mtu "$MTU" netns "/proc/$holder/ns/net"
  $LNK ip link set lo up
  for i in lnktop lnkveh; do $LNK ip link set "$i" promisc on up; done
  ROV_LINK_CTL=$(mktemp -t rov-link-ctl.XXXXXX) ROV_LINK_STATS=$(mktemp -t rov-link-stats.XXXXXX)
  trap "cleanup; rm -f $ROV_LINK_CTL $ROV_LINK_STATS $ROV_LINK_STATS.tmp" EXIT
  : >"$ROV_LINK_STATS"
  $LNK python3 "$ROV_TWOHOST_DIR/impair_link.py" lnktop lnkveh --control "$ROV_LINK_CTL" --stats "$ROV_LINK_STATS" &
  for _ in $(seq 100); do  # up once it has written its first counters
    [ -s "$ROV_LINK_STATS" ] && break
    sleep 0.05
  done
  [ -s "$ROV_LINK_STATS" ] || { echo "twohost.sh: ERROR: the link forwarder (impair_link.py) did not start" >&2; exit 3; }
  export ROV_LINK_CTL ROV_LINK_STATS
else
  ip link add "$TOP_IF" mtu "$MTU" type veth peer name "$VEH_IF" mtu "$MTU" netns "/proc/$holder/ns/net"
fi
ip addr add "$TOP_ADDR/$PREFIX" dev "$TOP_IF"
ip link set "$TOP_IF" up
ip route add 224.0.0.0/4 dev "$TOP_IF"
$VEH ip link set lo up
$VEH ip addr add "$VEH_ADDR/$PREFIX" dev "$VEH_IF"
$VEH ip link set "$VEH_IF" up
$VEH ip route add 224.0.0.0/4 dev "$VEH_IF"
if [ -n "${ROV_NETEM:-}" ]; then
  # shellcheck disable=SC2086 # ROV_NETEM is a list of netem arguments
  if ! tc qdisc add dev "$TOP_IF" root netem $ROV_NETEM; then
    echo "twohost.sh: ERROR: cannot add netem ($ROV_NETEM) to the link: is tc (iproute2) there, and sch_netem in this kernel ($(uname -r))?" >&2
    exit 3
  fi
  # shellcheck disable=SC2086
  $VEH tc qdisc add dev "$VEH_IF" root netem $ROV_NETEM
fi
for _ in $(seq 50); do  # the veth pair carries traffic once both ends are up
  ip -o link show "$TOP_IF" | grep -q "state UP" && break
  sleep 0.02
done

export ROV_TIER=twohost ROV_NETNS=1
export ROV_NODE_LAUNCHER="$VEH"
export ROV_VEHICLE_ADDR="$VEH_ADDR" ROV_TOPSIDE_ADDR="$TOP_ADDR" ROV_LINK_MTU="$MTU" ROV_LINK_IF="$TOP_IF"
# The tests pick the network per tier; a caller s loopback-only settings must not leak in.
unset ROS_AUTOMATIC_DISCOVERY_RANGE ROS_LOCALHOST_ONLY ROS_STATIC_PEERS
echo "twohost.sh: vehicle $VEH_ADDR <-> topside $TOP_ADDR, MTU $MTU${ROV_NETEM:+, netem $ROV_NETEM}${link_holder:+, through the impairing link (impair_link.py, control $ROV_LINK_CTL)}; running: $*" >&2
set +e
"$@"
rc=$?
exit $rc'

export ROV_TWOHOST_DIR
ROV_TWOHOST_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
missing=()
for tool in unshare nsenter ip; do command -v "$tool" >/dev/null || missing+=("$tool"); done
if ((${#missing[@]} == 0)); then
  if [ "$(id -u)" -eq 0 ] && unshare --net true 2>/dev/null; then
    exec unshare --net -- bash -c "$inner" twohost "$@"
  elif unshare --net --map-root-user true 2>/dev/null; then
    exec unshare --net --map-root-user -- bash -c "$inner" twohost "$@"
  fi
fi
echo "twohost.sh: ERROR: cannot create the two-host test network (two network namespaces joined by a veth pair, MTU 1500)." >&2
if ((${#missing[@]})); then
  echo "twohost.sh: missing tools: ${missing[*]} (Debian: apt-get install util-linux iproute2)" >&2
else
  echo "twohost.sh: needs root, or unprivileged user namespaces (sysctl kernel.unprivileged_userns_clone=1 / user.max_user_namespaces > 0); the same as tests/ros2/netns.sh" >&2
fi
echo "twohost.sh: this tier has no host-network fallback." >&2
exit 3
