"""Shared fixtures.

``fmu_dir``: a directory holding the four freshly built FMUs (EngineSimple.fmu,
EngineComplex.fmu, Airframe.fmu, Autopilot.fmu), built once per test session
from the working tree's components/ with ``cruisefmu.build.build``.
"""
from __future__ import annotations

from pathlib import Path

import pytest

FMU_MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    from cruisefmu.build import build

    out = tmp_path_factory.mktemp("fmus")
    written = build(out)
    assert sorted(p.name for p in written) == sorted(f"{m}.fmu" for m in FMU_MODELS)
    return out
