#!/usr/bin/env bash
# ruff over the repository (the pinned version of requirements.in; rules in ruff.toml). Part of `make test`.
set -euo pipefail
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$top"
"$top/.venv/bin/ruff" check --no-cache .
