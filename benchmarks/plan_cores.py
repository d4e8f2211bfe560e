"""The whole shared plan to one GLB: wall time, both cores, the report's
cost and a Dask cluster, in one run.

    python benchmarks/plan_cores.py [--plan PATH] [--repeats 3] [--no-dask]

Each run is ``reconstruct mesh PLAN -o plan.glb --jobs 2`` in a fresh
process, with the default scheme, with ``--scheme sdf``, with ``--report``,
and (unless ``--no-dask``) with ``--scheduler`` on a local Dask cluster of
two one-thread workers started once before the runs. The runs alternate,
``--repeats`` rounds; each row gives the fastest wall time, the CPU time
of the whole process tree over that run's wall time (the cluster's
workers' CPU included for its row), and the ratio of the wall time to the
default's. The last column says whether the run's GLB has the same bytes
as the default run's (the sdf run's is another scheme's).
"""

import argparse
import hashlib
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import psutil

sys.path.insert(0, str(pathlib.Path(__file__).parent))

from _timing import machine  # noqa: E402

PLAN = pathlib.Path(__file__).resolve().parents[1] / "tests" / "data" / "rtss-anonymised-plan.dcm"


def run(argv, extra=()):
    """Wall seconds and CPU seconds of the command and its children, and of
    the ``extra`` processes."""
    extra = [psutil.Process(p) for p in extra]
    before_extra = sum(sum(p.cpu_times()[:2]) for p in extra)
    before = os.times()
    start = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = os.times()
    if done.returncode:
        raise SystemExit(f"{' '.join(argv)} failed: {done.stderr.strip()}")
    cpu = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    return wall, cpu + sum(sum(p.cpu_times()[:2]) for p in extra) - before_extra


def digest(path):
    return hashlib.sha256(pathlib.Path(path).read_bytes()).hexdigest()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plan", type=pathlib.Path, default=PLAN)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args()
    print(machine())
    with tempfile.TemporaryDirectory() as tmp:
        def command(name, *flags):
            out = os.path.join(tmp, f"{name}.glb")
            return out, [sys.executable, "-m", "reconstruct", "mesh", str(args.plan), "-o", out, "--force",
                         "--quiet", *flags]

        runs = {"default, --jobs 2": (command("default", "--jobs", "2"), ()),
                "--scheme sdf --jobs 2": (command("sdf", "--scheme", "sdf", "--jobs", "2"), ()),
                "--report --jobs 2": (command("report", "--jobs", "2", "--report", os.path.join(tmp, "r.json")),
                                      ())}
        cluster = None
        if not args.no_dask:
            from dask.distributed import LocalCluster

            cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                   host="127.0.0.1")
            pids = [w.process.pid for w in cluster.workers.values()]
            runs["--scheduler (Dask, 2 workers x 1 thread)"] = (
                command("dask", "--scheduler", cluster.scheduler_address), pids)
        best = {}
        try:
            for _ in range(args.repeats):
                for name, ((_, argv), extra) in runs.items():
                    wall, cpu = run(argv, extra)
                    if name not in best or wall < best[name][0]:
                        best[name] = (wall, cpu)
        finally:
            if cluster is not None:
                cluster.close()
        same = digest(runs["default, --jobs 2"][0][0])
        first = best["default, --jobs 2"][0]
        print("| run | wall s | CPU / wall | wall / default | GLB the default's bytes |")
        print("|---|---|---|---|---|")
        for name, ((out, _), _) in runs.items():
            wall, cpu = best[name]
            bytes_ = "(another scheme)" if "sdf" in name else ("yes" if digest(out) == same else "no")
            print(f"| {name} | {wall:.1f} | {cpu / wall:.2f} | {wall / first:.2f} | {bytes_} |")


if __name__ == "__main__":
    main()
