"""Co-simulation algorithms: one module per algorithm over one interface
(``base.Algorithm``; docs/master.md, "The algorithm interface").

The algorithm owns the coupling: it gets the system's instances and connections as a
typed plan built once (``coupling.Plan``), owns the value buffers (``coupling.Coupling``)
and moves every value between FMUs, at initialization and in every step. The master keeps
time, events, signals, observers and the run.

Algorithms are known by name through ``ALGORITHMS``, {name: "module:Class"}, the value of a
scenario's ``algorithm.method``; a module is imported only when a scenario names it, and
nothing registers itself at import.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ...errors import UserError
from ..initializers import load_plugin

if TYPE_CHECKING:
    from .base import Algorithm

ALGORITHMS = {
    "gauss-seidel": "cruisefmu.cosim.algorithms.gauss_seidel:GaussSeidel",
    "jacobi": "cruisefmu.cosim.algorithms.jacobi:Jacobi",
    "model-exchange": "cruisefmu.cosim.algorithms.model_exchange:ModelExchange",
    "adaptive": "cruisefmu.cosim.algorithms.adaptive:Adaptive",
}


def algorithm_class(name: str, where: str = "algorithm.method") -> type[Algorithm]:
    """The class ``name`` stands for in ``ALGORITHMS`` (imported now); a one-line UserError
    naming ``where`` for a name that is not there."""
    target = ALGORITHMS.get(name) if isinstance(name, str) else None
    if target is None:
        raise UserError(f"{where}: expected one of {', '.join(ALGORITHMS)}, got {name!r}")
    return load_plugin(target)
