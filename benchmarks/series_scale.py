"""A serial-section series at the field's scale: N traced objects over 200
sections, meshed whole (``reconstruct mesh series/ -o cells.glb``) with
``--jobs 1``, ``--jobs 2`` and a local Dask cluster of 2 one-thread
workers (``--scheduler``).

Each object is a blob whose outline (24 points, radius 0.2 to 0.45 µm)
drifts and swells along a run of 8 to 40 of the 0.05 µm sections, under a
section transform of dimension 6 on every fifth section; the objects lie
on a grid, as dendrites, spines and mitochondria do in a block. Prints a
table: objects, sections, wall seconds, CPU seconds over wall (the whole
process tree: the command, its workers, the cluster's workers), the peak
proportional set size of that tree (psutil's PSS, which counts the pages
forked workers share once, sampled every 0.2 s), and the wall time
against the first row's.

    python benchmarks/series_scale.py [--objects 500] [--counts 125,500] [--max-memory 2GiB]
"""

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np
import psutil

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, os.path.join(ROOT, "tests"))

from _series import TRANSFORMS, write_series  # noqa: E402

SECTIONS = 200
OPTIONS = ["--levels", "2", "--pixel-size", "0.02", "--quiet", "--force"]


def blob(cx, cy, r, phase, n=24):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rr = r * (1 + 0.15 * np.cos(3 * t + phase))
    return np.column_stack([cx + rr * np.cos(t), cy + rr * np.sin(t)])


def write(folder, objects, seed=0):
    """The series: ``objects`` objects over SECTIONS sections."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(objects)))
    runs = []
    for k in range(objects):
        length = int(rng.integers(8, 41))
        first = int(rng.integers(1, SECTIONS - length + 2))
        runs.append((f"obj{k:03d}", 1.2 * (k % side), 1.2 * (k // side), rng.uniform(0.2, 0.45), first, length,
                     rng.uniform(0, 2 * np.pi)))
    sections = {}
    for s in range(1, SECTIONS + 1):
        traces = []
        for name, cx, cy, r, first, length, phase in runs:
            if first <= s < first + length:
                u = (s - first) / max(length - 1, 1)
                traces.append((name, blob(cx + 0.1 * u, cy, r * (0.6 + 0.4 * np.sin(np.pi * u)), phase + u), True))
        dim = 6 if s % 5 == 0 else 0
        sections[s] = ([(dim, *TRANSFORMS[dim], traces)], 0.06 if s % 50 == 0 else None)
    return write_series(folder, sections)


def tree(proc):
    try:
        return [proc, *proc.children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def measure(argv, extra=()):
    """Wall seconds, CPU seconds and the peak PSS (bytes) of the command's
    process tree and of the ``extra`` processes (a cluster's workers)."""
    extra = [psutil.Process(p) for p in extra]
    cpu0 = sum(sum(p.cpu_times()[:2]) for p in extra)
    started = time.perf_counter()
    child = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc, peak, stop = psutil.Process(child.pid), [0], threading.Event()
    usage = {}

    def sample():
        while not stop.is_set():
            total = 0
            for p in tree(proc) + extra:
                try:
                    total += p.memory_full_info().pss
                    if p not in extra:
                        usage[p.pid] = sum(p.cpu_times()[:2])
                except psutil.NoSuchProcess:
                    pass
            peak[0] = max(peak[0], total)
            stop.wait(0.2)

    watcher = threading.Thread(target=sample)
    watcher.start()
    before = os.times()
    out, err = child.communicate()
    wall = time.perf_counter() - started
    stop.set()
    watcher.join()
    after = os.times()
    if child.returncode:
        raise SystemExit(f"{' '.join(argv)} failed: {err.strip()}")
    children = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    cpu = max(children, sum(usage.values())) + sum(sum(p.cpu_times()[:2]) for p in extra) - cpu0
    return wall, cpu, peak[0], out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--objects", type=int, default=500)
    ap.add_argument("--counts", default="", help="more object counts to mesh with --jobs 2 (time against objects)")
    ap.add_argument("--max-memory", default="2GiB")
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        runs = [(args.objects, ["--jobs", "1"], "--jobs 1"), (args.objects, ["--jobs", "2"], "--jobs 2")]
        runs += [(int(c), ["--jobs", "2"], "--jobs 2") for c in args.counts.split(",") if c]
        folders = {}
        for objects, flags, label in runs:
            if objects not in folders:
                folders[objects] = write(os.path.join(tmp, f"s{objects}"), objects).parent
            out = os.path.join(tmp, f"cells-{objects}-{label[-1]}.glb")
            cmd = [sys.executable, "-m", "reconstruct", "mesh", str(folders[objects]), "-o", out, *OPTIONS,
                   "--max-memory", args.max_memory, *flags]
            wall, cpu, peak, text = measure(cmd)
            rows.append((objects, label, wall, cpu, peak, text))
        if not args.no_dask:
            from dask.distributed import LocalCluster

            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                              host="127.0.0.1") as cluster:
                pids = [w.process.pid for w in cluster.workers.values()]
                out = os.path.join(tmp, "cells-dask.glb")
                cmd = [sys.executable, "-m", "reconstruct", "mesh", str(folders[args.objects]), "-o", out, *OPTIONS,
                       "--max-memory", args.max_memory, "--scheduler", cluster.scheduler_address]
                wall, cpu, peak, text = measure(cmd, pids)
                rows.append((args.objects, "Dask, 2 workers x 1 thread", wall, cpu, peak, text))
    first = rows[0][2]
    print(f"{'objects':>7} {'sections':>8}  {'run':<28} {'wall s':>8} {'CPU/wall':>8} {'PSS MiB':>9} "
          f"{'wall / first':>12} {'watertight':>10}")
    for objects, label, wall, cpu, peak, text in rows:
        lines = [line for line in text.splitlines() if " faces, watertight: " in line]
        tight = sum("watertight: True" in line for line in lines)
        print(f"{objects:>7} {SECTIONS:>8}  {label:<28} {wall:>8.1f} {cpu / wall:>8.2f} {peak / 2**20:>9.0f} "
              f"{wall / first:>12.2f} {tight:>5}/{len(lines):<4}")


if __name__ == "__main__":
    main()
