# Sourced by the project's scripts: the environment every build and ROS tool needs.
# A pyenv python3 may shadow /usr/bin/python3 on this machine and lacks the ROS Python
# modules, so /usr/bin comes first on PATH and CMake is told the interpreter.
AMVS_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export AMVS_ROOT
export PATH="/usr/bin:/bin:/usr/sbin:/sbin:${PATH}"
export AMVS_WS="${AMVS_WS:-${AMVS_ROOT}/.ws}"
export PYTHON_EXECUTABLE=/usr/bin/python3
# Keep ROS logs and test homes inside the workspace, not in $HOME.
export ROS_HOME="${ROS_HOME:-${AMVS_WS}/ros_home}"
# Everything runs on this machine: advertise the loopback address so that ROS nodes reach
# each other even where the host name does not resolve (containers, chroots).
if [ -z "${ROS_IP:-}" ] && [ -z "${ROS_HOSTNAME:-}" ]; then export ROS_IP=127.0.0.1; fi
export ROS_MASTER_URI="${ROS_MASTER_URI:-http://127.0.0.1:11311}"
export AMVS_JOBS="${AMVS_JOBS:-$(nproc 2>/dev/null || echo 2)}"

amvs_now() { date +%s.%N; }
amvs_phase_end() {  # amvs_phase_end NAME START
  awk -v name="$1" -v t0="$2" -v t1="$(amvs_now)" 'BEGIN { printf "[phase] %-12s %7.1f s\n", name, t1 - t0 }'
}
amvs_source_devel() {
  if [ -f "${AMVS_WS}/devel/setup.bash" ]; then
    # shellcheck disable=SC1091
    set +u
    source "${AMVS_WS}/devel/setup.bash"
    set -u
  fi
}
