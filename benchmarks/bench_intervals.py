"""Time per interval of the exact 1D operations, for growing operand sizes.

Usage: python3 benchmarks/bench_intervals.py [--sizes 10000,100000,1000000]

Prints a Markdown table. The metric average is linear: the time per
interval should stay flat (issue target: at most 1.5x growth from 10^4 to
10^6 intervals per operand, and 10^6 + 10^6 intervals under 1 s).
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _timing import best_of  # noqa: E402

from reconstruct import IntervalSet, cancel, hausdorff, metric_average  # noqa: E402


def random_set(n, rng):
    gaps = rng.exponential(1.0, size=2 * n)
    gaps[1::2] *= rng.random(n) < 0.9  # about one interval in ten is a point
    ends = np.cumsum(gaps).reshape(n, 2)
    return IntervalSet(ends)



def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="10000,100000,1000000")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    rng = np.random.default_rng(0)
    rows = []
    for n in sizes:
        A, B = random_set(n, rng), random_set(n, rng)
        C = metric_average(A, B, 0.3)
        ops = {
            "metric_average": lambda A=A, B=B: metric_average(A, B, 0.3),
            "hausdorff": lambda A=A, B=B: hausdorff(A, B),
            "cancel": lambda B=B, C=C: cancel(C, B, 0.3),
        }
        rows.append((n, {name: best_of(fn, args.repeats) for name, fn in ops.items()}))
    names = list(rows[0][1])
    print("| intervals per operand | " + " | ".join(f"{k} total s | {k} ns/interval" for k in names) + " |")
    print("|---" * (1 + 2 * len(names)) + "|")
    for n, t in rows:
        cells = " | ".join(f"{t[k]:.4f} | {t[k] / (2 * n) * 1e9:.1f}" for k in names)
        print(f"| {n} | {cells} |")
    first, last = rows[0], rows[-1]
    print()
    for k in names:
        growth = (last[1][k] / (2 * last[0])) / (first[1][k] / (2 * first[0]))
        print(f"{k}: time per interval grows {growth:.2f}x from {first[0]} to {last[0]} intervals per operand")


if __name__ == "__main__":
    main()
