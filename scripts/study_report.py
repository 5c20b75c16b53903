#!/usr/bin/env python3
"""Runs the kernel x closure study and the closure comparison with build/bin/mps-run and
prints the tables of docs/study.md (Markdown). Standard library only.

  scripts/study_report.py [--out DIR] [--reuse]

1. The study's Table 3 at its own resolution (preset dam-break-paper: l0 = 16 mm,
   re = 1.6 l0, water and air, to 4 s), once with the paper's fixed dt = 3 ms, once
   with the Courant-limited step, and once with the paper's dt at the usual radii.
2. The three closures on the two-phase dam break at L/20 (preset dam-break-air) to 1 s:
   the free-surface particle count over time (the study's Fig. 3) and the front against
   Martin & Moyce.
"""
import argparse, csv, json, os, subprocess, sys, time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MPS_RUN = os.path.join(ROOT, "build", "bin", "mps-run")
PAPER = os.path.join(ROOT, "tests", "data", "paper_table3_stable_duration.csv")
KERNELS = ["KF1", "KF2", "KF3", "KF4", "KF5", "KF6"]
CLOSURES = ["none", "constant", "mixing-length"]


def study(out, sets, reuse):
    if not (reuse and os.path.exists(os.path.join(out, "study.csv"))):
        t0 = time.time()
        cmd = [MPS_RUN, "study", "--base", "dam-break-paper", "--vary",
               "kernel=" + ",".join(KERNELS), "--vary", "turbulence.model=" + ",".join(CLOSURES),
               "--out", out] + sum((["--set", s] for s in sets), [])
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        with open(os.path.join(out, "wall_time_s"), "w") as f:
            f.write("%.1f" % (time.time() - t0))
    rows = list(csv.DictReader(open(os.path.join(out, "study.csv"))))
    wall = float(open(os.path.join(out, "wall_time_s")).read())
    return {(r["kernel"], r["turbulence.model"]): r for r in rows}, wall


def paper_table():
    lines = [l for l in open(PAPER) if not l.startswith("#")]
    return {r["kernel"]: r for r in csv.DictReader(lines)}


def cell(r):
    return "> 4" if r["stable"] == "true" else "%.2f" % float(r["stable_until"])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "study"))
    ap.add_argument("--reuse", action="store_true")
    args = ap.parse_args()
    paper = paper_table()
    usual = ["mps.radius_number_density=3.1", "mps.radius_gradient=2.1",
             "mps.radius_laplacian=3.1"]
    runs = [("fixed dt = 3 ms (the paper's)", "fixed", []),
            ("Courant-limited dt (C = 0.2)", "courant", ["time.dt=null"]),
            ("fixed dt = 3 ms, usual radii (3.1 / 2.1 / 3.1 l0)", "fixed-usual-radii", usual)]
    for title, name, sets in runs:
        table, wall = study(os.path.join(args.out, name), sets, args.reuse)
        print("### Stable duration (s), %s\n" % title)
        print("| kernel | none: ours | none: paper | constant: ours | constant: paper |"
              " mixing length: ours | mixing length: paper |")
        print("|---|---|---|---|---|---|---|")
        for k in KERNELS:
            p = paper[k]
            print("| %s | %s | %s | %s | %s | %s | %s |" % (
                k, cell(table[(k, "none")]), p["inviscid"], cell(table[(k, "constant")]),
                p["constant"], cell(table[(k, "mixing-length")]), p["mixing_length"]))
        print("\nWall time of the 18 runs: %.1f s. Reasons:\n" % wall)
        reasons = {}
        for (k, c), r in sorted(table.items()):
            if r["instability_reason"]:
                key = r["instability_reason"].split(" grew")[0].split(" (")[0]
                reasons.setdefault(key, []).append("%s/%s" % (k, c))
        for key, who in reasons.items():
            print("- %s: %s" % (key, ", ".join(who)))
        print()
    print("### Closures on the two-phase dam break at L/20 (dam-break-air), to 1 s\n")
    stats = {}
    results = {}
    for c in CLOSURES:
        d = os.path.join(args.out, "air-" + c)
        if not (args.reuse and os.path.exists(os.path.join(d, "result.json"))):
            subprocess.run([MPS_RUN, "dam-break-air", "--out", d, "--set",
                            "turbulence.model=" + c, "--set", "time.end=1.0", "--set",
                            "stability.stop_when_unstable=false", "--set",
                            "output.frame_interval=0.05"], check=True, stdout=subprocess.DEVNULL)
        stats[c] = list(csv.DictReader(open(os.path.join(d, "stats.csv"))))
        results[c] = json.load(open(os.path.join(d, "result.json")))
    print("Free-surface water particles (the study's Fig. 3), at the first row at or after t:\n")
    print("| t (s) | " + " | ".join(CLOSURES) + " |")
    print("|---|" + "---|" * len(CLOSURES))
    for t in [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]:
        cells = []
        for c in CLOSURES:
            row = next((r for r in stats[c] if float(r["t"]) >= t - 1e-9), stats[c][-1])
            cells.append(row["free_surface_count"])
        print("| %.1f | %s |" % (t, " | ".join(cells)))
    print("\n| closure | stable | stable until (s) | mean free-surface count | front mean abs "
          "error vs Martin & Moyce | steps | wall time (s) |")
    print("|---|---|---|---|---|---|---|")
    for c in CLOSURES:
        r = results[c]
        fe = r["front_error"]
        print("| %s | %s | %.3g | %.1f | %s | %d | %.1f |" % (
            c, "yes" if r["stable"] else "no", r["stable_until"], r["mean_free_surface_count"],
            "-" if fe is None else "%.1f %%" % (100 * fe), r["steps"], r["wall_time_s"]))


if __name__ == "__main__":
    sys.exit(main())
