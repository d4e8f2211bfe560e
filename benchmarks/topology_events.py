"""Where parts split, merge and end, and where a hole closes, between two
sections: the section errors of every scheme beside the signed-distance
blend's, through ``reconstruct`` (ends included), in one run.

    python benchmarks/topology_events.py [--pixel 0.005] [--schemes cubic,linear,sdf] [--jobs N] [--json FILE]

The cases, every section exact (shapely) and given as a mask at ``--pixel``:

- ``touching``: a ball of radius 0.5 at the origin and a small ball of
  radius 0.2 at (0.58, 0, 0.05) that overlaps it, cut every 0.125 from
  z = -0.4375 to 0.4375. The small ball begins at z = -0.15 and merges
  with the large one at z = -0.1255, both between the sections at -0.1875
  and -0.0625; the sections at -0.0625, 0.0625 and 0.1875 are one part;
  it splits off at z = 0.2064 and ends at z = 0.25, both before the next
  section, at 0.3125 (``reconstruct.analytic.BallBeside`` with these balls).
- ``shell``: the survey's shell (``reconstruct.analytic.Shell``) cut every
  0.125 from z = 0 to 1: its hole closes at z = 1, the last section.

Every scheme runs with its defaults (3 levels here: steps of 1/8 of the
spacing; closing ends). A section's error is the Hausdorff distance
between a refined section and the exact one at its z on the same grid.
The table gives the largest error in the event's gap (``touching``: the
split and end, and the beginning and merge; ``shell``: the last gap),
elsewhere between the first and the last section, and for the shell over
the survey's interior [0.125, 0.8125]; in units and in pixels, with the
ratio to sdf's. Then, per step of the event's gap, each scheme's error
and its refined section's parts (the true section's in brackets), and the
mesh's bodies and genus.
"""

import argparse
import json
import math
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))

import numpy as np  # noqa: E402

from reconstruct.analytic import BallBeside, Shell  # noqa: E402

SCHEMES = ("cubic", "linear", "sdf")


class Touching(BallBeside):
    """A small ball that merges with a large one and splits off again
    (see the module's notes)."""

    name = "touching"
    big, small = (0.0, 0.0, 0.0, 0.5), (0.58, 0.0, 0.05, 0.2)  # x, y, z, radius
    z_range = (-0.5, 0.5)
    bounds = (-0.5, -0.5, 0.78, 0.5)


#: name: (shape, section heights, the event gaps by name: (z below, z above))
CASES = {
    "touching": (Touching(), -0.4375 + 0.125 * np.arange(8),
                 {"split and end": (0.1875, 0.3125), "begin and merge": (-0.1875, -0.0625)}),
    "shell": (Shell(), 0.125 * np.arange(9), {"last gap": (0.875, 1.0)}),
}


def section_rows(result, shape, stack):
    """``(z, error, parts, true parts)`` of every refined section between
    the first and the last input section."""
    from reconstruct.average import hausdorff
    from reconstruct.section import Section

    lo, hi = stack.z[0], stack.z[-1]
    rows = []
    for z, F in result.stack:
        if lo <= z <= hi:
            T = Section.from_geometry(shape.section(float(z)), stack.grid)
            rows.append((float(z), float(hausdorff(F, T)), F.n_components(), T.n_components()))
    return rows


def run(name, scheme, pixel, jobs):
    from reconstruct import reconstruct

    shape, z, events = CASES[name]
    stack = shape.stack_at(z, pixel)
    t0 = time.perf_counter()
    result = reconstruct(stack, scheme=scheme, jobs=jobs)
    seconds = time.perf_counter() - t0
    rows = section_rows(result, shape, stack)
    inside = [e for z0, z1 in events.values() for e in rows if z0 < e[0] < z1]
    out = {"case": name, "scheme": scheme, "seconds": seconds, "levels": result.report.settings.levels,
           "bodies": sum(c.volume > 0 for c in result.report.mesh.per_component),
           "genus": sum(c.genus for c in result.report.mesh.per_component), "rows": rows,
           "events": {label: max(e[1] for e in rows if z0 < e[0] < z1) for label, (z0, z1) in events.items()},
           "elsewhere": max((e[1] for e in rows if e not in inside), default=math.nan)}
    if name == "shell":
        lo, hi = shape.interior(None)
        out["interior"] = max(e[1] for e in rows if lo - 1e-9 <= e[0] <= hi + 1e-9)
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--schemes", default=",".join(SCHEMES))
    parser.add_argument("--pixel", type=float, default=0.005)
    parser.add_argument("--jobs", type=int, default=None, help="worker processes (default: one per core)")
    parser.add_argument("--json", help="also write the rows here")
    args = parser.parse_args(argv)
    schemes = [s for s in args.schemes.split(",") if s]
    started = time.perf_counter()
    results = [run(name, scheme, args.pixel, args.jobs) for name in args.cases.split(",") for scheme in schemes]
    by = {(r["case"], r["scheme"]): r for r in results}
    px = args.pixel
    print(f"pixel {px:g}; the largest section error, in units (pixels), and its ratio to sdf's\n")
    print("| case | part | " + " | ".join(schemes) + " | " + " | ".join(f"{s} / sdf" for s in schemes if s != "sdf")
          + " |")
    print("|---|---|" + "---|" * (2 * len(schemes) - ("sdf" in schemes)))
    for name in dict.fromkeys(r["case"] for r in results):
        parts = list(CASES[name][2]) + ["elsewhere"] + (["interior"] if name == "shell" else [])
        for part in parts:
            value = {s: by[name, s]["events"].get(part, by[name, s].get(part)) for s in schemes}
            cells = [f"{value[s]:.4f} ({value[s] / px:.1f})" for s in schemes]
            ratios = [f"{value[s] / value['sdf']:.2f}" if 0 < value.get("sdf", 0) < math.inf else "-"
                      for s in schemes if s != "sdf"]
            print(f"| {name} | {part} | " + " | ".join(cells + ratios) + " |")
    print("\nPer step of each event's gap: error in pixels, the refined section's parts (the true section's)\n")
    print("| case | gap | z | " + " | ".join(schemes) + " |")
    print("|---|---|---|" + "---|" * len(schemes))
    for name in dict.fromkeys(r["case"] for r in results):
        for label, (z0, z1) in CASES[name][2].items():
            heights = [e[0] for e in by[name, schemes[0]]["rows"] if z0 <= e[0] <= z1]
            for z in heights:
                cells = []
                for s in schemes:
                    e = next(e for e in by[name, s]["rows"] if abs(e[0] - z) < 1e-9)
                    cells.append(f"{e[1] / px:.1f}, {e[2]} ({e[3]})")
                print(f"| {name} | {label} | {z:.4f} | " + " | ".join(cells) + " |")
    print("\nThe meshes (the truth: 1 body of genus 0 in both cases):\n")
    print("| case | " + " | ".join(f"{s} bodies, genus" for s in schemes) + " | " +
          " | ".join(f"{s} s" for s in schemes) + " |")
    print("|---|" + "---|" * (2 * len(schemes)))
    for name in dict.fromkeys(r["case"] for r in results):
        print(f"| {name} | " + " | ".join(f"{by[name, s]['bodies']}, {by[name, s]['genus']}" for s in schemes) +
              " | " + " | ".join(f"{by[name, s]['seconds']:.1f}" for s in schemes) + " |")
    print(f"\n{time.perf_counter() - started:.0f} s in all")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
