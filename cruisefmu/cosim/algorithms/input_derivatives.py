"""The input derivatives an algorithm gives an FMU that interpolates its inputs
(``canInterpolateInputs``; docs/master.md, "Input extrapolation").

With linear or quadratic extrapolation, such an FMU is given each continuous connected
input's polynomial itself: its value at t (fmi2SetReal) and its first (and, quadratic,
second) derivative at t (one fmi2SetRealInputDerivatives), which it integrates inside the
step, instead of the polynomial's mean over the step held. The other FMUs keep the mean.
"""

from __future__ import annotations

from ctypes import c_double, c_int, c_size_t, c_uint

from ..fmi2 import WARNING

CALL = "fmi2SetRealInputDerivatives"


def interpolates(info, instance) -> bool:
    """Whether the FMU (``FmuInfo``) declares canInterpolateInputs and its instance (FMI
    2.0 Co-Simulation) can be called with derivatives."""
    cs = getattr(info.description, "coSimulation", None)
    calls = getattr(instance, "calls", None)
    return (
        bool(getattr(cs, "canInterpolateInputs", False))
        and info.description.fmiVersion.startswith("2.")
        and calls is not None
        and calls.has(CALL)
    )


class InputDerivatives:
    """One member's continuous connected inputs (``positions``, indexes into its inputs)
    and the buffers of its fmi2SetRealInputDerivatives: each input once per order, 1 up to
    ``order``."""

    def __init__(self, node, positions: tuple, order: int):
        inst = node.instance
        self.node, self.positions, self.order = node, positions, order
        vrs = [inst.vr(node.member.inputs[i]) for i in positions]
        n = len(vrs) * order
        self.n = c_size_t(n)
        self.vr = (c_uint * n)(*[v for v in vrs for _ in range(order)])
        self.orders = (c_int * n)(*[k for _ in vrs for k in range(1, order + 1)])
        self.values = (c_double * n)()
        self.mask = [False] * len(node.member.inputs)
        for i in positions:
            self.mask[i] = True
        self._call = inst.calls.input_derivatives_call()

    def set(self, derivatives) -> None:
        """fmi2SetRealInputDerivatives of ``derivatives``: (first, second) per position."""
        values = self.values
        if self.order == 1:
            values[:] = [d1 for d1, _ in derivatives]
        else:
            values[:] = [d for pair in derivatives for d in pair]
        status = self._call(self.node.component, self.vr, self.n, self.orders, values)
        if status > WARNING:
            self.node.instance.fail(CALL, status)


def of_members(system, coupling, order: int) -> list:
    """Per node of ``coupling``, its ``InputDerivatives`` (an FMU that interpolates, with
    continuous connected inputs) or None."""
    out: list = []
    for node in coupling.nodes:
        member = node.member
        info = system.fmus[member.name]
        if not (order and interpolates(info, node.instance)):
            out.append(None)
            continue
        variability = {v.name: v.variability for v in info.description.modelVariables}
        positions = tuple(
            i for i, name in enumerate(member.inputs) if variability.get(name) == "continuous"
        )
        out.append(InputDerivatives(node, positions, order) if positions else None)
    return out
