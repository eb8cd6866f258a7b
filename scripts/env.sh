# Source this file (bash) to get the workspace's environment:
#   source scripts/env.sh          venv + built workspace + ROS settings
# Every ROS process of this project runs with DDS discovery restricted to loopback.
_bb_top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export VIRTUAL_ENV="$_bb_top/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
# `ros2` (scripts/bin/ros2: ros2cli's everyday verbs on rclpy) unless a real one is on PATH already
if ! command -v ros2 > /dev/null 2>&1 || [ "$(command -v ros2)" = "$_bb_top/scripts/bin/ros2" ]; then
  case ":$PATH:" in *":$_bb_top/scripts/bin:"*) ;; *) export PATH="$_bb_top/scripts/bin:$PATH" ;; esac
fi
unset PYTHONHOME
# The ROS wheels install share/, lib/, include/ into the venv: it is the underlay prefix.
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
export LD_LIBRARY_PATH="$VIRTUAL_ENV/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# Rule 1: DDS stays on loopback.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# One domain per workspace: every command started from this workspace, in any terminal, joins the
# same ROS_DOMAIN_ID (1-50, from the workspace's path), so that nodes in two terminals find each
# other. Export ROS_DOMAIN_ID before to choose another. The study, the tests and the benches take
# private domains (51-228) of their own (biobiped_ros/domains.py).
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
  ROS_DOMAIN_ID=$(( 1 + $(printf '%s' "$_bb_top" | cksum | cut -d' ' -f1) % 50 ))
fi
export ROS_DOMAIN_ID
export PYTHONUNBUFFERED=1
# Fast DDS defaults: a 10 ms writer heartbeat, so readers acknowledge (and repair) within ~10 ms
# instead of Fast DDS's default 3 s (config/fastdds.xml says why)
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_bb_top/config/fastdds.xml}"
if [ "${1:-}" != "--no-install" ] && [ -f "$_bb_top/install/local_setup.bash" ]; then
  # local_setup (not setup): the venv is not a colcon prefix (ROS_ON_PIP.md).
  # shellcheck disable=SC1091
  source "$_bb_top/install/local_setup.bash"
fi
# MuJoCo's offscreen rendering without a display (biobiped render, the study's pictures): EGL,
# chosen when mujoco is first imported
export MUJOCO_GL="${MUJOCO_GL:-egl}"
unset _bb_top
