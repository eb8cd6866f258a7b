#!/usr/bin/env bash
# Runs a command inside the workspace environment (venv, built packages, DDS on loopback).
#   scripts/run.sh python -m pytest tests
#   scripts/run.sh biobiped hop --cycles 2
set -euo pipefail
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
set +u   # colcon's setup scripts read unset variables
# shellcheck disable=SC1091
source "$top/scripts/env.sh"
set -u
if [ "$1" = "biobiped" ]; then
  shift
  exec python -m biobiped_bringup.cli "$@"
fi
exec "$@"
