#!/usr/bin/env python3
"""Build the VSCMG Workbench FMUs into this checkout's fmus/ and system.ssp.

The build is ``vscmg build-fmus`` (vscmg/system/build.py), which also runs from an install; this
script is that command with its defaults in the checkout's folder::

    python build_fmus.py                 # 4-unit FMUs into fmus/, system.ssp
    python build_fmus.py --vscmgs 3 --out fmus3
"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))  # the checkout's package, installed or not

from vscmg.system.build import build_all, build_ssp, main  # noqa: E402,F401  (tests and scripts call these)

if __name__ == "__main__":
    sys.exit(main(root=ROOT))
