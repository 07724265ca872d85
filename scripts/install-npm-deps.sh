#!/usr/bin/env bash
# Installs the npm packages semfuse uses, exactly as each folder's package-lock.json pins
# them, from the npm registry:
#   tests/mcap_node  @mcap/core and the ROS 2 CDR decoder: the MCAP checks by independent tools
#   viewer           three (embedded into the 3D viewer's pages at build time) and
#                    playwright-core (drives Debian's chromium in the viewer's browser test;
#                    no browser is downloaded: install scripts are not run)
# Idempotent: nothing is fetched for a folder whose node_modules matches its lock file.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
if ! command -v npm >/dev/null; then
  echo "install-npm-deps: npm not found (scripts/install-deps.sh installs Debian's nodejs and npm)" >&2
  exit 1
fi
for dir in "$root/tests/mcap_node" "$root/viewer"; do
  name=${dir#"$root"/}
  stamp="$dir/node_modules/.semfuse-lock.json"  # the lock file the last npm ci installed
  if [ -f "$stamp" ] && cmp -s "$stamp" "$dir/package-lock.json"; then
    echo "install-npm-deps: $name is up to date"
    continue
  fi
  echo "install-npm-deps: npm ci in $name"
  PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 npm ci --prefix "$dir" --no-audit --no-fund --ignore-scripts
  cp "$dir/package-lock.json" "$stamp"
done
