"""Co-simulation: SSP reading and validation (``ssp``), a run's set-up (``configuration``), the
FMU wrapper and its extraction (``fmi``, ``extraction``, ``pythonfmu_fixes``), when each block is
visited (``schedule``), what is exchanged with each FMU (``exchange``, ``native_exchange`` and its
C twin), the master and its algorithms (``master``, ``algorithms/``), the supervised child
process (``supervisor``) and the one run service every front end uses (``service``).

May import: vscmg.core (the compiler finder), the helpers and vscmg.results (recorders, the
metrics observer).  It knows nothing of the workbench's own blocks: any SSP of FMUs runs.
"""
