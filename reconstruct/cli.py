"""The ``reconstruct`` command line."""

import argparse
import sys

from . import __version__

EPILOG = """examples:
  reconstruct demo                 run the main job on the bundled sample
  reconstruct --version
"""


def _demo(args):
    from .average import metric_average
    from .intervals import IntervalSet

    A = IntervalSet([(0, 1), (5, 6), (7.5, 8), (9, 10), (11.5, 14)])
    B = IntervalSet([(1, 4), (5, 6.5), (14, 16)])
    print("Metric average of 1D compact sets (Baier, Dyn and Farkhi, Example 8)")
    print(f"  A = {A}")
    print(f"  B = {B}")
    for t in (0.25, 0.5, 0.75):
        print(f"  A (+)_{t} B = {metric_average(A, B, t)}")
    return 0


def build_parser():
    parser = argparse.ArgumentParser(
        prog="reconstruct",
        description="Watertight 3D meshes from stacks of parallel cross-sections.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"reconstruct {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    demo = sub.add_parser("demo", help="run the main job on the bundled sample")
    demo.set_defaults(run=_demo)
    return parser


def main(argv=None):
    """Run the command line; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "run", None) is None:
        parser.print_help()
        return 2
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
