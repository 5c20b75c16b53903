#!/usr/bin/env bash
# Installs every build and test dependency from Debian's packages (Debian 12, as root).
# Usage: scripts/install-deps.sh [--browser] [--cluster]
#   --browser adds chromium for the viewer tests; --cluster slurm-wlm and munge for the
#   slurm executor's tests (a one-node cluster: scripts/slurm_cluster.sh).
set -euo pipefail
PKGS=(libeigen3-dev libsuitesparse-dev libcpp-httplib-dev nlohmann-json3-dev
      libsqlite3-dev catch2 cmake g++ pkg-config make curl sqlite3 python3
      clang-format git)
# --browser: what the viewer's browser tests need (Node.js only if none is installed).
for flag in "$@"; do
  case "$flag" in
    --browser)
      PKGS+=(chromium)
      command -v node >/dev/null 2>&1 || PKGS+=(nodejs)
      command -v npm >/dev/null 2>&1 || PKGS+=(npm)
      ;;
    --cluster) PKGS+=(slurm-wlm munge) ;;
    *) echo "install-deps.sh: unknown option $flag" >&2; exit 2 ;;
  esac
done
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  SUDO=""; [[ $(id -u) -ne 0 ]] && SUDO="sudo"
  $SUDO apt-get update
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends "${missing[@]}"
fi
