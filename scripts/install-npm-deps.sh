#!/usr/bin/env bash
# Installs the npm packages of the MCAP checks by independent tools (tests/mcap_node:
# @mcap/core and the ROS 2 CDR decoder), exactly as its package-lock.json pins them, from the
# npm registry. Idempotent: nothing is fetched when node_modules matches the lock file.
set -euo pipefail
dir="$(cd "$(dirname "$0")/.." && pwd)/tests/mcap_node"
if ! command -v npm >/dev/null; then
  echo "install-npm-deps: npm not found (scripts/install-deps.sh installs Debian's nodejs and npm)" >&2
  exit 1
fi
stamp="$dir/node_modules/.semfuse-lock.json"  # the lock file the last npm ci installed
if [ -f "$stamp" ] && cmp -s "$stamp" "$dir/package-lock.json"; then
  echo "install-npm-deps: tests/mcap_node is up to date"
  exit 0
fi
echo "install-npm-deps: npm ci in tests/mcap_node"
npm ci --prefix "$dir" --no-audit --no-fund --ignore-scripts
cp "$dir/package-lock.json" "$stamp"
