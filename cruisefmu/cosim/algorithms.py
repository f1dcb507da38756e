"""Co-simulation algorithms behind one small interface: ``setup`` with the instances
in call order, then ``do_step(t, h)`` per communication step.

* ``GaussSeidel``: each instance in turn sets its connected inputs from the latest
  outputs (those of instances earlier in the order already at t + h), steps, and
  reads its connected outputs.
* ``Jacobi``: every instance takes its inputs from time t, then all step, then all
  outputs are read.

A call that returns worse than fmi2Warning raises ``FmuCallError`` (through
``Instance.fail``); a doStep discard with fmi2Terminated true raises ``Terminated``
(docs/master.md).
"""
from __future__ import annotations

import ctypes

from .instance import Instance


def _plan(inst: Instance) -> tuple:
    """What the inner loops need of one instance, flattened."""
    i, o = inst.in_buf, inst.out_buf
    return (inst, inst.component, inst.fast_set_real, i.vr, i.size, i.value, i.n, inst.gather,
            inst.fast_do_step, inst.fast_get_real, o.vr, o.size, o.value, o.n)


class Algorithm:
    """The interface: ``setup(instances)`` once the instances are wired, then
    ``do_step(t, h)`` for the step [t, t + h]."""
    name = ""

    def setup(self, instances: list[Instance]) -> None:
        self._plan = [_plan(inst) for inst in instances]
        self._time, self._step = ctypes.c_double(0.0), ctypes.c_double(0.0)

    def do_step(self, t: float, h: float) -> None:
        raise NotImplementedError


class GaussSeidel(Algorithm):
    name = "gauss-seidel"

    def do_step(self, t: float, h: float) -> None:
        time_, step = self._time, self._step
        time_.value, step.value = t, h
        for (inst, c, set_real, ivr, isize, ival, n_in, gather, do_step, get_real, ovr, osize, oval,
             n_out) in self._plan:
            if n_in:
                ival[:] = [a[i] for a, i in gather]
                status = set_real(c, ivr, isize, ival)
                if status > 1:
                    inst.fail("fmi2SetReal", status)
            status = do_step(c, time_, step, 1)
            if status > 1:
                inst.step_failed(status)
            if n_out:
                status = get_real(c, ovr, osize, oval)
                if status > 1:
                    inst.fail("fmi2GetReal", status)


class Jacobi(Algorithm):
    name = "jacobi"

    def do_step(self, t: float, h: float) -> None:
        time_, step = self._time, self._step
        time_.value, step.value = t, h
        plan = self._plan
        for inst, c, set_real, ivr, isize, ival, n_in, gather, *_ in plan:
            if n_in:
                ival[:] = [a[i] for a, i in gather]
                status = set_real(c, ivr, isize, ival)
                if status > 1:
                    inst.fail("fmi2SetReal", status)
        for inst, c, *_, do_step, _get, _ovr, _osize, _oval, _n in plan:
            status = do_step(c, time_, step, 1)
            if status > 1:
                inst.step_failed(status)
        for inst, c, *_, get_real, ovr, osize, oval, n_out in plan:
            if n_out:
                status = get_real(c, ovr, osize, oval)
                if status > 1:
                    inst.fail("fmi2GetReal", status)


ALGORITHMS = {cls.name: cls for cls in (GaussSeidel, Jacobi)}
