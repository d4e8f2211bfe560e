"""How long the command takes to answer before it does any work.

Prints a table: the best of several fresh processes for ``reconstruct
--help`` (and a subcommand's help), beside a bare ``python3 -c pass`` in
the same run; the target is under 1 s for ``--help``.

    python3 benchmarks/startup.py [--repeats 7]
"""

import argparse
import subprocess
import sys
import time


def best_seconds(cmd, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
    return min(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    rows = [("python3 -c pass", [sys.executable, "-c", "pass"]),
            ("reconstruct --help", [sys.executable, "-m", "reconstruct", "--help"]),
            ("reconstruct mesh --help", [sys.executable, "-m", "reconstruct", "mesh", "--help"]),
            ("import reconstruct.cli", [sys.executable, "-c", "import reconstruct.cli"])]
    reference = None
    print(f"{'command':<26} {'best s':>8} {'x python':>9}")
    for name, cmd in rows:
        t = best_seconds(cmd, args.repeats)
        reference = reference or t
        print(f"{name:<26} {t:>8.3f} {t / reference:>9.1f}")


if __name__ == "__main__":
    main()
