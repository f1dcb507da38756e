"""Jacobi: every instance takes its inputs from the outputs at t, then all step, then
all read their outputs (docs/master.md). With ``extrapolation`` linear or quadratic every
input is extrapolated from the last communication points (``sweep.Sweeping``);
``max_iterations`` > 1 iterates each step."""

from __future__ import annotations

from .sweep import Sweeping


class Jacobi(Sweeping):
    name = "jacobi"
    sequential = False

    def do_step(self, time_s: float, step_s: float) -> None:
        if not self.fast:
            return super().do_step(time_s, step_s)
        coupling = self.coupling
        t, h, outputs, nodes = coupling.time_s, coupling.step_s, coupling.outputs, coupling.nodes
        t.value, h.value = time_s, step_s
        before = list(outputs)
        for node in nodes:
            node.set_inputs(outputs)
        for node in nodes:
            node.do_step(t, h)
        for node in nodes:
            node.get_outputs()
        self.fast_error(before)
        self.steps += 1
