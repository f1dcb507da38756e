"""Inputs interpolated inside a Co-Simulation step (FMI 2.0 ``canInterpolateInputs``,
fmi2SetRealInputDerivatives; docs/fmus.md, "Input derivatives").

A slave with this mixin names the continuous inputs it interpolates
(``interpolated_inputs``). fmi2SetRealInputDerivatives gives their first and second time
derivatives at the start of the next communication step (FMI 2.0.4, 4.2.1: "Inputs and
their derivatives are set with respect to the beginning of a communication time step");
inside that step each such input is the polynomial

    u(t0 + s) = u + u' s + u'' s^2 / 2,        0 <= s <= h,

which the slave's right-hand side evaluates at every internal substep
(``inputs_over_step``). The standard leaves open how long derivatives apply; here they
apply to the next fmi2DoStep only: after it they are zero again (a host that sets none
gets the held input), and after a step that succeeds each input that had derivatives holds
its polynomial's value at t0 + h, so an output computed from it directly (the engine's
thrust from the airspeed) is that of the end of the step. fmi2SetReal of an input leaves
its derivatives as they are (a host may set the value before or after them). The
derivatives set are part of the FMU state (``input_derivatives``, absent when there are
none, so the states of a host that never sets them are those of before).

Refused with one line naming the variable or value (fmi2Error, nothing is set): a value
reference that is not one of these inputs, an order other than 1 or 2 (0 is FMI 2.0's
value, set by fmi2SetReal), a value that is not finite; in a state where the standard does
not allow the call (``fmi_states.ALLOWED``), the state machine's refusal.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Callable

from .fmi_states import CallError

MAX_ORDER = 2
KEY = "input_derivatives"  # in the FMU state, when some are set


if TYPE_CHECKING:
    from .members import SlaveMembers
else:
    SlaveMembers = object


class InputInterpolationMixin(SlaveMembers):
    """fmi2SetRealInputDerivatives, the polynomial inputs of a step and their end, for a
    ``ModelSlave`` (put before it among the bases)."""

    interpolated_inputs: tuple[str, ...] = ()

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # name -> [first, second] derivative at the start of the next step
        self._input_derivatives: dict[str, list[float]] = {}
        # (value references, orders) of a call -> its checked plan (``_derivative_plan``)
        self._derivative_plans: dict = {}

    def set_real_input_derivatives(self, vrs, orders, values) -> None:
        """fmi2SetRealInputDerivatives: every value or none."""
        self._allow("fmi2SetRealInputDerivatives")
        if not len(vrs) == len(orders) == len(values):
            raise CallError(
                f"{len(vrs)} value references, {len(orders)} orders and {len(values)} values"
            )
        key = (tuple(vrs), tuple(orders))
        plan = self._derivative_plans.get(key)
        if plan is None:
            plan = self._derivative_plan(vrs, orders)
            if len(self._derivative_plans) < 16:
                self._derivative_plans[key] = plan
        total = sum(values)
        if not (isinstance(total, (int, float)) and total - total == 0.0):  # a NaN, an inf
            for (name, order), value in zip(plan, values):
                if not (isinstance(value, (int, float)) and math.isfinite(value)):
                    raise CallError(
                        f"derivative {order + 1} of {name}={value!r} is not a finite number"
                    )
        new = {name: list(d) for name, d in self._input_derivatives.items()}
        for (name, order), value in zip(plan, values):
            new.setdefault(name, [0.0, 0.0])[order] = float(value)
        self._input_derivatives = {n: d for n, d in new.items() if d != [0.0, 0.0]}

    def _derivative_plan(self, vrs, orders) -> list:
        """[(input name, order - 1)] of a call's value references and orders, or CallError
        naming the first that cannot take a derivative."""
        interpolated = set(self.interpolated_inputs)
        plan = []
        for vr, order in zip(vrs, orders):
            var = self.vars.get(vr) if isinstance(vr, int) else None
            if var is None:
                raise CallError(f"valueReference {vr!r} is not a variable of {self.modelName}")
            if var.name not in interpolated:
                kind = getattr(var.causality, "name", str(var.causality))
                raise CallError(
                    f"{var.name} (valueReference {vr}) is {'an' if kind[0] in 'aeiou' else 'a'} "
                    f"{kind}, not a continuous input: only "
                    f"{', '.join(self.interpolated_inputs)} take derivatives"
                )
            if not (isinstance(order, int) and 1 <= order <= MAX_ORDER):
                raise CallError(
                    f"order {order!r} for {var.name}: expected 1 or 2 (the derivatives this "
                    "FMU interpolates; order 0, the value, is fmi2SetReal's)"
                )
            plan.append((var.name, order - 1))
        return plan

    def inputs_over_step(self, start: float | None) -> Callable[[float], list] | None:
        """t -> the values of ``interpolated_inputs`` at t in the step from ``start`` (their
        polynomials); None when no derivative is set (or ``start`` is None): the inputs
        are held, and the caller integrates them as before."""
        derivatives = self._input_derivatives
        if start is None or not derivatives:
            return None
        d = self.__dict__
        terms = [(d[name], *derivatives.get(name, (0.0, 0.0))) for name in self.interpolated_inputs]

        def at(t: float) -> list:
            s = t - start
            return [u + (d1 + 0.5 * d2 * s) * s for u, d1, d2 in terms]

        return at

    def do_step(self, current_time: float, step_size: float) -> bool:
        """The step with the polynomial inputs; then no derivatives, and after a step that
        succeeded each interpolated input at its polynomial's end. A refused call (an
        exception) keeps them: nothing changes."""
        derivatives = self._input_derivatives
        done = super().do_step(current_time, step_size)  # type: ignore[misc]
        if derivatives:
            self._input_derivatives = {}
            if done:
                d = self.__dict__
                for name, (d1, d2) in derivatives.items():
                    end = d[name] + (d1 + 0.5 * d2 * step_size) * step_size
                    if math.isfinite(end):
                        d[name] = end
                self._dirty = self.inputs_changed = True
        return done

    # ------------------------------------------------------------ the model description
    def to_xml(self, model_options: dict[str, str] | None = None, model_exchange: bool = True):
        options = {"canInterpolateInputs": bool(self.interpolated_inputs), **(model_options or {})}
        return super().to_xml(options, model_exchange)  # type: ignore[misc]

    # ------------------------------------------------------------ the FMU state
    def _get_fmu_state(self) -> dict[str, Any]:
        state = super()._get_fmu_state()  # type: ignore[misc]
        if self._input_derivatives:
            state[KEY] = {n: list(d) for n, d in self._input_derivatives.items()}
        return state

    def _checked_state(self, state) -> dict[str, Any]:
        if not (isinstance(state, dict) and KEY in state):
            return super()._checked_state(state)  # type: ignore[misc]
        derivatives = state[KEY]
        ok = isinstance(derivatives, dict) and all(
            name in self.interpolated_inputs
            and isinstance(d, list)
            and len(d) == MAX_ORDER
            and all(isinstance(v, float) and math.isfinite(v) for v in d)
            for name, d in derivatives.items()
        )
        if not ok:
            raise self._bad_state(
                KEY,
                derivatives,
                "expected {input: [first, second derivative]} of "
                f"{', '.join(self.interpolated_inputs)}",
            )
        rest = super()._checked_state({k: v for k, v in state.items() if k != KEY})  # type: ignore[misc]
        return {**rest, KEY: derivatives}

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        if not (isinstance(state, dict) and KEY in state):
            super()._set_fmu_state(state)  # type: ignore[misc]
            self._input_derivatives = {}
            return
        checked = self._checked_state(state)
        super()._set_fmu_state({k: v for k, v in checked.items() if k != KEY})  # type: ignore[misc]
        self._input_derivatives = {n: list(d) for n, d in checked.get(KEY, {}).items()}
