# Source me: the environment every rsw command runs in (venv + built workspace).
# Order matters: AMENT_PREFIX_PATH must name the venv before the workspace's setup is sourced.
_rsw_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$_rsw_root/.venv/bin/activate"
export AMENT_PREFIX_PATH="$VIRTUAL_ENV"
# shellcheck disable=SC1091
source "$_rsw_root/ros2_ws/install/setup.bash"
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export RSW_ROOT="$_rsw_root"
unset _rsw_root
