"""Every scheme on every analytic shape: the measurements the default scheme
is chosen by.

    python benchmarks/schemes.py [--pixel 0.005] [--shapes ball,tube]
        [--schemes linear,chaikin,...] [--out folder [--reuse]]

For each shape of ``reconstruct.analytic.SHAPES``, at its default spacing,
one ``reconstruct compare`` run with every scheme (default levels, closing
ends) writes a report; the table gives, per shape and scheme:

- ``truth``: the maximal section error over the interior, against the
  exact sections;
- ``mesh``: the mesh's Hausdorff distance to the true surface over the
  interior;
- ``fid``: the largest distance between an input section and the mesh's
  cross-section at its z (0 for an interpolating scheme);
- ``bodies``: the mesh's connected surfaces, against the truth's;
- ``vol %``: the volume error against the exact volume, where the shape
  has one.

An empty refined section (signed distances break a thin tilted tube
apart) counts as an infinite section error. ``--reuse`` reads the reports
that ``--out`` already holds instead of running again.

The summary gives, for each scheme, its worst ratio over the shapes of
its interior section error to the best scheme's on that shape (the
criterion of the default), and the shapes where its body count is wrong.
"""

import argparse
import json
import math
import pathlib
import subprocess
import sys
import tempfile

from reconstruct import analytic

SCHEMES = "linear,chaikin,bspline3,cubic,sdf,spline-rows,holder-rows"
# Connected surfaces of the true boundary: the hollow ball's cavity is a
# second surface, the ball beside the first a second body.
TRUTH_SURFACES = {"beside": 2, "hollow": 2}


def run(shape, schemes, pixel, folder, reuse=False):
    data = folder / f"{shape}.json"
    report = folder / shape / "report.json"
    if reuse and report.exists():
        return json.loads(report.read_text())
    subprocess.run([sys.executable, "-m", "reconstruct", "sample", shape, "-o", str(data), "--force",
                    "--pixel-size", str(pixel)], check=True, capture_output=True)
    subprocess.run([sys.executable, "-m", "reconstruct", "compare", str(data), "--schemes", schemes,
                    "--pixel-size", str(pixel), "--report", str(report), "--force", "--quiet"],
                   check=True, capture_output=True)
    return json.loads(report.read_text())


def rows(shape, doc, schemes):
    truth = analytic.shape(shape)
    exact = getattr(truth, "volume_between", None)
    volume = exact(*truth.z_range) if exact else None
    # One structure, keyed by scheme (by the structure's name when one
    # scheme ran), in the order of the comparison's rows and the schemes.
    for scheme, row, s in zip(schemes.split(","), doc["comparison"], doc["structures"].values()):
        rec = s["reconstruction"]
        mesh = rec["mesh"]
        yield {
            "shape": shape, "scheme": scheme,
            "truth": _or_inf(row["truth_max_interior"]),
            "mesh": row["mesh_hausdorff_interior"],
            "fid": rec["input_fidelity"]["max"],
            "bodies": mesh["components"], "truth_bodies": TRUTH_SURFACES.get(shape, 1),
            "vol": 100.0 * (mesh["volume"] / volume - 1.0) if volume else None,
        }


def _or_inf(v):
    return math.inf if v is None else v


def fmt(v, spec=".4f"):
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return "empty"
    return format(v, spec)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pixel", type=float, default=0.005)
    ap.add_argument("--shapes", default=",".join(analytic.SHAPES))
    ap.add_argument("--schemes", default=SCHEMES)
    ap.add_argument("--out", type=pathlib.Path)
    ap.add_argument("--reuse", action="store_true")
    args = ap.parse_args()
    table = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.out or pathlib.Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        print("| shape | scheme | truth | mesh | fid | bodies | vol % |")
        print("|---|---|---|---|---|---|---|")
        for shape in args.shapes.split(","):
            for r in rows(shape, run(shape, args.schemes, args.pixel, folder, args.reuse), args.schemes):
                table.append(r)
                print(f"| {shape} | {r['scheme']} | {fmt(r['truth'])} | {fmt(r['mesh'])} | {fmt(r['fid'])} | "
                      f"{r['bodies']} ({r['truth_bodies']}) | {fmt(r['vol'], '+.2f')} |", flush=True)
    best = {}
    for r in table:
        if math.isfinite(r["truth"]):
            best[r["shape"]] = min(best.get(r["shape"], math.inf), r["truth"])
    print("\n| scheme | worst truth / best | on | wrong bodies | max fid |")
    print("|---|---|---|---|---|")
    for scheme in args.schemes.split(","):
        mine = [r for r in table if r["scheme"] == scheme]
        ratios = [(r["truth"] / best[r["shape"]] if math.isfinite(r["truth"]) else math.inf, r["shape"])
                  for r in mine]
        worst = max(ratios)
        wrong = [r["shape"] for r in mine if r["bodies"] != r["truth_bodies"]]
        print(f"| {scheme} | {fmt(worst[0], '.2f')} | {worst[1]} | {', '.join(wrong) or '-'} | "
              f"{fmt(max(r['fid'] for r in mine))} |")


if __name__ == "__main__":
    main()
