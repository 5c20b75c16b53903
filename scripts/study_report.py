#!/usr/bin/env python3
"""Runs the kernel x closure study and the closure comparison with build/bin/mps-run and
prints the tables of docs/study.md (Markdown). Standard library only.

  scripts/study_report.py [--out DIR] [--reuse] [--only paper|closures] [--set KEY=VALUE]
                          [--closures none,constant,mixing-length]

1. The study's Table 3 at its own resolution (preset dam-break-paper: l0 = 16 mm,
   re = 1.6 l0, water and air, to 4 s), once with the paper's fixed dt = 3 ms, once
   with the Courant-limited step, once with the paper's dt at the usual radii, once with
   the paper-faithful pressure update (Jacobi sweeps), once with the engine's default
   scheme instead of the preset's (smoothed interface, air-only shifting), and with the
   density source's relaxation factor at 0.02, 0.01 and 0.005 instead of 0.2 (with the
   fixed and the Courant-limited step), and still water at the set-up for each
   relaxation: what a softer pressure costs.
2. The three closures on the two-phase dam break at L/20 (preset dam-break-air) to 1 s,
   each at C = 0.19, 0.2 and 0.21: how long each stays stable, the free-surface particle
   count over time (the study's Fig. 3), the front against Martin & Moyce and against the
   single-phase front of the same closure. --set (repeatable) adds a setting to every run
   of part 2, both phases (a screen: use its own --out), and --closures runs some of the
   three closures only; docs/study.md's L/40 rows are
   --only closures --set particle_spacing=0.00365 --set time.end=0.45 --set threads=1.
Every cell of 1 is run at three nudged steps too: the stable duration is chaotic.
MPS_RUN in the environment names another binary (a screen build, say).
"""
import argparse, csv, json, os, subprocess, sys, time

from validation_report import front_at, load_stats

from study_common import CLOSURES, KERNELS, MPS_RUN, ROOT, add_closures_argument, closures_of

PAPER = os.path.join(ROOT, "web", "data", "paper_table3_stable_duration.csv")


def study(out, sets, vary, reuse):
    if not (reuse and os.path.exists(os.path.join(out, "study.csv"))):
        t0 = time.time()
        cmd = [MPS_RUN, "study", "--base", "dam-break-paper", "--vary",
               "kernel=" + ",".join(KERNELS), "--vary", "turbulence.model=" + ",".join(CLOSURES),
               "--vary", vary, "--out", out] + sum((["--set", s] for s in sets), [])
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        with open(os.path.join(out, "wall_time_s"), "w") as f:
            f.write("%.1f" % (time.time() - t0))
    rows = list(csv.DictReader(open(os.path.join(out, "study.csv"))))
    wall = float(open(os.path.join(out, "wall_time_s")).read())
    table = {}
    for r in rows:
        table.setdefault((r["kernel"], r["turbulence.model"]), []).append(r)
    return table, wall, len(rows)


def paper_table():
    lines = [l for l in open(PAPER) if not l.startswith("#")]
    return {r["kernel"]: r for r in csv.DictReader(lines)}


def cell(runs):
    """The stable duration over the step variants: one value, or min-max when they differ."""
    vals = sorted(4.0 if r["stable"] == "true" else float(r["stable_until"]) for r in runs)
    text = lambda v: ">4" if v >= 4.0 else "%.2f" % v
    lo, hi = vals[0], vals[-1]
    return text(lo) if text(lo) == text(hi) else "%s to %s" % (text(lo), text(hi))


def still_water(out, reuse):
    """What a smaller relaxation costs: still water (preset hydrostatic, one phase, 0.1 m
    deep) at the paper's set-up (l0 = 16 mm, re = 1.6 l0, the density source, the preset
    dam-break-paper's interface, gradient and shifting), to 4 s, with the paper's fixed
    dt = 3 ms and with the Courant-limited step."""
    print("### Still water at the study's set-up, by mps.relaxation\n")
    print("| mps.relaxation | step | top of the water at t = 0 (m) | lowest over 4 s (m) |"
          " mean over 2-4 s (change) | kinetic energy, mean over 2-4 s (J/m) |")
    print("|---|---|---|---|---|---|")
    for step, dt in [("dt = 3 ms", "0.003"), ("Courant", "null")]:
        for relax in ["0.2", "0.02", "0.01", "0.005"]:
            d = os.path.join(out, "still-water-relaxation-%s%s" % (
                relax, "" if dt == "0.003" else "-courant"))
            if not (reuse and os.path.exists(os.path.join(d, "stats.csv"))):
                sets = ["particle_spacing=0.016", "mps.radius_number_density=1.6",
                        "mps.radius_gradient=1.6", "mps.radius_laplacian=1.6",
                        "mps.relaxation=" + relax, "mps.pressure_source=density",
                        "time.dt=" + dt, "mps.gradient=standard", "mps.surface_pressure=zero",
                        "mps.interface=harmonic", "mps.shifting=all", "time.end=4",
                        "threads=1", "output.frame_interval=0"]
                subprocess.run([MPS_RUN, "hydrostatic", "--out", d] +
                               sum((["--set", x] for x in sets), []),
                               check=True, stdout=subprocess.DEVNULL)
            rows = load_stats(d)
            h = [r["column_height"] for r in rows]
            late = [r for r in rows if r["t"] >= 2.0]
            mean_h = sum(r["column_height"] for r in late) / len(late)
            mean_ke = sum(r["kinetic_energy"] for r in late) / len(late)
            print("| %s | %s | %.4f | %.4f | %.4f (%+.1f %%) | %.2e |" % (
                relax, step, h[0], min(h), mean_h, 100 * (mean_h / h[0] - 1), mean_ke))
    print()


def step_suffix(cn):
    """The run folders' suffix of part 2's nudged steps (none for the preset's C = 0.2)."""
    return "" if cn == "0.2" else "-C" + cn


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "study"))
    ap.add_argument("--reuse", action="store_true")
    ap.add_argument("--only", choices=["paper", "closures"],
                    help="run and print part 1 (the study's set-up) or part 2 (the closures "
                         "on dam-break-air) only")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="add a setting to every run of part 2 (two phases and one)")
    add_closures_argument(ap, help="part 2's closures, a comma-separated subset (a screen of one)")
    args = ap.parse_args()
    closures = closures_of(ap, args.closures)
    paper = paper_table()
    usual = ["mps.radius_number_density=3.1", "mps.radius_gradient=2.1",
             "mps.radius_laplacian=3.1"]
    # Each cell is run three times with the step nudged by -/+ 3 % (fixed) or -/+ 10 %
    # (Courant number): the stable duration is chaotic, and one run says little.
    fixed = "time.dt=0.0029,0.003,0.0031"
    courant = "time.courant=0.18,0.2,0.22"
    runs = [("fixed dt = 2.9 / 3 / 3.1 ms (the paper's 3 ms)", "fixed", [], fixed),
            ("Courant-limited dt, C = 0.18 / 0.2 / 0.22", "courant", ["time.dt=null"], courant),
            ("fixed dt = 2.9 / 3 / 3.1 ms, usual radii (3.1 / 2.1 / 3.1 l0)",
             "fixed-usual-radii", usual, fixed),
            ("fixed dt = 2.9 / 3 / 3.1 ms, the paper-faithful pressure update "
             "(solver.kind = jacobi-sweeps, 20 sweeps)", "fixed-jacobi",
             ["solver.kind=jacobi-sweeps"], fixed),
            ("fixed dt = 2.9 / 3 / 3.1 ms, the engine's default scheme (smoothed interface, "
             "shifting of the air only)", "fixed-default-scheme",
             ["mps.interface=smoothed", "mps.shifting=air"], fixed)]
    # The density source's relaxation factor (the preset's 0.2) is what decides the
    # set-up's stability (docs/study.md, session 12): the same matrix at smaller ones.
    for relax in ["0.02", "0.01", "0.005"]:
        runs.append(("fixed dt = 2.9 / 3 / 3.1 ms, mps.relaxation = %s (the preset's 0.2)"
                     % relax, "fixed-relaxation-" + relax, ["mps.relaxation=" + relax], fixed))
    runs.append(("fixed dt = 2.9 / 3 / 3.1 ms, the paper-faithful pressure update with "
                 "mps.relaxation = 0.005", "fixed-jacobi-relaxation-0.005",
                 ["solver.kind=jacobi-sweeps", "mps.relaxation=0.005"], fixed))
    for relax in ["0.02", "0.01", "0.005"]:
        runs.append(("Courant-limited dt, C = 0.18 / 0.2 / 0.22, mps.relaxation = %s" % relax,
                     "courant-relaxation-" + relax, ["time.dt=null", "mps.relaxation=" + relax],
                     courant))
    for title, name, sets, vary in runs if args.only != "closures" else []:
        table, wall, count = study(os.path.join(args.out, name), sets, vary, args.reuse)
        print("### Stable duration (s), %s\n" % title)
        print("| kernel | none: ours | none: paper | constant: ours | constant: paper |"
              " mixing length: ours | mixing length: paper |")
        print("|---|---|---|---|---|---|---|")
        for k in KERNELS:
            p = paper[k]
            print("| %s | %s | %s | %s | %s | %s | %s |" % (
                k, cell(table[(k, "none")]), p["inviscid"], cell(table[(k, "constant")]),
                p["constant"], cell(table[(k, "mixing-length")]), p["mixing_length"]))
        every = [r for v in table.values() for r in v]
        fronts = [float(r["front_error"]) for r in every if r["front_error"]]
        print("\nWall time of the %d runs: %.1f s; stable to 4 s: %d; the front's mean |error| "
              "against Martin & Moyce over the runs %.1f %% (%.1f-%.1f). Reasons:\n" % (
                  count, wall, sum(r["stable"] == "true" for r in every),
                  100 * sum(fronts) / max(1, len(fronts)), 100 * min(fronts, default=0),
                  100 * max(fronts, default=0)))
        reasons = {}
        for (k, c), runs_kc in sorted(table.items()):
            for r in runs_kc:
                if r["instability_reason"]:
                    reason = r["instability_reason"]
                    key = ("over 1 % of the water left the tank" if "left the tank" in reason
                           else reason.split(" grew")[0].split(" (")[0])
                    who = reasons.setdefault(key, [])
                    if "%s/%s" % (k, c) not in who:
                        who.append("%s/%s" % (k, c))
        for key, who in reasons.items():
            print("- %s: %s" % (key, ", ".join(who)))
        print()
    if args.only != "closures":
        still_water(args.out, args.reuse)
    if args.only == "paper":
        return 0
    # The heading names what --set changed of the preset's size and span (a screen at L/40,
    # say: --set particle_spacing=0.00365 --set time.end=0.45).
    given = dict(kv.split("=", 1) for kv in args.set if "=" in kv)
    size = ("l0 = %s m" % given["particle_spacing"] if "particle_spacing" in given else "L/20")
    end = given.get("time.end", "1")
    print("### Closures on the two-phase dam break at %s (dam-break-air), to %s s\n" % (size, end))
    span = ">" + end  # a run stable to its end
    # Each closure at C = 0.19, 0.2 (the preset's) and 0.21.
    variants = ["0.19", "0.2", "0.21"]
    stats, results = {}, {}
    for c in closures:
        for cn in variants:
            d = os.path.join(args.out, "air-" + c + step_suffix(cn))
            if not (args.reuse and os.path.exists(os.path.join(d, "result.json"))):
                subprocess.run([MPS_RUN, "dam-break-air", "--out", d, "--set",
                                "turbulence.model=" + c, "--set", "time.end=1.0", "--set",
                                "time.courant=" + cn, "--set",
                                "stability.stop_when_unstable=false", "--set",
                                "output.frame_interval=0"] +
                               [a for kv in args.set for a in ("--set", kv)],
                               check=True, stdout=subprocess.DEVNULL)
            stats[(c, cn)] = list(csv.DictReader(open(os.path.join(d, "stats.csv"))))
            results[(c, cn)] = json.load(open(os.path.join(d, "result.json")))
    stable = {c: [cn for cn in variants if results[(c, cn)]["stable"]] for c in closures}
    print("Stable until (s):\n")
    print("| closure | " + " | ".join("C = " + cn for cn in variants) + " |")
    print("|---|" + "---|" * len(variants))
    for c in closures:
        print("| %s | %s |" % (c, " | ".join(
            span if results[(c, cn)]["stable"] else "%.2f" % results[(c, cn)]["stable_until"]
            for cn in variants)))
    print("\nFree-surface water particles (the study's Fig. 3) at the first row at or after t, "
          "mean over the runs that stayed stable to %s s:\n" % end)
    print("| t (s) | " + " | ".join("%s (%d runs)" % (c, len(stable[c])) for c in closures) + " |")
    print("|---|" + "---|" * len(closures))
    for t in [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]:
        if t > float(end) + 1e-9:
            break  # beyond the runs' end
        cells = []
        for c in closures:
            counts = []
            for cn in stable[c]:
                rows = stats[(c, cn)]
                row = next((r for r in rows if float(r["t"]) >= t - 1e-9), rows[-1])
                counts.append(float(row["free_surface_count"]))
            cells.append("%.0f" % (sum(counts) / len(counts)) if counts else "-")
        print("| %.1f | %s |" % (t, " | ".join(cells)))
    # The two-phase front against the single-phase front of the same closure and step, over
    # the stats rows before the single-phase front comes within 3 l0 of the far wall.
    print("\nThe two-phase front against the single-phase front of the same closure and step, "
          "before the surge reaches the far wall (C = %s):\n" % " / ".join(variants))
    print("| closure | rows compared | mean abs difference | largest difference |")
    print("|---|---|---|---|")
    for c in closures:
        counts, means, largest = [], [], []
        for cn in variants:
            d = os.path.join(args.out, "single-" + c + step_suffix(cn))
            if not (args.reuse and os.path.exists(os.path.join(d, "result.json"))):
                # The two-phase run's own resolved parameters with the air left out, so that
                # only the air differs (the dam-break preset has its own kernel and stabilisers).
                two_params = os.path.join(args.out, "air-" + c + step_suffix(cn), "params.json")
                subprocess.run([MPS_RUN, two_params, "--out", d, "--set", "phases=water"],
                               check=True, stdout=subprocess.DEVNULL)
            one = load_stats(d)
            params = json.load(open(os.path.join(d, "params.json")))
            wall = params["geometry"]["tank_length"] - 3 * params["particle_spacing"]
            two = [{k: float(v) for k, v in r.items()} for r in stats[(c, cn)]]
            diffs = []
            for r in one:
                if r["front_x"] >= wall:
                    break
                x2 = front_at(two, r["t"]) if r["t"] > 0 else None
                if x2 is not None:
                    diffs.append((x2 - r["front_x"]) / r["front_x"])
            counts.append("%d" % len(diffs))
            means.append("%.1f" % (100 * sum(abs(v) for v in diffs) / len(diffs)) if diffs else "-")
            largest.append("%+.1f" % (100 * max(diffs, key=abs)) if diffs else "-")
        print("| %s | %s | %s %% | %s %% |" % (c, " / ".join(counts), " / ".join(means),
                                             " / ".join(largest)))
    print("\n| closure | C | stable until (s) | mean free-surface count | front mean abs error "
          "vs Martin & Moyce | steps | wall time (s) |")
    print("|---|---|---|---|---|---|---|")
    for c in closures:
        for cn in variants:
            r = results[(c, cn)]
            fe = r["front_error"]
            print("| %s | %s | %s | %.1f | %s | %d | %.1f |" % (
                c, cn, span if r["stable"] else "%.3g" % r["stable_until"],
                r["mean_free_surface_count"], "-" if fe is None else "%.1f %%" % (100 * fe),
                r["steps"], r["wall_time_s"]))


if __name__ == "__main__":
    sys.exit(main())
