"""Shared fixtures (helpers that are not fixtures live in ``tests/helpers/``).

``fmu_dir``: a directory holding the four freshly built FMUs (EngineSimple.fmu,
EngineComplex.fmu, Airframe.fmu, Autopilot.fmu), built once per test session
from the working tree's components/ with ``cruisefmu.fmu_build.build.build``.

``fmu3_dir``: the same four built as FMI 3.0 FMUs (``build(..., fmi_version="3.0")``), once
per test session.

``user_cache``: (autouse, session) ``XDG_CACHE_HOME`` points into the session's temporary
folder, so no test reads or fills the user's own cache of built FMUs (platformdirs).

``dask_client``: a Client of the session's one Dask LocalCluster (two single-threaded
worker processes, made by the sweep's ``cluster.local_client``), started by the first
test that asks for it and shared by every sweep of the session.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

FMU_MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")


@pytest.fixture(scope="session", autouse=True)
def user_cache(tmp_path_factory):
    folder = tmp_path_factory.mktemp("user_cache")
    before = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(folder)
    yield folder
    if before is None:
        del os.environ["XDG_CACHE_HOME"]
    else:
        os.environ["XDG_CACHE_HOME"] = before


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    from cruisefmu.fmu_build.build import build

    out = tmp_path_factory.mktemp("fmus")
    written = build(out)
    assert sorted(p.name for p in written) == sorted(f"{m}.fmu" for m in FMU_MODELS)
    return out


@pytest.fixture(scope="session")
def fmu3_dir(tmp_path_factory) -> Path:
    from cruisefmu.fmu_build.build import build

    out = tmp_path_factory.mktemp("fmus3")
    written = build(out, fmi_version="3.0")
    assert sorted(p.name for p in written) == sorted(f"{m}.fmu" for m in FMU_MODELS)
    return out


@pytest.fixture(scope="session")
def dask_client():
    from cruisefmu.studies.sweep.cluster import local_client

    with local_client(2) as client:
        yield client
