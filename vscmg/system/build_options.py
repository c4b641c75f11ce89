"""The options of the FMU build (``vscmg build-fmus`` and ``build_fmus.py``), apart from the build
itself so that the command line is quick to start."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser, root: Path) -> None:
    """The build's options; defaults under ``root``."""
    parser.add_argument("--vscmgs", type=int, default=4, metavar="N", help="number of VSCMG units n (default 4)")
    parser.add_argument("--out", type=Path, default=root / "fmus", help="output folder (default fmus/)")
    parser.add_argument("--only", nargs="+", metavar="FMU", help="build only these FMUs (names as in 'vscmg info')")
    parser.add_argument("--force", action="store_true", help="rebuild even when up to date")
    parser.add_argument("--ssp", type=Path, default=None,
                        help="system archive to write (default system.ssp; with --out or --vscmgs: <out>/system.ssp)")
