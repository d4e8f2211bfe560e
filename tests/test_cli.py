"""The command line: entry points, help, and the README's Quick start."""

import pathlib
import re
import subprocess
import sys

import pytest

from reconstruct import __version__
from reconstruct.cli import main

ROOT = pathlib.Path(__file__).resolve().parents[1]


def quick_start_lines():
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Quick start\s+```\n(.*?)```", text, re.S)
    return [line for line in block.group(1).splitlines() if line.strip()]


def test_quick_start_has_exactly_two_lines():
    install_and_run, install_and_test = quick_start_lines()
    assert "pip install" in install_and_run and "demo" in install_and_run
    assert "pip install" in install_and_test and "pytest" in install_and_test


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"reconstruct {__version__}"


def test_checkout_entry_point_runs_the_same_main():
    out = subprocess.run([sys.executable, str(ROOT / "cli.py"), "--help"],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0
    assert "usage: reconstruct" in out.stdout
