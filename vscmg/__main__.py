"""``python -m vscmg`` is the ``vscmg`` command."""

from .cli import console_main

console_main()
