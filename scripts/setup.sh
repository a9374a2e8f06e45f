#!/usr/bin/env bash
# Set up graspaff on a fresh Debian 12 machine: system packages (as root), then a virtual
# environment in .venv with graspaff, its plugins and the test tools.  Safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  # Debian's python3 needs python3-venv for `python3 -m venv`.
  if ! python3 -c "import ensurepip, venv" 2>/dev/null; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv
  fi
  for script in plugins/*/scripts/install-system-deps.sh; do
    [ -f "$script" ] && bash "$script"
  done
fi

python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
# torch 2.13.0 is the CPU build; an unpinned torch would pull a multi-GB CUDA build.
.venv/bin/python -m pip install --quiet torch==2.13.0
.venv/bin/python -m pip install --quiet -e '.[test,sim,perception]'
# All plugins in one call, so that one plugin's dependency on another resolves locally.
plugins=()
for plugin in plugins/*/; do
  [ -f "$plugin/pyproject.toml" ] && plugins+=(-e "$plugin")
done
[ ${#plugins[@]} -gt 0 ] && .venv/bin/python -m pip install --quiet "${plugins[@]}"
echo "graspaff is set up in .venv"
