"""Studies and campaigns: study files and Monte-Carlo dispersions (``study``), campaigns on local or
Dask workers (``campaign``), the Dask connection (``cluster``) and the built-in studies
(``studies/``, one TOML file each).

May import: vscmg.core, the helpers, vscmg.results and vscmg.cosim.
"""
