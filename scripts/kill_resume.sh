#!/bin/bash
# scripts/kill_resume.sh [DIR]: docs/reliability.md section 7 at scale. Starts mps-server
# on port 18431 with DIR/data, POSTs a 9,154-particle dam break (0.6 s, a checkpoint every
# 10 s of wall time), kills the server with SIGKILL after 25 s, starts it again, waits for
# the job, then runs the same parameters uninterrupted with mps-run and compares
# stats.csv and every frame file byte for byte. Needs curl, python3 and bc; run it alone
# on the machine (the wall times are part of what it reports).
set -e
ROOT=$(cd "$(dirname "$0")/.." && pwd)
B=$ROOT/build/bin
D=${1:-/tmp/kill_resume}; rm -rf $D; mkdir -p $D
BODY='{"preset":"dam-break","params":{"particle_spacing":0.0025,"time":{"end":0.6},"output":{"frame_interval":0.05,"checkpoint_interval":10}}}'
$B/mps-server --port 18431 --data $D/data --workers 1 > $D/s1.log 2>&1 &
P=$!; sleep 1
T0=$(date +%s.%N)
ID=$(curl -s -X POST -H 'Content-Type: application/json' -d "$BODY" http://127.0.0.1:18431/api/jobs | python3 -c 'import json,sys;print(json.load(sys.stdin)["id"])')
echo "job $ID"
sleep 25
curl -s http://127.0.0.1:18431/api/jobs/$ID | python3 -c 'import json,sys;j=json.load(sys.stdin);print("at kill: status",j["status"],"sim_time",j["sim_time"],"step",j["step"])'
kill -9 $P; wait $P 2>/dev/null || true
TK=$(date +%s.%N)
ls -l --time-style=+%s.%N $D/data/jobs/$ID/checkpoint.bin | awk '{print "checkpoint written at", $6}'
$B/mps-server --port 18431 --data $D/data --workers 1 > $D/s2.log 2>&1 &
P=$!; sleep 0.5
while true; do S=$(curl -s http://127.0.0.1:18431/api/jobs/$ID | python3 -c 'import json,sys;print(json.load(sys.stdin)["status"])'); [ "$S" = succeeded -o "$S" = failed ] && break; sleep 0.5; done
T1=$(date +%s.%N)
echo "status $S; kill at +$(echo "$TK - $T0" | bc) s; done at +$(echo "$T1 - $T0" | bc) s (server wall incl. restart)"
curl -s http://127.0.0.1:18431/api/jobs/$ID | python3 -c 'import json,sys;j=json.load(sys.stdin);r=j.get("result") or {};print("result wall_time_s",r.get("wall_time_s"),"steps",r.get("steps"))'
cat $D/s2.log
kill $P; wait $P 2>/dev/null || true
T2=$(date +%s.%N)
$B/mps-run dam-break --out $D/ref --set particle_spacing=0.0025 --set time.end=0.6 --set output.frame_interval=0.05 --set output.checkpoint_interval=10 --set threads=2 | head -1
T3=$(date +%s.%N)
echo "uninterrupted mps-run: $(echo "$T3 - $T2" | bc) s"
cmp $D/ref/stats.csv $D/data/jobs/$ID/stats.csv && echo "stats.csv IDENTICAL"
n=0; for f in $D/ref/frames/*; do cmp -s $f $D/data/jobs/$ID/frames/$(basename $f) || n=$((n+1)); done; echo "frame files differing: $n of $(ls $D/ref/frames | wc -l)"
