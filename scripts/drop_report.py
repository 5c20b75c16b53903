#!/usr/bin/env python3
"""Runs the surface-tension drop (preset `drop`) with build/bin/mps-run over sizes and
viscosities and prints the Young-Laplace table of docs/study.md (Markdown). Standard
library only.

  scripts/drop_report.py [--out DIR] [--reuse]

A square of m x m water particles (l0 = 0.5 mm, sigma = 0.0728 N/m, no gravity) turns
round; the pressure of the water within R/2 of its centroid, averaged over the frames
from 0.2 s to 0.4 s, is compared with sigma/R, R the radius of a disc of the square's
area. A run the energy check stopped is marked unstable.
"""
import argparse, glob, json, math, os, subprocess, sys

from mpsf import read_frame

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MPS_RUN = os.path.join(ROOT, "build", "bin", "mps-run")
L0, SIGMA = 0.0005, 0.0728
SIZES = [14, 20, 30, 40]
VISCOSITIES = [2e-4, 1e-4, 5e-5, 3e-5]


def interior_pressure(d, radius, t_from):
    values = []
    for path in sorted(glob.glob(os.path.join(d, "frames", "*.mpsf"))):
        t, x, z, p, kind = read_frame(path)
        if t < t_from - 1e-9:
            continue
        water = [i for i in range(len(kind)) if kind[i] == 0]
        cx = sum(x[i] for i in water) / len(water)
        cz = sum(z[i] for i in water) / len(water)
        inside = [p[i] for i in water if math.hypot(x[i] - cx, z[i] - cz) < 0.5 * radius]
        values.append(sum(inside) / len(inside))
    return sum(values) / len(values) if values else float("nan")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "drop"))
    ap.add_argument("--reuse", action="store_true")
    args = ap.parse_args()
    print("| nu (m^2/s) | " + " | ".join(
        "%d x %d (R = %.1f mm)" % (m, m, 1000 * m * L0 / math.sqrt(math.pi)) for m in SIZES) + " |")
    print("|---|" + "---|" * len(SIZES))
    for nu in VISCOSITIES:
        cells = []
        for m in SIZES:
            d = os.path.join(args.out, "m%d-nu%g" % (m, nu))
            side = m * L0
            if not (args.reuse and os.path.exists(os.path.join(d, "result.json"))):
                subprocess.run([MPS_RUN, "drop", "--out", d,
                                "--set", "geometry.column_width=%g" % side,
                                "--set", "geometry.column_height=%g" % side,
                                "--set", "geometry.tank_length=%g" % (3 * side),
                                "--set", "geometry.tank_height=%g" % (3 * side),
                                "--set", "fluid.water_viscosity=%g" % nu,
                                "--set", "time.end=0.4"], check=True, stdout=subprocess.DEVNULL)
            r = json.load(open(os.path.join(d, "result.json")))
            radius = side / math.sqrt(math.pi)
            if not r["stable"]:
                cells.append("unstable at %.2f s" % r["stable_until"])
                continue
            jump = interior_pressure(d, radius, 0.2)
            cells.append("%+.1f %%" % (100 * (jump / (SIGMA / radius) - 1)))
        print("| %g | %s |" % (nu, " | ".join(cells)))


if __name__ == "__main__":
    sys.exit(main())
