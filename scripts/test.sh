#!/usr/bin/env bash
# The whole test suite from a clean clone: installs the Debian packages, builds, starts a
# one-node Slurm cluster for the slurm executor's tests (stopped at the end), runs every
# test (ctest: the Catch2 suites, then the browser tests when present).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
scripts/install-deps.sh --browser --cluster
scripts/build.sh
CLUSTER_DIR=$(mktemp -d /tmp/mps-slurm-test.XXXXXX)
trap '"$ROOT/scripts/slurm_cluster.sh" stop "$CLUSTER_DIR" || true; rm -rf "$CLUSTER_DIR"' EXIT
eval "$("$ROOT/scripts/slurm_cluster.sh" start "$CLUSTER_DIR")"  # exports SLURM_CONF
cd build
ctest --output-on-failure --timeout 900 -j1
