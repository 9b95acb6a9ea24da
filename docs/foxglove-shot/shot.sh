#!/usr/bin/env bash
# The docs' picture (docs/foxglove-session.png): a recorded session open in Foxglove Studio 1.48.0 (@foxglove/studio-base,
# the last open-source release, from npm) in headless Chromium (Debian's), screenshot to a PNG.
#
#   docs/foxglove-shot/shot.sh RUN_DIR/session.mcap [LAYOUT.json] [OUT.png]
#   env SEEK=0.6 (where in the session, a fraction)  WAIT_MS=15000 (settle time before the shot)
#
# Needs Node.js with npm, and installs Debian's chromium when it is missing (as root). The npm
# packages go to a cache directory outside the repository.
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
MCAP=$(readlink -f "$1")
LAYOUT=$(readlink -f "${2:-$HERE/../../pointing/assets/foxglove-layout-studio-1.48.json}")
OUT=$(readlink -f "${3:-$HERE/../foxglove-session.png}")
WORK=${POINTING_SHOT_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/pointing-foxglove-shot}
mkdir -p "$WORK"
command -v chromium >/dev/null || { apt-get update -q && apt-get install -y -q chromium; }
if [ ! -f "$WORK/node_modules/@foxglove/studio-base/assets/index.js" ]; then
  (cd "$WORK" && { [ -f package.json ] || npm init -y >/dev/null; } &&
   npm install --no-audit --no-fund react@17.0.2 react-dom@17.0.2 playwright-core@1.66.0 @foxglove/studio-base@1.48.0)
fi
NODE_PATH="$WORK/node_modules" node "$HERE/shot.js" "$MCAP" "$LAYOUT" "$OUT" "${SEEK:-0.6}" "${WAIT_MS:-15000}" "$WORK"
