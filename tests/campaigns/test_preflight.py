"""Which runs a study tries on the FMUs before its first one (vscmg.campaigns.preflight)."""

from vscmg.campaigns.dispersions import Dispersion
from vscmg.campaigns.preflight import probe_specs
from vscmg.campaigns.study import RunSpec


def _spec(name: str, variant: str, **overrides) -> RunSpec:
    return RunSpec(name=name, label=name, variant=variant, parameters=None,
                   overrides={k.replace("__", "."): str(v) for k, v in overrides.items()}, replace={}, stop=None,
                   step=None, output_interval=None, units=4)


def test_each_variant_first_run_and_the_extreme_draws_are_tried():
    runs = [_spec("a-0", "a", Battery__capacity=10, Sensors__seed=3), _spec("a-1", "a", Battery__capacity=-2),
            _spec("a-2", "a", Battery__capacity=30), _spec("a-3", "a", Battery__capacity=5),
            _spec("b-0", "b", Battery__capacity=7), _spec("b-1", "b", Battery__capacity=8)]
    disperse = [Dispersion("Battery.capacity", "normal", relative=0.1), Dispersion("Sensors.seed", "seed")]
    tried = [s.name for s in probe_specs(runs, disperse)]
    assert tried == ["a-0", "a-1", "a-2", "b-0", "b-1"]  # a-3 is neither first nor extreme; seeds are not tried


def test_a_study_without_dispersions_tries_one_run_per_variant():
    runs = [_spec(f"{v}", v, Controller__k=k) for v, k in (("x", 1), ("y", 2), ("z", 3))]
    assert [s.name for s in probe_specs(runs, [])] == ["x", "y", "z"]
