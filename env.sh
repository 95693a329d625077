# Source this file (`source env.sh`) to use the workspace from a shell:
# the venv, the ROS 2 Jazzy prefix inside it, the built workspace, and safe
# networking defaults (localhost-only discovery, the project's domain ID).
# `make build` first if install/ does not exist.
_cpg_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
if [ ! -x "$_cpg_root/.venv/bin/python" ]; then
    echo "env.sh: no virtual environment at $_cpg_root/.venv; run 'make build' first." >&2
    return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1091
. "$_cpg_root/.venv/bin/activate"
export AMENT_PREFIX_PATH="$_cpg_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export FASTRTPS_DEFAULT_PROFILES_FILE="$_cpg_root/config/fastdds_localhost.xml"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
export CPG_FLIGHT_ROOT="$_cpg_root"
if [ -f "$_cpg_root/install/setup.bash" ]; then
    # colcon's setup scripts read unset variables; relax nounset around them.
    _cpg_nounset=$(set -o | awk '/nounset/ {print $2}')
    set +u
    # shellcheck disable=SC1091
    . "$_cpg_root/install/setup.bash"
    [ "$_cpg_nounset" = on ] && set -u
    unset _cpg_nounset
    # The project's command-line tools (cpg_param, read_recording) on PATH, as
    # `ros2 run cpg_bringup <tool>` would find them.
    export PATH="$_cpg_root/install/cpg_bringup/lib/cpg_bringup:$PATH"
else
    echo "env.sh: the workspace is not built (no install/setup.bash); run 'make build'." >&2
fi
unset _cpg_root
