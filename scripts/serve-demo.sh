#!/usr/bin/env bash
# Starts mps-server (build/bin) on 127.0.0.1:8080 with data in ./data, queues the demo
# dam break if the store has no job yet, prints the viewer's address, and stays in the
# foreground (Ctrl-C stops the server; jobs and results stay in ./data).
#   scripts/serve-demo.sh [--port N] [any other mps-server flag]
set -euo pipefail
cd "$(dirname "$0")/.."
PORT=8080
args=("$@")
for ((i = 0; i < ${#args[@]}; i++)); do
  [[ "${args[$i]}" == "--port" ]] && PORT="${args[$((i + 1))]}"
done
build/bin/mps-server --data data --web web "$@" &
SERVER=$!
trap 'kill $SERVER 2>/dev/null; wait $SERVER 2>/dev/null' INT TERM
API="http://127.0.0.1:$PORT"
for _ in $(seq 1 50); do
  curl -fs "$API/api/health" >/dev/null 2>&1 && break
  sleep 0.2
done
AUTH=()
[[ -n "${MPS_API_TOKEN:-}" ]] && AUTH=(-H "Authorization: Bearer $MPS_API_TOKEN")
job=$(curl -fs "$API/api/jobs?limit=1" | sed -n 's/.*"id": *"\([^"]*\)".*/\1/p' | head -n1)
if [[ -z "$job" ]]; then
  job=$(curl -fs -X POST "$API/api/jobs" -H 'Content-Type: application/json' "${AUTH[@]}" \
        -d '{"preset": "dam-break", "params": {"time": {"end": 1.0}}}' |
        sed -n 's/.*"id": *"\([^"]*\)".*/\1/p' | head -n1)
  echo "Queued the demo dam break: job $job"
fi
echo
echo "  Viewer:  $API/?job=$job"
echo "  API:     $API/api/health   (docs/api.md shows every call with curl)"
echo
wait $SERVER
