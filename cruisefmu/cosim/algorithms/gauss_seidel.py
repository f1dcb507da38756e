"""Gauss-Seidel: each instance in call order sets its connected inputs from the latest
outputs (those of the instances before it already at t + h), steps, and reads its
connected outputs (docs/master.md)."""
from __future__ import annotations

from .base import Algorithm


class GaussSeidel(Algorithm):
    name = "gauss-seidel"

    def do_step(self, time_s: float, step_s: float) -> None:
        coupling = self.coupling
        t, h, outputs = coupling.time_s, coupling.step_s, coupling.outputs
        t.value, h.value = time_s, step_s
        for node in coupling.nodes:
            node.set_inputs(outputs)
            node.do_step(t, h)
            node.get_outputs()
        self.steps += 1
