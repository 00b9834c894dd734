#!/usr/bin/env bash
# rclpy (ROS 2 from PyPI) integration tests of the Rust thrust_allocator node, and the
# Cyclone DDS tier (test_cyclone.py: the `cyclonedds` binding as an rmw_cyclonedds_cpp peer).
#
#   tests/ros2/run.sh [extra pytest args]                        # ROS 2 Kilted
#   ROV_ROS_DISTRO=jazzy tests/ros2/run.sh [extra pytest args]   # ROS 2 Jazzy (Python 3.12)
#
# 1. tests/ros2/setup_env.sh   (the distribution's venv + rov_thrust_allocator_msgs; a
#                               no-op when up to date)
# 2. . tests/ros2/env.sh       (LD_LIBRARY_PATH, RMW_IMPLEMENTATION, ...)
# 3. pytest -q tests/ros2 inside a loopback-only network namespace (tests/ros2/netns.sh),
#    or with ROV_TEST_TIER=twohost across the two-host link of tests/ros2/twohost.sh (the
#    node on the "vehicle" namespace, rclpy on "topside", MTU 1500)
#
# Env: THRUST_ALLOCATOR_BIN (default target/release/thrust_allocator; not built here),
#      THRUST_ALLOCATOR_PARAMS (default params/ukwial.yaml), ROV_ROS_DISTRO (kilted or
#      jazzy; default kilted), ROS2_VENV, ROS2_PYTHON, ROV_TEST_DOMAIN_ID.
# Exits non-zero when setup or any test fails.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/../.." && pwd)"
cd "$REPO"

export ROV_ROS_DISTRO="${ROV_ROS_DISTRO:-kilted}"
"$HERE/setup_env.sh" || { echo "run.sh: ERROR: ROV_ROS_DISTRO=$ROV_ROS_DISTRO tests/ros2/setup_env.sh failed" >&2; exit 1; }
# shellcheck source=env.sh
. "$HERE/env.sh"

export THRUST_ALLOCATOR_BIN="${THRUST_ALLOCATOR_BIN:-$REPO/target/release/thrust_allocator}"
if [[ ! -x "$THRUST_ALLOCATOR_BIN" ]]; then
  echo "run.sh: ERROR: node binary $THRUST_ALLOCATOR_BIN missing: run \`cargo build --release\` first (or set THRUST_ALLOCATOR_BIN)" >&2
  exit 1
fi

export PYTHONDONTWRITEBYTECODE=1  # keep tests/ros2 free of __pycache__
set +e
case "${ROV_TEST_TIER:-loopback}" in
  loopback) wrap="$HERE/netns.sh" ;;
  twohost) wrap="$HERE/twohost.sh" ;;
  *) echo "run.sh: ERROR: ROV_TEST_TIER must be loopback or twohost, not '$ROV_TEST_TIER'" >&2; exit 2 ;;
esac
"$wrap" "$ROS2_VENV/bin/python" -m pytest -q "$HERE" "$@"
rc=$?
set -e
if [[ $rc -ne 0 ]]; then
  echo "run.sh: ROS 2 $ROV_ROS_DISTRO integration tests FAILED (pytest exit $rc)" >&2
fi
exit $rc
