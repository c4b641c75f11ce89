"""The workbench's own system and its build: the blocks, wiring and parameter sets of the thesis'
workbench (``workbench``), ``vscmg build-fmus`` (``build``, ``build_options``), SSP writing and
export (``ssp_write``) and the Reference's table export (``reference_table``).

May import: vscmg.core, vscmg.components (to build them), the helpers, vscmg.results and
vscmg.cosim (SSP reading, the FMI calls).  Nothing below imports it.
"""
