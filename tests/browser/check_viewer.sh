#!/bin/bash
# The viewer's browser test on a written page: the map's voxel count from `semfuse info`
# (independent of the page's data files), then check_viewer.cjs in headless chromium.
#   check_viewer.sh SEMFUSE VIEWER_DIR [MAP.sfmap]
set -euo pipefail
semfuse=$1
dir=$2
map=${3:-}
voxels=0
if [ -n "$map" ]; then
  voxels=$("$semfuse" info "$map" | sed -n 's/.*, \([0-9][0-9]*\) voxels of .*/\1/p')
  [ -n "$voxels" ] || { echo "check_viewer.sh: semfuse info $map printed no voxel count"; exit 1; }
fi
exec node "$(dirname "$0")/check_viewer.cjs" "$dir" "$voxels"
