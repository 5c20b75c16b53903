#!/usr/bin/env python3
"""scripts/slurm_study.py: docs/cluster.md's measurement. The same 18-run study (six
kernels x three closures, the dam-break preset) through mps-server --executor slurm on the
one-node cluster (SLURM_CONF must point at it: scripts/slurm_cluster.sh start) and through
the local executor; prints both Table 3s (stable_until of each cell), whether they agree,
the wall time of each, and the slurm server's own CPU time during its study (user + system
from /proc). Run it alone on the machine.

usage: scripts/slurm_study.py [--end 0.5] [--spacing 0.0146] [--out /tmp/slurm_study]
"""
import argparse
import json
import os
import shutil
import subprocess
import time
import urllib.request

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SERVER = os.path.join(ROOT, "build", "bin", "mps-server")


def request(port, method, path, body=None):
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request("http://127.0.0.1:%d%s" % (port, path), data=data,
                                 method=method, headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=30) as r:
        return json.loads(r.read())


def cpu_seconds(pid):
    with open("/proc/%d/stat" % pid) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    tick = os.sysconf("SC_CLK_TCK")
    return (int(fields[11]) + int(fields[12])) / tick  # utime, stime


def run_study(executor, port, data, body):
    shutil.rmtree(data, ignore_errors=True)
    args = [SERVER, "--port", str(port), "--data", data, "--executor", executor]
    if executor == "local":
        args += ["--workers", "2"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    proc.stdout.readline()  # "mps-server listening on ..."
    try:
        cpu0 = cpu_seconds(proc.pid)
        t0 = time.time()
        sid = request(port, "POST", "/api/studies", body)["id"]
        while True:
            study = request(port, "GET", "/api/studies/" + sid)
            c = study["counts"]
            if c["queued"] == 0 and c["running"] == 0:
                break
            time.sleep(0.5)
        wall = time.time() - t0
        cpu = cpu_seconds(proc.pid) - cpu0
        jobs = {}
        for row in study["table"]["cells"]:
            for cell in row:
                jobs[cell["job_id"]] = request(port, "GET", "/api/jobs/" + cell["job_id"])["result"]
        return study, wall, cpu, jobs
    finally:
        proc.terminate()
        proc.wait()


def cells(study):  # (kernel, closure) -> the cell
    t = study["table"]
    out = {}
    for r, row in zip(t["rows"], t["cells"]):
        for c, cell in zip(t["columns"], row):
            out[(r, c)] = cell
    return t, out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--end", type=float, default=0.5)
    ap.add_argument("--spacing", type=float, default=0.0146)
    ap.add_argument("--out", default="/tmp/slurm_study")
    a = ap.parse_args()
    body = {"base": {"preset": "dam-break",
                     "params": {"particle_spacing": a.spacing, "time": {"end": a.end}}},
            "vary": {"kernel": ["KF1", "KF2", "KF3", "KF4", "KF5", "KF6"],
                     "turbulence.model": ["none", "constant", "mixing-length"]}}
    results, results_of = {}, {}
    for executor, port in (("slurm", 18441), ("local", 18442)):
        study, wall, cpu, jobs = run_study(executor, port, os.path.join(a.out, executor), body)
        results[executor] = (study, wall, cpu)
        results_of[executor] = jobs
        c = study["counts"]
        print("%s: %d succeeded, %d failed, wall %.1f s, server CPU %.2f s" %
              (executor, c["succeeded"], c["failed"], wall, cpu))
    ts, slurm_cells = cells(results["slurm"][0])
    _, local_cells = cells(results["local"][0])
    print("\n| kernel | " + " | ".join(ts["columns"]) + " |")
    print("|---|" + "---|" * len(ts["columns"]))
    agree = True
    for r in ts["rows"]:
        line = []
        for c in ts["columns"]:
            s, l = slurm_cells[(r, c)], local_cells[(r, c)]
            # The cell, and the run's own result (steps, front error) beside the local one.
            same = all(s.get(k) == l.get(k) for k in ("status", "stable", "stable_until"))
            sr, lr = results_of["slurm"][s["job_id"]], results_of["local"][l["job_id"]]
            same = same and all(sr.get(k) == lr.get(k)
                                for k in ("steps", "front_error", "stable_until"))
            agree = agree and same
            line.append("%s, %d steps%s" % (s.get("stable_until"), sr.get("steps", -1),
                                             "" if same else " (local: %s)" % lr))
        print("| %s | %s |" % (r, " | ".join(str(x) for x in line)))
    print("\nthe two tables %s" % ("agree cell for cell" if agree else "DIFFER"))


if __name__ == "__main__":
    main()
