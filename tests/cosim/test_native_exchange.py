"""vscmg/cosim/native_exchange.py: the compiled exchange makes the Python exchange's calls (results
bit-identical in both exchange modes), is built once into the cache, can be switched off, and
names the component and call that failed."""

from types import SimpleNamespace

import numpy as np
import pytest

from vscmg.core.native import compilers
from vscmg.cosim import native_exchange
from vscmg.cosim.master import Master, PointExchange

needs_compiler = pytest.mark.skipif(not compilers(), reason="no C compiler on this machine: the Python exchange runs")


def _run(system_ssp, monkeypatch, native: bool, **kwargs):
    monkeypatch.setenv("VSCMG_NATIVE_EXCHANGE", "1" if native else "0")
    monkeypatch.setattr(native_exchange, "_LOADED", {})
    master = Master(system_ssp)
    used = []
    original = PointExchange._native
    monkeypatch.setattr(PointExchange, "_native", lambda self, ex: used.append(original(self, ex)) or used[-1])
    result = master.run(**kwargs)
    return result, used[0]


@needs_compiler
@pytest.mark.parametrize("mode", ["propagate", "jacobi"])
def test_the_compiled_exchange_gives_the_python_exchanges_results(system_ssp, monkeypatch, tmp_path, mode):
    monkeypatch.setenv("VSCMG_CACHE", str(tmp_path / "cache"))
    compiled, used = _run(system_ssp, monkeypatch, True, stop_time=40.0, mode=mode)
    assert used is not None  # the compiled exchange ran the untimed points
    python, unused = _run(system_ssp, monkeypatch, False, stop_time=40.0, mode=mode)
    assert unused is None
    assert compiled.data.dtype.names == python.data.dtype.names and len(compiled.data) == 401
    for name in compiled.data.dtype.names:  # the same calls with the same values: identical, not close
        np.testing.assert_array_equal(compiled.data[name], python.data[name], err_msg=name)
    shares = compiled.meta["fmu_time_s"]
    assert set(shares) == set(python.meta["fmu_time_s"]) and all(s > 0.0 for s in shares.values())
    assert compiled.meta["master_time_s"] > 0.0
    assert sum(shares.values()) < compiled.meta["wall_time_s"]


@needs_compiler
def test_the_library_is_built_once_into_the_cache(monkeypatch, tmp_path):
    monkeypatch.setenv("VSCMG_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(native_exchange, "_LOADED", {})
    assert native_exchange.library() is not None
    built = native_exchange.library_path()
    assert built.parent == tmp_path / "cache" and built.is_file()
    stamp = built.stat().st_mtime_ns
    assert native_exchange.build() == built and built.stat().st_mtime_ns == stamp  # kept, not rebuilt
    assert [p.name for p in built.parent.iterdir()] == [built.name]  # no build folder left behind


@pytest.mark.parametrize("variable", ["VSCMG_NATIVE", "VSCMG_NATIVE_EXCHANGE"])
def test_it_can_be_switched_off(monkeypatch, variable):
    monkeypatch.setenv(variable, "0")
    monkeypatch.setattr(native_exchange, "_LOADED", {})
    assert native_exchange.library() is None


def test_an_unwritable_cache_means_the_python_exchange(monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("VSCMG_CACHE", str(blocker / "cache"))
    assert native_exchange.build() is None


def test_a_failure_code_names_the_component_and_the_call():
    failed = []

    def unit(name):
        slave = SimpleNamespace(fail=lambda call, time: failed.append((name, call, time)))
        return SimpleNamespace(comp=SimpleNamespace(slave=slave))

    exchange = native_exchange.NativeExchange.__new__(native_exchange.NativeExchange)
    exchange._exchanges = [unit("Reference"), unit("Plant"), unit("Controller")]
    for code, time in ((8 * 1 + 4, 4.9), (8 * 2 + 1, 5.0), (8 * 3 + 3, 5.0), (8 * 2 + 2, 0.0)):
        exchange._fail(code, time)
    assert failed == [("Reference", "fmi2DoStep", 4.9), ("Plant", "fmi2SetReal", 5.0),
                      ("Controller", "fmi2GetInteger", 5.0), ("Plant", "fmi2GetReal", 0.0)]
