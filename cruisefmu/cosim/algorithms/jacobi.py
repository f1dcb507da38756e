"""Jacobi: every instance takes its inputs from the outputs at t, then all step, then
all read their outputs (docs/master.md)."""
from __future__ import annotations

from .base import Algorithm


class Jacobi(Algorithm):
    name = "jacobi"

    def do_step(self, time_s: float, step_s: float) -> None:
        coupling = self.coupling
        t, h, outputs, nodes = coupling.time_s, coupling.step_s, coupling.outputs, coupling.nodes
        t.value, h.value = time_s, step_s
        for node in nodes:
            node.set_inputs(outputs)
        for node in nodes:
            node.do_step(t, h)
        for node in nodes:
            node.get_outputs()
        self.steps += 1
