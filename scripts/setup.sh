#!/usr/bin/env bash
# Set up the roller_rig workspace from nothing: a .venv holding ROS 2 Jazzy from
# PyPI wheels (the venv is the ROS prefix), the Python dependencies, and both
# packages (roller_rig, roller_rig_msgs) built with colcon into install/.
# Idempotent: each step keeps a stamp of its inputs and is skipped when they are
# unchanged, so a second run with nothing changed takes seconds.
#
# Environment: PYTHON (interpreter for the venv, default python3; 3.10-3.13),
#              RIG_VENV (default .venv). Writes .venv/roller_rig_env.sh to source.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
VENV="${RIG_VENV:-$ROOT/.venv}"
PYTHON="${PYTHON:-python3}"
STEP="(none)"

say() { printf '[setup] %s\n' "$*"; }
fail() {
  printf '[setup] FAILED at step: %s\n' "$STEP" >&2
  printf '[setup] fix the cause above and run the same command again; finished steps are skipped.\n' >&2
  printf '[setup] to start over from nothing: rm -rf %s build install log\n' "$VENV" >&2
}
trap fail ERR

# Hash of the given files' contents (and names), for the step stamps.
digest() { cat "$@" 2>/dev/null | sha256sum | cut -d' ' -f1; }
stamp_ok() { [[ -f "$VENV/.stamp-$1" && "$(cat "$VENV/.stamp-$1")" == "$2" ]]; }
stamp_set() { printf '%s' "$2" > "$VENV/.stamp-$1"; }

STEP="check python"
"$PYTHON" - <<'PY'
import sys
if not ((3, 10) <= sys.version_info[:2] <= (3, 13)):
    sys.exit(f"[setup] need Python 3.10-3.13 (ROS 2 Jazzy wheels), found {sys.version.split()[0]}; "
             "set PYTHON=/path/to/python3.X")
PY

STEP="check for a C compiler"
# not fatal: without one, ensembles run one run at a time (rig_sim/core/native.py)
if ! command -v "${CC:-cc}" >/dev/null 2>&1 && ! command -v gcc >/dev/null 2>&1; then
  say "WARNING: no C compiler (cc/gcc): batched ensembles will run one run at a time; install gcc"
fi

STEP="create virtual environment $VENV"
if [[ ! -x "$VENV/bin/python" ]]; then
  say "creating $VENV with $("$PYTHON" --version)"
  "$PYTHON" -m venv "$VENV"
  "$VENV/bin/python" -m pip install --quiet --upgrade pip
else
  say "virtual environment $VENV exists"
fi
PY="$VENV/bin/python"

STEP="install pinned ROS 2 Jazzy wheels and Python dependencies (pip)"
req_hash="$(digest requirements/*.txt)-$("$PY" -c 'import sys; print(sys.version)' | head -1)"
if stamp_ok pip "$req_hash"; then
  say "Python packages up to date"
else
  say "installing ROS 2 Jazzy wheels and Python dependencies (requirements/, pinned by constraints.txt)"
  # (grep drops pip's notes about index folders this machine's pip config names but lacks)
  "$PY" -m pip install --quiet --disable-pip-version-check \
    -r requirements/ros.txt -r requirements/python.txt -c requirements/constraints.txt \
    2> >(grep -v '^WARNING: Location .* is ignored' >&2)
  stamp_set pip "$req_hash"
fi

STEP="rewrite the ROS wheels' CMake include paths"
# The wheels' CMake exports name the include dirs of the machine that built them
# (/opt/python/cp3XX-...); see scripts/fix_wheel_cmake_paths.py for why.
"$PY" scripts/fix_wheel_cmake_paths.py "$VENV"

STEP="build roller_rig and roller_rig_msgs with colcon"
mkdir -p log
src_hash="$(digest $(git ls-files -co --exclude-standard package.xml setup.py setup.cfg resource msgs \
  rig_common rig_sim damper_ctrl rig_loop rig_ros_common rig_ros rig_studies rig_cli config launch \
  2>/dev/null | sort))-$req_hash"
if stamp_ok build "$src_hash" && [[ -f install/setup.bash ]]; then
  say "workspace build up to date (install/)"
else
  say "building with colcon (colcon build --paths . msgs)"
  (
    export PATH="$VENV/bin:$PATH" AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV"
    export PYTHONWARNINGS="ignore"
    colcon --log-base log build --paths . msgs \
      --event-handlers console_cohesion- summary+ status- \
      --cmake-args -DPython3_EXECUTABLE="$PY" -DBUILD_TESTING=OFF > log/colcon-build.txt 2>&1 \
      || { tail -40 log/colcon-build.txt >&2; exit 1; }
  )
  stamp_set build "$src_hash"
fi

STEP="write the environment file"
ENV_FILE="$VENV/roller_rig_env.sh"
cat > "$ENV_FILE" <<ENV
# Source this to use roller_rig from this workspace (written by scripts/setup.sh).
source "$VENV/bin/activate"
export AMENT_PREFIX_PATH="$VENV\${AMENT_PREFIX_PATH:+:\$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$VENV\${CMAKE_PREFIX_PATH:+:\$CMAKE_PREFIX_PATH}"
source "$ROOT/install/setup.bash"
# The executables live where ros2 run looks (lib/roller_rig); put them on PATH too.
export PATH="$ROOT/install/roller_rig/lib/roller_rig:\$PATH"
# DDS stays on this machine unless you open it (see README, "Lab network"): discovery on
# loopback and, with Fast DDS, every socket on loopback (config/dds/fastdds_localhost.xml;
# not over a profile of your own, not under SUBNET).
export ROS_AUTOMATIC_DISCOVERY_RANGE="\${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
if [[ "\$ROS_AUTOMATIC_DISCOVERY_RANGE" == LOCALHOST \\
      && -z "\${FASTRTPS_DEFAULT_PROFILES_FILE+set}\${FASTDDS_DEFAULT_PROFILES_FILE+set}" ]]; then
  export FASTRTPS_DEFAULT_PROFILES_FILE="$ROOT/install/roller_rig/share/roller_rig/config/dds/fastdds_localhost.xml"
fi
# A default domain per user (215-232 by user id), so that two users' loops on one machine
# do not meet unless their ids are 18 apart: then export ROS_DOMAIN_ID. 0-101 and 215-232
# keep clear of Linux's ephemeral ports (ROS 2 docs, "About Domain ID"); tests take 1-100.
if [[ -z "\${ROS_DOMAIN_ID:-}" ]]; then
  export ROS_DOMAIN_ID="\$(( 215 + \$(id -u) % 18 ))"
fi
printf '[roller_rig] ROS_DOMAIN_ID=%s, ROS_AUTOMATIC_DISCOVERY_RANGE=%s\\n' \\
  "\$ROS_DOMAIN_ID" "\$ROS_AUTOMATIC_DISCOVERY_RANGE" >&2
# What a ROS install's setup.bash sets (ros_environment); ros2 doctor and tools read them.
export ROS_DISTRO=jazzy ROS_VERSION=2 ROS_PYTHON_VERSION=3
ENV
say "environment file: source $ENV_FILE"

STEP="compile the kernels into the installed nodes' cache (warm start)"
# Each node JIT-compiles its numba kernels at import unless they are cached (~15 s idle,
# minutes when three nodes compile at once on a loaded machine); numba's cache sits beside
# the installed sources, so it is filled here, after each build (scripts/warm_kernels.py).
PYVER="$("$PY" -c 'import sys; print("python%d.%d" % sys.version_info[:2])')"
SITE="$ROOT/install/roller_rig/lib/$PYVER/site-packages"
warm_hash="$src_hash-$(digest scripts/warm_kernels.py)-${RIG_NATIVE_CACHE:-$HOME/.cache/roller_rig}"
if stamp_ok warm "$warm_hash" && compgen -G "$SITE/rig_sim/core/__pycache__/kernels.*.nbi" >/dev/null \
   && compgen -G "$SITE/damper_ctrl/core/__pycache__/kernels.*.nbi" >/dev/null; then
  say "kernel cache up to date"
else
  say "compiling the numba and C kernels for the installed nodes (first time: about a minute)"
  # in a subshell, with the workspace sourced; from $VENV so the repository's copies of the
  # modules are not on sys.path (the script checks it imported the installed ones)
  (
    set +u; source "$ENV_FILE"; set -u
    cd "$VENV" && python "$ROOT/scripts/warm_kernels.py" "$SITE"
  )
  stamp_set warm "$warm_hash"
fi
trap - ERR
