#!/usr/bin/env bash
# Idempotent set-up: venv + pinned wheels, fix the wheels' CMake exports, build the workspace
# when its sources changed. Safe to run before every command; each step is skipped when done.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
venv="$root/.venv"
py="${PYTHON:-python3}"

if [ ! -x "$venv/bin/python" ]; then
  echo "[bootstrap] creating virtual environment in .venv"
  "$py" -m venv "$venv"
fi

req_hash="$(cat requirements.txt constraints.txt | sha256sum | cut -c1-16)"
if [ "$(cat "$venv/.rsw-req" 2>/dev/null || true)" != "$req_hash" ]; then
  echo "[bootstrap] installing pinned requirements (about a minute on a fresh machine)"
  log="$venv/rsw-pip.log"
  if ! { "$venv/bin/python" -m pip install -q --upgrade pip && \
         "$venv/bin/python" -m pip install -q -r requirements.txt -c constraints.txt; } > "$log" 2>&1; then
    tail -30 "$log" >&2
    echo "[bootstrap] pip install failed (full log: $log)" >&2
    exit 1
  fi
  echo "$req_hash" > "$venv/.rsw-req"
  rm -f "$venv/.rsw-cmake-fixed"
fi

# The wheels' exported CMake files name the wheel-build machine's Python and numpy include
# directories; point them at this interpreter's, or CMake stops with "non-existent path".
if [ ! -f "$venv/.rsw-cmake-fixed" ]; then
  inc="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
  npinc="$("$venv/bin/python" -c 'import numpy; print(numpy.get_include())')"
  # grep finds nothing once the files are fixed (e.g. after a requirements change): not an error.
  { grep -rlE '/opt/python/cp311-cp311' "$venv/share" --include='*.cmake' 2>/dev/null || true; } | while read -r f; do
    sed -i \
      -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include#${npinc}#g" \
      -e "s#/opt/python/cp311-cp311/include/python3.11#${inc}#g" "$f"
  done
  touch "$venv/.rsw-cmake-fixed"
fi

# `rsw report` inlines uPlot from the pinned npm package in web/ (package-lock.json fixes it).
web_hash="$(cat web/package.json web/package-lock.json | sha256sum | cut -c1-16)"
if [ "$(cat web/node_modules/.rsw-web 2>/dev/null || true)" != "$web_hash" ]; then
  if command -v npm > /dev/null; then
    echo "[bootstrap] installing the report's charting library (npm ci in web/)"
    if ! (cd web && npm ci --no-audit --no-fund --loglevel=error > "$venv/rsw-npm.log" 2>&1); then
      tail -20 "$venv/rsw-npm.log" >&2
      echo "[bootstrap] npm ci in web/ failed (full log: $venv/rsw-npm.log)" >&2
      exit 1
    fi
    echo "$web_hash" > web/node_modules/.rsw-web
  else
    echo "[bootstrap] warning: npm not found: \`rsw report\` needs Node.js and npm (Debian: apt-get install npm)" >&2
  fi
fi

src_hash="$(find ros2_ws/src -type f \( -name '*.py' -o -name '*.msg' -o -name '*.xml' -o -name '*.txt' -o -name '*.cfg' -o -name '*.yaml' -o -name 'resource' -o -path '*/resource/*' \) -print0 | sort -z | xargs -0 sha256sum | sha256sum | cut -c1-16)"
if [ ! -f ros2_ws/install/setup.bash ] || [ "$(cat ros2_ws/.rsw-build 2>/dev/null || true)" != "$src_hash" ]; then
  echo "[bootstrap] building the colcon workspace"
  (
    cd ros2_ws
    mkdir -p log
    # shellcheck disable=SC1091
    source "$venv/bin/activate"
    export AMENT_PREFIX_PATH="$VIRTUAL_ENV" CMAKE_PREFIX_PATH="$VIRTUAL_ENV"
    colcon --log-base log build --event-handlers console_direct- --cmake-args -DBUILD_TESTING=OFF \
      > log/rsw-build.log 2>&1 || { mkdir -p log; cat log/rsw-build.log 2>/dev/null | tail -40; echo "[bootstrap] colcon build failed (ros2_ws/log/rsw-build.log)" >&2; exit 1; }
  )
  echo "$src_hash" > ros2_ws/.rsw-build
fi
