"""Numerical models of the ANCE UAV that run inside the cruisefmu FMUs.

Plain functions and frozen dataclasses only: no FMI, no fmpy. Every module
uses relative imports so the package can be bundled into an FMU under a
build-specific name (see ``cruisefmu.fmu_build.build``). Equation numbers refer to
AIAA 2016-3538 as decoded in ``docs/model.md``.
"""
