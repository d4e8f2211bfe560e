"""Run the ``reconstruct`` command from a checkout: ``python3 cli.py --help``."""

import sys

from reconstruct.cli import main

if __name__ == "__main__":
    sys.exit(main())
