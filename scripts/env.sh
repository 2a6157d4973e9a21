# Sourced (not run) by the grasp scripts: the environment the build, the nodes and the tests need.
#   source scripts/env.sh                  # venv + ROS wheels + built workspace
#   source scripts/env.sh --no-workspace   # venv + ROS wheels only (used before the first build)
_grasp_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export GRASP_ROOT="$_grasp_root"
export GRASP_VENV="${GRASP_VENV:-$_grasp_root/.venv}"
export VIRTUAL_ENV="$GRASP_VENV"
export PATH="$GRASP_VENV/bin:$PATH"

# The wheels install a ROS prefix into the venv: ament and CMake look for packages there.
case ":${AMENT_PREFIX_PATH:-}:" in *":$GRASP_VENV:"*) ;; *)
  export AMENT_PREFIX_PATH="$GRASP_VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;; esac
case ":${CMAKE_PREFIX_PATH:-}:" in *":$GRASP_VENV:"*) ;; *)
  export CMAKE_PREFIX_PATH="$GRASP_VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}" ;; esac
_grasp_libs="$GRASP_VENV/lib"
for _d in "$GRASP_VENV"/lib/python3.*/site-packages/ros_*.libs; do
  [[ -d "$_d" ]] && _grasp_libs="$_grasp_libs:$_d"
done
export LD_LIBRARY_PATH="$_grasp_libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
# The library path is complete: the wheels' start-up hook need not re-execute Python to set it.
export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1

# DDS stays on this machine: the loopback profile, and a discovery range that lets the profile's
# transports alone (LOCALHOST would make rmw add sockets on every interface). Point
# GRASP_FASTDDS_PROFILE at another profile to reach other hosts on purpose.
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export FASTRTPS_DEFAULT_PROFILES_FILE="${GRASP_FASTDDS_PROFILE:-$_grasp_root/dds/fastdds_loopback.xml}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT
# ROS_DOMAIN_ID stays as the caller left it: unset, each `./grasp train` (and every test and
# benchmark) takes a domain of its own (grasp_runtime/domains.py); set, it is shared on purpose.

if [[ "${1:-}" != "--no-workspace" && -f "$_grasp_root/ros2_ws/install/setup.bash" ]]; then
  # colcon's scripts read unset variables; do not let a caller's `set -u` trip them.
  case $- in *u*) _grasp_had_u=1; set +u ;; *) _grasp_had_u= ;; esac
  # shellcheck disable=SC1091
  source "$_grasp_root/ros2_ws/install/setup.bash"
  [[ -n "$_grasp_had_u" ]] && set -u
fi

# The full ROS 2 CLI is not on PyPI: where no real `ros2` is found (native Jazzy, the Docker
# image, sourced before this), a minimal stand-in (scripts/ros2_cli.py) takes its place. Checked
# last, after the workspace's setup may have put a ROS install's bin on the PATH; never twice.
case ":$PATH:" in *":$_grasp_root/scripts/bin:"*) ;; *)
  command -v ros2 >/dev/null 2>&1 || export PATH="$_grasp_root/scripts/bin:$PATH" ;; esac
unset _grasp_root _grasp_libs _d _grasp_had_u
