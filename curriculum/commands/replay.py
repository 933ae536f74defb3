"""`marine-zoo replay`: open a recording in the rerun viewer that ships with rerun-sdk.

Without a display (neither ``DISPLAY`` nor ``WAYLAND_DISPLAY`` is set, as on a server or in CI) it says
so, checks the file with ``rerun rrd verify`` instead and prints a short summary of what it holds.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

from marine_zoo.recording import summarize


def rerun_binary() -> str:
    """The viewer next to this Python (the rerun-sdk wheel installs it there), else the one on PATH."""
    beside = Path(sys.executable).parent / "rerun"
    found = str(beside) if beside.is_file() else shutil.which("rerun")
    if found is None:
        raise FileNotFoundError(
            "the `rerun` viewer binary was not found; install rerun-sdk (pip install rerun-sdk)"
        )
    return found


def register(subparsers) -> None:
    parser = subparsers.add_parser("replay", help="open a rerun recording (.rrd) in the viewer")
    parser.add_argument("recording", metavar="FILE.rrd", help="the recording to open")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    path = Path(args.recording)
    if not path.is_file():
        raise FileNotFoundError(f"no recording at {str(path)!r}")
    viewer = rerun_binary()
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return subprocess.run([viewer, str(path)]).returncode
    print(
        "no display (DISPLAY and WAYLAND_DISPLAY are unset): checking the file instead of opening the viewer"
    )
    verify = subprocess.run([viewer, "rrd", "verify", str(path)], capture_output=True, text=True)
    if verify.returncode != 0:
        print(verify.stdout + verify.stderr, file=sys.stderr, end="")
        print(f"{path}: rerun rrd verify failed", file=sys.stderr)
        return 1
    print(f"{path}: rerun rrd verify passed")
    print(summarize(path))
    print(f"copy it to a machine with a display and run: marine-zoo replay {path.name}")
    return 0
