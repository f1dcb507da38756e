"""cruisefmu: the ANCE cruise autopilot study as FMI 2.0 co-simulation components.

The public Python API (docs/api.md) is imported on first use, so ``import cruisefmu``
and ``cruisefmu --help`` stay fast::

    import cruisefmu
    result = cruisefmu.simulate("scenarios/velocity_step.toml", stop_time=5.0)
"""

from .version import __version__

_API = {
    "load_scenario": "cruisefmu.api",
    "simulate": "cruisefmu.api",
    "run": "cruisefmu.api",
    "open_system": "cruisefmu.api",
    "with_changes": "cruisefmu.api",
    "SystemBuilder": "cruisefmu.api",
    "inspect_fmu": "cruisefmu.api",
    "export_fmu": "cruisefmu.api",
    "Master": "cruisefmu.cosim.master",
    "RunState": "cruisefmu.cosim.master",
    "InstancePool": "cruisefmu.cosim.instance",
    "SimulationError": "cruisefmu.cosim.instance",
    "FmuCallError": "cruisefmu.cosim.instance",
    "Result": "cruisefmu.cosim.results",
    "read_results": "cruisefmu.cosim.results",
    "FunctionSignal": "cruisefmu.cosim.events",
    "TimedEvent": "cruisefmu.cosim.events",
    "Port": "cruisefmu.cosim.records",
    "TrimInitializer": "cruisefmu.flight.initializer",
    "UserError": "cruisefmu.errors",
    "CruisefmuError": "cruisefmu.errors",
    "OutputError": "cruisefmu.errors",
    "ClusterError": "cruisefmu.errors",
    "Interrupted": "cruisefmu.cosim.interrupts",
}
__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        import importlib

        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'cruisefmu' has no attribute {name!r}")
