#!/usr/bin/env bash
# Bring the workspace up from nothing, or do nothing when it is already up to date.
#   1. .venv (Python 3.12 when the machine has it, else python3 >= 3.11)
#   2. the pinned wheels of requirements.lock           (skipped when the lock is unchanged)
#   3. the wheels' CMake files pointed at this venv      (ROS_ON_PIP.md: they name /opt/python/...)
#   4. colcon build of src/                               (skipped when no source file changed)
# Everything is installed from the package registry only.
set -euo pipefail
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$top"
venv="$top/.venv"
stamps="$top/.stamps"
mkdir -p "$stamps" log

say() { printf '[bootstrap] %s\n' "$*" >&2; }

pick_python() {
  local cand
  for cand in python3.12 "$(pyenv root 2>/dev/null)/versions/"3.12*/bin/python3.12 \
      "${PYENV_ROOT:-$HOME/.pyenv}/versions/"3.12*/bin/python3.12 /usr/bin/python3.12; do
    if [ -n "$cand" ] && "$cand" -c 'import sys; assert sys.version_info[:2] == (3, 12)' 2>/dev/null; then
      echo "$cand"; return
    fi
  done
  if python3 -c 'import sys; assert sys.version_info >= (3, 11)' 2>/dev/null; then
    echo python3; return
  fi
  say "need Python 3.12 (or python3 >= 3.11); found none"; exit 1
}

if [ ! -x "$venv/bin/python" ]; then
  py="$(pick_python)"
  say "creating .venv with $("$py" --version 2>&1)"
  "$py" -m venv "$venv"
  rm -f "$stamps/wheels" "$stamps/build"
fi

lock_hash="$(cat requirements.in requirements.lock | sha256sum | cut -c1-16)"
if [ "$(cat "$stamps/wheels" 2>/dev/null)" != "$lock_hash" ]; then
  say "installing pinned wheels (requirements.lock); this takes about a minute"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r requirements.in -c requirements.lock
  "$venv/bin/python" "$top/scripts/fix_cmake_paths.py" "$venv"
  echo "$lock_hash" > "$stamps/wheels"
  rm -f "$stamps/build"
fi

# Hash of everything colcon builds from: src/, colcon.meta, and config/ (installed into
# biobiped_model's share through a symlink, which find does not follow from src/).
src_hash="$( { find src config colcon.meta -type f -not -path '*/__pycache__/*' -print0 | sort -z | xargs -0 sha256sum; } | sha256sum | cut -c1-16)"
if [ "$(cat "$stamps/build" 2>/dev/null)" != "$src_hash" ] || [ ! -f install/local_setup.bash ]; then
  say "colcon build (src/ changed or never built)"
  set +u
  # shellcheck disable=SC1091
  source "$top/scripts/env.sh" --no-install
  set -u
  if ! colcon --log-base log build --base-paths src --build-base build --install-base install \
      --event-handlers console_direct- console_stderr- console_cohesion- status- summary- \
      > log/colcon-build.txt 2>&1; then
    tail -n 40 log/colcon-build.txt >&2
    say "colcon build failed; the whole output is in log/colcon-build.txt"
    exit 1
  fi
  say "built: $(grep -c 'Finished <<<' log/colcon-build.txt) packages"
  echo "$src_hash" > "$stamps/build"
fi

# 5. Foxglove's own MCAP and ROS 2 message parsers (npm, pinned in tests/foxglove/package-lock.json)
#    for tests/test_foxglove.py: the machine's Node.js and npm, from the npm registry only.
node_hash="$(cat tests/foxglove/package.json tests/foxglove/package-lock.json | sha256sum | cut -c1-16)"
if [ "$(cat "$stamps/node" 2>/dev/null)" != "$node_hash" ] || [ ! -d tests/foxglove/node_modules ]; then
  if command -v npm >/dev/null 2>&1; then
    say "installing Foxglove's parsers for the tests (npm ci in tests/foxglove)"
    if ! npm ci --prefix tests/foxglove --no-audit --no-fund --ignore-scripts --loglevel=error > log/npm-ci.txt 2>&1; then
      tail -n 20 log/npm-ci.txt >&2
      say "npm ci failed; the whole output is in log/npm-ci.txt"
      exit 1
    fi
    echo "$node_hash" > "$stamps/node"
  else
    say "no npm on this machine: tests/test_foxglove.py (Foxglove's own parsers) will fail until Node.js >= 18 is installed"
  fi
fi

# 6. Chromium for the report's browser test (tests/test_study.py: report.html opened headless, a
#    screenshot taken): Debian's package, where it is missing and apt-get can install it. Where it
#    cannot, the reason is written to log/chromium.txt and the test says it.
if ! command -v chromium >/dev/null 2>&1 && ! command -v chromium-browser >/dev/null 2>&1; then
  if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
    say "installing Debian's chromium for the report's browser test (apt-get; about a minute)"
    if { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium; } \
         > log/apt-chromium.txt 2>&1; then
      rm -f log/chromium.txt
    else
      tail -n 5 log/apt-chromium.txt >&2
      echo "apt-get could not install chromium (log/apt-chromium.txt)" > log/chromium.txt
      say "chromium not installed: $(cat log/chromium.txt)"
    fi
  else
    echo "no chromium, and apt-get is not available to this user (install Debian's chromium)" > log/chromium.txt
    say "chromium missing: $(cat log/chromium.txt)"
  fi
fi
