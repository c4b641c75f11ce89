"""vscmg.imports: a module imported with the cyclic collector paused, then frozen (in a child
interpreter each: a freeze is for the whole process)."""

import subprocess
import sys
import textwrap

import pytest


def run_python(code: str, tmp_path) -> str:
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_import_frozen_pauses_the_collector_and_freezes_what_the_import_made(tmp_path):
    (tmp_path / "many_objects.py").write_text(textwrap.dedent("""
        import gc
        ENABLED_DURING_IMPORT = gc.isenabled()
        class Node:
            pass
        NODES = [Node() for _ in range(5000)]
    """))
    (tmp_path / "broken_module.py").write_text("raise RuntimeError('broken on purpose')\n")
    out = run_python("""
        import gc, sys
        from vscmg.imports import import_frozen
        before = gc.get_freeze_count()
        module = import_frozen("many_objects")
        print(module.ENABLED_DURING_IMPORT, gc.isenabled(), gc.get_freeze_count() - before >= 5000)
        frozen = gc.get_freeze_count()
        print(import_frozen("many_objects") is module, gc.get_freeze_count() == frozen)  # once per process
        gc.disable()
        try:
            import_frozen("broken_module")
        except RuntimeError as exc:
            print("raised:", exc, gc.isenabled())  # a collector that was off stays off
    """, tmp_path)
    assert out.splitlines() == ["False True True", "True True", "raised: broken on purpose False"]


@pytest.mark.slow
def test_plots_imported_frozen_draw_the_same_figure(tmp_path):
    """A frozen import changes no pixel: the same PNG bytes as after a plain import."""
    draw = """
        import numpy as np
        from pathlib import Path
        from vscmg.results.recording import Result
        if {frozen}:
            from vscmg.imports import import_frozen
            plots = import_frozen("vscmg.results.plots")
        else:
            import vscmg.results.plots as plots
        t = np.linspace(0.0, 10.0, 201)
        data = np.zeros(len(t), dtype=[("time", float), ("Plant.beta[0]", float), ("Plant.beta[1]", float)])
        data["time"], data["Plant.beta[0]"], data["Plant.beta[1]"] = t, np.cos(t / 4), np.sin(t / 4)
        plots.response_figure(Result(data, {{}}), Path("{name}.png"), "an import")
    """
    run_python(draw.format(frozen=True, name="frozen"), tmp_path)
    run_python(draw.format(frozen=False, name="plain"), tmp_path)
    frozen, plain = (tmp_path / "frozen.png").read_bytes(), (tmp_path / "plain.png").read_bytes()
    assert len(frozen) > 10000 and frozen == plain


@pytest.mark.slow
def test_a_single_run_needs_no_dask(system_ssp, tmp_path):
    """Dask is for campaigns: a run from Python, with its files and figures, imports none of it."""
    out = run_python(f"""
        import sys
        import vscmg
        from vscmg.results.writer import write_run
        result = vscmg.run({str(system_ssp)!r}, stop=0.5)
        write_run(result, {str(tmp_path / 'run')!r}, "short", True)
        print(sorted(m for m in sys.modules if m.split(".")[0] in ("dask", "distributed")))
    """, tmp_path)
    assert out.strip() == "[]"
