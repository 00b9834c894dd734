# Source me (bash):  . tests/ros2/env.sh            (Kilted: target/ros2-venv)
#                    ROV_ROS_DISTRO=jazzy . tests/ros2/env.sh   (target/ros2-venv-jazzy)
# Environment for running rclpy against the venv built by tests/ros2/setup_env.sh (with
# the same ROV_ROS_DISTRO); ROS2_VENV, when set, names the venv instead.
#
# What is actually needed, and why:
#  * LD_LIBRARY_PATH = $VENV/lib plus site-packages/ros_*.libs: the wheels'
#    C libraries (librcl.so, libfastdds.so, lib<pkg>__rosidl_*.so of every message
#    package, ours included) are found only through it. The wheels ship a .pth
#    hook (ros_wheels_bootstrapper) that sets it and re-execs python on every
#    start; setting it here together with _ROS_WHEELS_BOOTSTRAP_COMPLETE=1 skips
#    that re-exec (one python start instead of two) and also serves non-python
#    tools. Without either, `import rclpy` fails with "librcl_action.so: cannot
#    open shared object file".
#  * RMW_IMPLEMENTATION=rmw_fastrtps_cpp: the only RMW installed (also the
#    default); explicit so a stray value from the caller cannot break rclpy.
#  * AMENT_PREFIX_PATH=$VENV: not required by rclpy itself (it imports fine
#    without), but makes ament_index lookups (packages, rosidl_interfaces
#    resources incl. rov_thrust_allocator_msgs) see the venv.
#  * PYTHONPATH: not needed; everything (ours too) is installed in the venv's
#    site-packages.
#  * PATH gets $VENV/bin first so `python`/`pytest` are the venv's.
_rov_env_here="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
case "${ROV_ROS_DISTRO:-kilted}" in
  kilted) _rov_suffix="" ;;
  jazzy) _rov_suffix="-jazzy" ;;
  *) echo "env.sh: ROV_ROS_DISTRO must be kilted or jazzy, not '$ROV_ROS_DISTRO'" >&2
     unset _rov_env_here; return 2 2>/dev/null || exit 2 ;;
esac
export ROS2_VENV="${ROS2_VENV:-$(cd "$_rov_env_here/../.." && pwd)/target/ros2-venv$_rov_suffix}"
export ROV_ROS_DISTRO="${ROV_ROS_DISTRO:-kilted}"
if [ ! -x "$ROS2_VENV/bin/python" ]; then
  echo "env.sh: no venv at $ROS2_VENV; run ROV_ROS_DISTRO=$ROV_ROS_DISTRO tests/ros2/setup_env.sh first" >&2
  unset _rov_env_here
  return 1 2>/dev/null || exit 1
fi
_rov_ld="$ROS2_VENV/lib"
for _rov_d in "$ROS2_VENV"/lib/python3*/site-packages/ros_*.libs; do
  [ -d "$_rov_d" ] && _rov_ld="$_rov_ld:$_rov_d"
done
export LD_LIBRARY_PATH="$_rov_ld${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export AMENT_PREFIX_PATH="$ROS2_VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export VIRTUAL_ENV="$ROS2_VENV"
export PATH="$ROS2_VENV/bin:$PATH"
unset _rov_env_here _rov_ld _rov_d _rov_suffix
