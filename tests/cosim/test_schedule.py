"""The order the master visits its components in (vscmg.cosim.schedule)."""

from types import SimpleNamespace

import pytest

from vscmg.cosim.schedule import feedthrough_order
from vscmg.errors import AlgebraicLoopError


def _component(dependencies: dict[str, tuple[str, ...]]):
    return SimpleNamespace(dependencies=dependencies,
                           feedthrough_inputs={i for inputs in dependencies.values() for i in inputs})


def test_each_component_comes_after_the_sources_of_its_feedthrough_inputs():
    components = {"Controller": _component({"u": ("y",)}), "Sensors": _component({"y": ("x",)}),
                  "Plant": _component({"x": ()}), "Motors": _component({"a": ("u",)})}
    sources = {("Controller", "y"): ("Sensors", "y"), ("Sensors", "x"): ("Plant", "x"),
               ("Motors", "u"): ("Controller", "u")}
    order = feedthrough_order(components, sources)
    assert sorted(order) == sorted(components)
    for (destination, _), (source, _) in sources.items():
        assert order.index(source) < order.index(destination)


def test_a_component_level_cycle_without_a_variable_loop_is_named():
    """A.y needs B.q, B.z needs A.p: no variable feeds itself, but no order visits both after the other."""
    components = {"A": _component({"y": ("q",), "p": ()}), "B": _component({"z": ("p_in",), "q": ()})}
    sources = {("A", "q"): ("B", "q"), ("B", "p_in"): ("A", "p")}
    components["B"].feedthrough_inputs.add("p_in")
    with pytest.raises(AlgebraicLoopError, match=r"direct-feedthrough cycle that this master cannot order: "
                                                 r"(A -> B -> A|B -> A -> B)"):
        feedthrough_order(components, sources)
