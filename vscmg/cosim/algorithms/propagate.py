"""Feedthrough propagation (the default): components are visited in topological order of the
declared direct-feedthrough graph (ModelStructure dependencies), so each block's outputs at t_k
reflect its inputs at t_k; commands computed from the measurement and reference at t_k are
applied over [t_k, t_k + h]."""

from __future__ import annotations

from vscmg.cosim.algorithms.base import Algorithm


class Propagate(Algorithm):
    name = "propagate"
    summary = "propagate direct feedthrough at every point (default)"
