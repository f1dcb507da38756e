"""Gauss-Seidel: each instance in call order sets its connected inputs from the latest
outputs (those of the instances before it already at t + h), steps, and reads its
connected outputs (docs/master.md). With ``extrapolation`` linear or quadratic, an input
whose source comes later in the order is extrapolated from the last communication points,
one whose source has stepped is interpolated through its new value (``sweep.Sweeping``);
``max_iterations`` > 1 iterates each step."""

from __future__ import annotations

from .sweep import Sweeping


class GaussSeidel(Sweeping):
    name = "gauss-seidel"
    sequential = True

    def do_step(self, time_s: float, step_s: float) -> None:
        if not self.fast:
            return super().do_step(time_s, step_s)
        coupling = self.coupling
        t, h, outputs = coupling.time_s, coupling.step_s, coupling.outputs
        t.value, h.value = time_s, step_s
        before = list(outputs)
        for node in coupling.nodes:
            node.set_inputs(outputs)
            node.do_step(t, h)
            node.get_outputs()
        self.fast_error(before)
        self.steps += 1
