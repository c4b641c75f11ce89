"""What a run leaves: where recorded rows go (``recording``: memory or a disk spool, and the
``Result``), the metrics watched at every point (``metrics``), the result files and summary
(``files``, ``matfile``), the output folder (``output``), the helper process that writes beside
a run (``writer``) and the figures (``plots`` for one run, ``overlays`` for several).

May import: vscmg.core (attitude errors, CSV) and the helpers (roles, errors, pipes, imports).
"""
