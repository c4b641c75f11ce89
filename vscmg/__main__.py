"""``python -m vscmg`` is the ``vscmg`` command."""

import sys

from .cli import main

sys.exit(main())
