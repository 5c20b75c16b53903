#!/usr/bin/env bash
# Installs what is needed, builds, and runs the demo dam break.
# With the job service built (build/bin/mps-server), starts it on 127.0.0.1:8080 with the
# demo job queued; otherwise runs the demo with mps-run into out/demo.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh
if [[ -x build/bin/mps-server && -f scripts/serve-demo.sh ]]; then
  exec scripts/serve-demo.sh "$@"
fi
build/bin/mps-run dam-break --out out/demo
echo "Demo dam break written to $(pwd)/out/demo: stats.csv, result.json, frames/*.mpsf,"
echo "and frames.pvd (open it in ParaView)."
