"""Hostile inputs against ``--max-memory``: many structures, a grid made
huge by a metadata pixel, a limit that is not one.

    python benchmarks/memory_limits.py [--rois 20,200]

Each case runs ``reconstruct mesh ...`` in a fresh process, in a temporary
folder, and its peak is the largest sum of the PSS of the process and its
workers, sampled every 0.05 s. The cases:

- a slice JSON of two squares 0.01 across, 10 000 apart, whose metadata
  gives a pixel of 0.01 (a grid of 10^12 pixels);
- RTSTRUCTs of ``--rois`` small ROIs (a 20 mm square on two planes
  20 mm apart each), to one STL per ROI and to one GLB, at
  ``--max-memory 1GiB``;
- ``--max-memory inf``.

Prints a Markdown table: the wall time, the peak, the exit code and the
last line of what the command wrote to stderr (a refusal's reason).
"""

import argparse
import json
import pathlib
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(HERE))

from _timing import machine, sampled  # noqa: E402


def run(args):
    """``(seconds, peak MiB, exit code, last line of stderr)`` of a command."""
    t0 = time.perf_counter()
    mib, code, _, stderr = sampled(args, poll=0.05)
    lines = stderr.strip().splitlines()
    return time.perf_counter() - t0, mib, code, lines[-1] if lines else ""


def squares(path, count):
    """An RTSTRUCT of ``count`` ROIs, a 20 mm square on z = 0 and 20 each."""
    from conftest import make_rtstruct
    from shapely.geometry import box

    rois = {f"C{k}": [(z, [box((k % 20) * 30, (k // 20) * 30, (k % 20) * 30 + 20, (k // 20) * 30 + 20).exterior])
                      for z in (0.0, 20.0)] for k in range(count)}
    return make_rtstruct(path, rois)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rois", default="20,200")
    args = ap.parse_args()
    counts = [int(v) for v in args.rois.split(",")]
    command = [sys.executable, "-m", "reconstruct", "mesh"]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        far = tmp / "far.json"
        apart = [{"exterior": [[x, x], [x + 0.01, x], [x + 0.01, x + 0.01], [x, x + 0.01]]} for x in (0, 10000)]
        far.write_text(json.dumps({"metadata": {"pixel_size": 0.01},
                                   "slices": [{"z": z, "polygons": apart} for z in (0, 1)]}))
        cases = [("two squares 10 000 apart, metadata pixel 0.01", [far, "-o", tmp / "far.stl"])]
        for n in counts:
            plan = squares(tmp / f"rois{n}.dcm", n)
            cases.append((f"{n} ROIs, one STL each, `--max-memory 1GiB`",
                          [plan, "-o", tmp / f"r{n}.stl", "--max-memory", "1GiB", "--quiet"]))
            cases.append((f"{n} ROIs, one GLB, `--max-memory 1GiB`",
                          [plan, "-o", tmp / f"r{n}.glb", "--max-memory", "1GiB", "--quiet"]))
        cases.append(("`--max-memory inf`", [far, "-o", tmp / "inf.stl", "--max-memory", "inf"]))
        print(machine())
        print("| case | wall s | peak PSS MiB | exit | stderr |")
        print("|---|---|---|---|---|")
        for name, argv in cases:
            seconds, mib, code, line = run([*command, *map(str, argv)])
            line = line.replace("|", "\\|").replace(str(tmp), "TMP")
            print(f"| {name} | {seconds:.1f} | {mib:.0f} | {code} | {line} |", flush=True)


if __name__ == "__main__":
    main()
