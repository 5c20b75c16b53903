#!/usr/bin/env bash
# The whole test suite from a clean clone: installs the Debian packages, builds, runs
# every test (ctest: the Catch2 suites, then the browser tests when present).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh --browser
scripts/build.sh
cd build
ctest --output-on-failure --timeout 900 -j1
