"""The ``vscmg`` command (``main``: one function per sub-command) and the terminal (``console``:
the progress line, interrupts).

May import anything of the workbench; nothing imports it but ``python -m vscmg``.
"""
