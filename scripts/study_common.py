"""What the study scripts (study_report.py, stability_campaign.py) share: the binary they
run, the six kernels and three closures of the study, and the --closures option.
Standard library only."""
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# MPS_RUN in the environment names another binary (e.g. a copy, so that a rebuild during a
# long campaign or a screen does not change the runs under way).
MPS_RUN = os.environ.get("MPS_RUN", os.path.join(ROOT, "build", "bin", "mps-run"))
KERNELS = ["KF1", "KF2", "KF3", "KF4", "KF5", "KF6"]
CLOSURES = ["none", "constant", "mixing-length"]


def add_closures_argument(ap, help=None):
    """--closures: a comma-separated subset of CLOSURES (all three by default)."""
    ap.add_argument("--closures", default=",".join(CLOSURES), help=help)


def closures_of(ap, value):
    """The closures --closures names, in its order; an argparse error names a bad one."""
    closures = value.split(",")
    if not value or any(c not in CLOSURES for c in closures):
        ap.error("--closures: a comma-separated subset of " + ",".join(CLOSURES))
    return closures
