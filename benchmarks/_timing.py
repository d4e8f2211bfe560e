"""Timing and memory helpers shared by the benchmark scripts."""

import json
import os
import platform
import subprocess
import sys
import threading
import time


def best_of(fn, repeats):
    """The shortest of ``repeats`` runs of ``fn()``, in seconds (the least disturbed by a shared machine)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def best_of_each(fns, repeats):
    """The shortest of ``repeats`` runs of each of ``fns``, in seconds, the
    runs taken in turn (one of each, then again): a ratio of two of them
    then compares runs from the same moments of a shared machine, whose
    speed drifts by tens of percent from one second to the next."""
    best = [float("inf")] * len(fns)
    for _ in range(repeats):
        for k, fn in enumerate(fns):
            start = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - start)
    return best


#: The line a measured child prints when its timed part is over; memory
#: after it (checking the result) does not count.
TIMED_PART_DONE = "--timed part done--"


def measured(args, *, poll=0.1, memory=True):
    """Run ``python3 args...`` in a fresh process and measure it.

    The child prints JSON on its last line and ``TIMED_PART_DONE`` when the
    part to measure is over. Peak memory is the largest sum of the
    proportional set sizes (PSS: pages shared by forked workers counted
    once; the resident size where PSS is not available) of the child and
    its own children (worker processes), sampled every ``poll`` seconds,
    minus the child's size when it started timing (its imports and input).
    Reading smaps is not free: at 0.02 s it took ~40% of a core, enough to
    slow the measured run on a 2-core machine, so the default is 0.1 s.
    Returns the child's JSON with ``peak_mb`` added, or without sampling at
    all (``memory=False``: for times alone, as reading a process's smaps
    also holds up its memory mappings while it reads).
    """
    import psutil

    child = subprocess.Popen([sys.executable, *args], stdout=subprocess.PIPE, text=True)
    proc = psutil.Process(child.pid)
    state = {"peak": 0, "base": None, "timing": True}

    def tree_rss():
        total = 0
        for p in [proc, *proc.children(recursive=True)]:
            try:
                info = p.memory_full_info()
                total += getattr(info, "pss", info.rss)
            except psutil.Error:
                pass
        return total

    def sample():
        while child.poll() is None and state["timing"]:
            try:
                state["peak"] = max(state["peak"], tree_rss())
            except psutil.Error:
                break
            time.sleep(poll)

    lines = []
    sampler = None
    for line in child.stdout:
        line = line.rstrip("\n")
        if line == "--timing starts--" and memory:
            state["base"] = tree_rss()
            sampler = threading.Thread(target=sample, daemon=True)
            sampler.start()
        elif line == TIMED_PART_DONE:
            state["timing"] = False
        else:
            lines.append(line)
    child.wait()
    if sampler is not None:
        sampler.join()
    if child.returncode:
        raise RuntimeError(f"{' '.join(args)} failed with exit code {child.returncode}")
    out = json.loads(lines[-1])
    if memory:
        out["peak_mb"] = (state["peak"] - (state["base"] or 0)) / 2**20
    return out


def command(args, *, poll=0.1):
    """Run a command and measure it whole: ``(seconds, peak MiB, stdout,
    stderr)``, the peak being :func:`peak`'s.

    The command runs twice: once timed, alone, and once sampled, for the
    peak. Reading a process's smaps holds up its memory mappings and takes
    a core's share, which slows a job that keeps both cores busy by a
    tenth or more."""
    start = time.perf_counter()
    timed = subprocess.run(args, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if timed.returncode:
        raise RuntimeError(f"{' '.join(map(str, args))} failed with exit code {timed.returncode}: "
                           f"{timed.stderr.strip()}")
    mib, _, _ = peak(args, poll=poll)
    return seconds, mib, timed.stdout, timed.stderr


def peak(args, *, poll=0.1):
    """Run a command once: ``(peak MiB, stdout, stderr)``, the peak being
    the largest sum of the PSS of the process and its children (worker
    processes), sampled every ``poll`` seconds; a failed command raises."""
    mib, code, stdout, stderr = sampled(args, poll=poll)
    if code:
        raise RuntimeError(f"{' '.join(map(str, args))} failed with exit code {code} when sampled: "
                           f"{stderr.strip()}")
    return mib, stdout, stderr


def sampled(args, *, poll=0.1):
    """Run a command once, whatever its exit: ``(peak MiB, exit code,
    stdout, stderr)``, the peak as :func:`peak` samples it."""
    import psutil

    child = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc = psutil.Process(child.pid)
    top = [0]

    def sample():
        while child.poll() is None:
            total = 0
            try:
                for p in [proc, *proc.children(recursive=True)]:
                    info = p.memory_full_info()
                    total += getattr(info, "pss", info.rss)
            except psutil.Error:
                pass
            top[0] = max(top[0], total)
            time.sleep(poll)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    stdout, stderr = child.communicate()
    sampler.join()
    return top[0] / 2**20, child.returncode, stdout, stderr


def timing_starts():
    """In a measured child: the timed part begins now (prints the marker)."""
    print("--timing starts--", flush=True)
    time.sleep(0.05)  # let the parent take the base size


def timing_done():
    print(TIMED_PART_DONE, flush=True)


def machine():
    """One line about this machine, for the tables."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    try:
        import psutil

        ram = f"{psutil.virtual_memory().total / 2**30:.0f} GiB"
    except ImportError:
        ram = "? GiB"
    return f"{cpu}, {cores} cores, {ram}, Python {platform.python_version()}, {platform.system()}"
