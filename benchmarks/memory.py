"""The memory model (``reconstruct.jobs.memory_need``) against the peaks
it stands for.

    python benchmarks/memory.py [--plan PATH] [--jobs N] [--cases NAME,...]

Each case runs ``reconstruct mesh ... --max-memory 64GiB`` in a fresh
process, and its peak is the largest sum of the PSS of the process and its
workers (``_timing.peak``). A small job first gives the base, what the
interpreter, the libraries and the workers hold whatever the input; the
model counts the rest. Prints a Markdown table: the refined volume's
voxels, the mesh's faces and the model's count of them, the model's need,
the peak less the base, and their ratio, which must stay at least 1.
"""

import argparse
import pathlib
import re
import sys
import tempfile

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))

from _timing import machine, peak  # noqa: E402

PLAN = ROOT / "tests" / "data" / "rtss-anonymised-plan.dcm"
SHELL = ROOT / "sample_data" / "shell.json"

#: name: (input, ROI or None, pixel size, levels, output suffix, report)
CASES = {
    "BODY-1-L3": ("plan", "BODY", 1.0, 3, ".stl", False),
    "BODY-1-L3-glb": ("plan", "BODY", 1.0, 3, ".glb", False),
    "BODY-1-L3-ply": ("plan", "BODY", 1.0, 3, ".ply", False),
    "BODY-1-L3-report": ("plan", "BODY", 1.0, 3, ".stl", True),
    "BODY-0.7-L2": ("plan", "BODY", 0.7, 2, ".stl", False),
    "LtLung-0.5-L3": ("plan", "Lt Lung", 0.5, 3, ".stl", False),
    "Heart-0.25-L3": ("plan", "Heart", 0.25, 3, ".stl", False),
    "Heart-0.25-L3-report": ("plan", "Heart", 0.25, 3, ".stl", True),
    "shell-0.0025-L4": ("shell", None, 0.0025, 4, ".stl", False),
    "shell-0.0025-L4-report": ("shell", None, 0.0025, 4, ".stl", True),
}
BASE = ("shell", None, 0.05, 1, ".stl", False)


def run(case, plan, jobs, tmp):
    """``(peak MiB, faces)`` of one case's command."""
    source, roi, pixel, levels, suffix, report = case
    out = pathlib.Path(tmp) / f"out{suffix}"
    args = [sys.executable, "-m", "reconstruct", "mesh", str(plan if source == "plan" else SHELL), "-o", str(out),
            "--force", "--pixel-size", str(pixel), "--levels", str(levels), "--max-memory", "64GiB",
            "--jobs", str(jobs), "--quiet"]
    if roi:
        args += ["--roi", roi]
    if report:
        args += ["--report", str(pathlib.Path(tmp) / "report.json")]
    mib, stdout, _ = peak(args)
    return mib, int(re.search(r": (\d+) faces", stdout).group(1))


def model(case, plan, jobs):
    """The model's ``(need, voxels, faces)`` for one case."""
    from reconstruct import jobs as J
    from reconstruct.read import read_input

    source, roi, pixel, levels, _, _ = case
    inp = read_input(plan if source == "plan" else SHELL, roi=[roi] if roi else None, pixel_size=pixel)
    (name, stack), = inp.stacks.items()
    outline = inp.outlines[name]
    need, refined = J.memory_need(stack.grid, len(stack), levels=levels, outline=outline, workers=jobs)
    g = stack.grid
    return need, refined * (g.shape[0] + 2) * (g.shape[1] + 2), J.face_count(outline, g.pixel_side, levels)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plan", default=str(PLAN))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--cases", default=",".join(CASES))
    args = ap.parse_args()
    print(machine())
    with tempfile.TemporaryDirectory() as tmp:
        base, _ = run(BASE, args.plan, args.jobs, tmp)
        print(f"\nbase (shell.json at pixel 0.05, --levels 1), {args.jobs} workers: {base:.0f} MiB\n")
        print("| case | voxels (M) | faces (M) | model's faces (M) | model MiB | peak - base MiB | model / peak |")
        print("|---|---|---|---|---|---|---|")
        for name in args.cases.split(","):
            mib, faces = run(CASES[name], args.plan, args.jobs, tmp)
            need, voxels, counted = model(CASES[name], args.plan, args.jobs)
            used = mib - base
            print(f"| {name} | {voxels / 1e6:.0f} | {faces / 1e6:.2f} | {counted / 1e6:.2f} | {need / 2**20:.0f} "
                  f"| {used:.0f} | {need / 2**20 / used:.2f} |", flush=True)


if __name__ == "__main__":
    main()
