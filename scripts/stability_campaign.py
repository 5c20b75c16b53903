#!/usr/bin/env python3
"""The two-phase stability campaign of docs/study.md: the K&O dam break with air
(preset dam-break-air: L/20, usual radii 3.1 / 2.1 / 3.1 l0, density ratio 1000 : 1.2) for
six kernels x three closures x three nudged Courant numbers (C = 0.19 / 0.2 / 0.21), to
4 s: 54 runs. Prints the matrix (each cell: the stable durations of its three runs) and
how many of the 54 stayed stable, as Markdown. Standard library only.

  scripts/stability_campaign.py [--out DIR] [--reuse] [--end 4] [--jobs 2]
                                [--closures none,constant,mixing-length]
                                [--set key=value ...]    (the scheme under test)

--closures runs a subset (a change that leaves the inviscid runs bit for bit, such as
the viscous term's, needs only the viscous cells rerun).

The runs go through `build/bin/mps-run study` (one thread a run, --jobs at a time).
Run it alone on the machine if the wall times matter.
"""
import argparse, csv, os, subprocess, sys, time

from study_common import KERNELS, MPS_RUN, ROOT, add_closures_argument, closures_of

COURANT = ["0.19", "0.2", "0.21"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "campaign"))
    ap.add_argument("--reuse", action="store_true")
    ap.add_argument("--end", default="4")
    ap.add_argument("--jobs", default="2")
    ap.add_argument("--base", default="dam-break-air")
    ap.add_argument("--courant", default=",".join(COURANT))
    add_closures_argument(ap)
    ap.add_argument("--set", action="append", default=[])
    a = ap.parse_args()
    closures = closures_of(ap, a.closures)
    study_csv = os.path.join(a.out, "study.csv")
    if not (a.reuse and os.path.exists(study_csv)):
        t0 = time.time()
        cmd = [MPS_RUN, "study", "--base", a.base,
               "--vary", "kernel=" + ",".join(KERNELS),
               "--vary", "turbulence.model=" + ",".join(closures),
               "--vary", "time.courant=" + a.courant,
               "--set", "time.end=" + a.end, "--set", "threads=1",
               "--set", "output.frame_interval=0.5",
               "--jobs", a.jobs, "--out", a.out] + sum((["--set", s] for s in a.set), [])
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        with open(os.path.join(a.out, "wall_time_s"), "w") as f:
            f.write("%.0f" % (time.time() - t0))
    rows = list(csv.DictReader(open(study_csv)))
    end = float(a.end)
    cells, stable = {}, 0
    for r in rows:
        ok = r["stable"] == "true"
        stable += ok
        v = end if ok else float(r["stable_until"])
        cells.setdefault((r["kernel"], r["turbulence.model"]), []).append((r["time.courant"], v))
    text = lambda v: (">%g" % end) if v >= end else "%.2f" % v
    print("scheme: %s" % (" ".join(a.set) or "(defaults)"))
    print()
    print("| kernel | " + " | ".join(closures) + " |")
    print("|---|" + "---|" * len(closures))
    for k in KERNELS:
        out = []
        for c in closures:
            runs = sorted(cells.get((k, c), []))
            out.append(" / ".join(text(v) for _, v in runs) if runs else "-")
        print("| %s | %s |" % (k, " | ".join(out)))
    print()
    wall = open(os.path.join(a.out, "wall_time_s")).read().strip() \
        if os.path.exists(os.path.join(a.out, "wall_time_s")) else "?"
    print("%d of %d runs stable to %g s (cells: C = %s); wall time %s s." %
          (stable, len(rows), end, " / ".join(a.courant.split(",")), wall))


if __name__ == "__main__":
    main()
