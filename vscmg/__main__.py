"""``python -m vscmg`` is the ``vscmg`` command."""

from vscmg.cli.main import console_main

console_main()
