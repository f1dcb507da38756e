"""Algorithms written against the interface of ``cruisefmu.cosim.algorithms.base`` for the
tests, each one class: put into ``ALGORITHMS`` by a test (``monkeypatch.setitem``), as the
package's own are named there.

* ``Watching``: Gauss-Seidel that takes three options of its own, one of each kind
  (``gain``, ``count``, ``mode``; it uses them for nothing), and keeps what the master told it (``inputs_changed``, ``start``, ``close``) in ``SEEN``.
* ``EndsInsideAStep``: Gauss-Seidel whose run ends, as an FMU's would, halfway through the
  step from ``end_at_s``, saying when (as a solver that finds an event inside a step does).
* ``Refusing``: refuses every system with two instances or more, before anything loads.
* ``RollsBackEveryStep``: the adaptive step, every step rolled back once and taken again.
"""
from __future__ import annotations

from cruisefmu.cosim.algorithms.adaptive import Adaptive
from cruisefmu.cosim.algorithms.base import number, one_of, whole
from cruisefmu.cosim.algorithms.gauss_seidel import GaussSeidel
from cruisefmu.cosim.instance import Terminated
from cruisefmu.errors import UserError

SEEN: list = []


class Watching(GaussSeidel):
    name = "watching"
    options = {"gain": number(1e-3, above=0.0), "count": whole(10, 1),
               "mode": one_of("constant", "constant", "linear")}

    def start(self, time_s):
        SEEN.append(("start", time_s))

    def inputs_changed(self, time_s, ports):
        SEEN.append(("inputs_changed", time_s, tuple(map(str, ports))))

    def report(self):
        return {"steps": self.steps,
                "inputs_changed": sum(s[0] == "inputs_changed" for s in SEEN)}

    def close(self):
        SEEN.append(("close", len(self.plan.members)))


class EndsInsideAStep(GaussSeidel):
    name = "ends-inside-a-step"
    options = {"end_at_s": number(0.5)}

    def do_step(self, time_s, step_s):
        super().do_step(time_s, step_s)
        if time_s >= self.settings["end_at_s"] - 1e-9:
            raise Terminated(self.plan.members[0].name, "ended by the test algorithm",
                             time_s + step_s / 2)


class Refusing(GaussSeidel):
    name = "refusing"

    @classmethod
    def check(cls, system):
        if len(system.fmus) > 1:
            raise UserError(f"algorithm {cls.name!r}: runs one instance, the system has "
                            f"{len(system.fmus)}")


class RollsBackEveryStep(Adaptive):
    """The adaptive step with every step taken twice: taken, rolled back through the FMU
    states (fmi2SetFMUstate), and taken again (``forced`` counts them)."""
    name = "rolls-back-every-step"
    forced = 0

    def step(self, time_s, step_s, saved=False):
        super().step(time_s, step_s, saved)
        for node in self.coupling.nodes:
            node.restore()
        RollsBackEveryStep.forced += 1
        super().step(time_s, step_s, saved)
