#!/usr/bin/env bash
# The README's picture of `thrust_allocator monitor`: a BlueROV2 Heavy node, a wrench beyond its
# limits from rclpy (as `ros2 topic pub` would send it, 20 Hz), the monitor in a 110×34 tmux
# window, its screen captured with `tmux capture-pane` and drawn as a PNG by ImageMagick in
# DejaVu Sans Mono. All inside a loopback-only network namespace (tests/ros2/netns.sh).
#
#   scripts/monitor_screenshot.sh [OUT.png]      (default docs/img/monitor_bluerov2_heavy.png)
#
# Needs: target/release/thrust_allocator (cargo build --release), the test venv
# (tests/ros2/setup_env.sh; ROS2_VENV picks another), tmux, ImageMagick (apt-get install
# imagemagick) and fonts-dejavu-core.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
if [[ "${ROV_NETNS:-}" != 1 ]]; then
  exec tests/ros2/netns.sh "$0" "$@"
fi
out="${1:-docs/img/monitor_bluerov2_heavy.png}"
venv="${ROS2_VENV:-$PWD/target/ros2-venv}"
bin="$PWD/target/release/thrust_allocator"
export ROS_DOMAIN_ID=$((RANDOM % 100 + 100))
session="rov_monitor_shot_$$"
work="$(mktemp -d)"
cleanup() {
  tmux kill-session -t "$session" 2>/dev/null || true
  kill "${node_pid:-}" "${pub_pid:-}" 2>/dev/null || true
  wait 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT

"$bin" --ros-args --params-file params/bluerov2_heavy.yaml -r __ns:=/rov1 --log-level error &
node_pid=$!
"$venv/bin/python" - <<'PY' &
import rclpy, time
from geometry_msgs.msg import WrenchStamped
rclpy.init()
n = rclpy.create_node("autopilot", namespace="/rov1")
pub = n.create_publisher(WrenchStamped, "wrench", 10)
while True:
    m = WrenchStamped()
    m.header.stamp = n.get_clock().now().to_msg()
    m.header.frame_id = "base_link"
    m.wrench.force.x, m.wrench.force.z, m.wrench.torque.z = 150.0, 50.0, 5.0
    pub.publish(m)
    time.sleep(0.05)
PY
pub_pid=$!   # (it ends with an RCLError when killed at the end: not an error of this script)
tmux new-session -d -s "$session" -x 110 -y 34 "$bin monitor --namespace /rov1"
sleep 8
tmux capture-pane -p -t "$session" > "$work/screen.txt"
grep -q "thrust_allocator" "$work/screen.txt" || { cat "$work/screen.txt"; echo "no monitor screen" >&2; exit 1; }
if grep -q "no data" "$work/screen.txt"; then cat "$work/screen.txt"; echo "the monitor saw no data" >&2; exit 1; fi
# One label per line, stacked (ImageMagick's default policy refuses label:@FILE, and one
# label of the whole screen exceeds its size limit); label: reads % and \ as escapes, so they
# are doubled, and a blank line is given one space.
labels=()
while IFS= read -r l; do
  l="${l//\\/\\\\}"
  labels+=("label:${l//%/%%} ")
done < "$work/screen.txt"
convert -background '#1e1e1e' -fill '#e0e0e0' -font DejaVu-Sans-Mono -pointsize 13 \
  "${labels[@]}" -append -colors 16 PNG8:"$out"
echo "wrote $out"
