"""Every ROI of the shared RT plan meshed with the defaults: time, memory,
faces, and the pixel size and levels the data chose.

    python benchmarks/plan.py [--plan PATH] [--roi NAME ...] [--half] [--whole]

Each ROI runs as ``reconstruct mesh PLAN --roi NAME -o x.stl`` in a fresh
process, one after another (each uses the machine's cores for its own
work). Memory is the peak of the summed PSS of the process and its
workers, from a second run of the same command (``_timing.command``: the
sampling would slow the timed one).

``--half``: each ROI again at half the chosen pixel size (the same
levels), and the difference of the two volumes: the accuracy check of the
default pixel size. ``--whole``: the whole plan in one command
(``reconstruct mesh PLAN -o plan.glb``, every ROI).
"""

import argparse
import pathlib
import re
import sys
import tempfile

sys.path.insert(0, str(pathlib.Path(__file__).parent))

from _timing import command, machine  # noqa: E402

PLAN = pathlib.Path(__file__).resolve().parents[1] / "tests" / "data" / "rtss-anonymised-plan.dcm"
MESHABLE = ["BODY", "Borders", "Breast", "Heart", "Lt Lung", "Nodes", "Scar", "Tumor Bed", "Tumor Bed Block"]


def mesh(plan, roi, out, *options):
    seconds, peak, stdout, stderr = command(
        [sys.executable, "-m", "reconstruct", "mesh", str(plan), "--roi", roi, "-o", str(out), "--force",
         *map(str, options)])
    faces, volume = re.search(r": (\d+) faces, .*?volume ([\d.e+-]+)", stdout).groups()
    pixel = re.search(r"pixel size ([\d.e+-]+)", stderr)
    levels = re.search(r"^levels (\d+)", stderr, re.M)
    return {"seconds": seconds, "peak_mb": peak, "faces": int(faces), "volume": float(volume),
            "pixel": float(pixel.group(1)) if pixel else None, "levels": int(levels.group(1)) if levels else None}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--plan", default=str(PLAN))
    ap.add_argument("--roi", action="append")
    ap.add_argument("--half", action="store_true")
    ap.add_argument("--whole", action="store_true")
    args = ap.parse_args()
    print(machine())
    head = f"{'ROI':<16} {'pixel':>6} {'levels':>6} {'s':>7} {'peak MiB':>9} {'faces':>9} {'volume':>12}"
    print(head + (f" {'half: pixel':>11} {'levels':>6} {'s':>7} {'volume':>12} {'diff %':>7}" if args.half else ""))
    total = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "x.stl"
        for roi in args.roi or MESHABLE:
            r = mesh(args.plan, roi, out)
            total += r["seconds"]
            line = (f"{roi:<16} {r['pixel']:>6g} {r['levels']:>6} {r['seconds']:>7.1f} {r['peak_mb']:>9.0f} "
                    f"{r['faces']:>9} {r['volume']:>12.6g}")
            if args.half:
                h = mesh(args.plan, roi, out, "--pixel-size", r["pixel"] / 2, "--levels", r["levels"],
                         "--max-memory", "22GB")
                line += (f" {r['pixel'] / 2:>11g} {r['levels']:>6} {h['seconds']:>7.1f} {h['volume']:>12.6g} "
                         f"{100 * (r['volume'] / h['volume'] - 1):>7.2f}")
            print(line, flush=True)
        print(f"{'sum of ROIs':<16} {'':>6} {'':>6} {total:>7.1f}")
        if args.whole:
            seconds, peak, _, _ = command([sys.executable, "-m", "reconstruct", "mesh", args.plan, "-o",
                                           str(pathlib.Path(tmp) / "plan.glb"), "--force"])
            print(f"{'whole plan':<16} {'':>6} {'':>6} {seconds:>7.1f} {peak:>9.0f}")


if __name__ == "__main__":
    main()
