"""Every command leaves the temporary folder as it found it: `run`, `compare`,
`export-fmu` and `design` in a child process with a TMPDIR of its own, empty afterwards
(the unpacked FMUs, the export's build folder, the FMU engine of a design that fails).
`sweep` (killed workers included) is checked in tests/test_sweep_faults.py, `paper` in
tests/test_paper.py."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from helpers.scenario_files import copy_scenario


@pytest.fixture(scope="module")
def scenario(fmu_dir, tmp_path_factory):
    return copy_scenario("cruise", tmp_path_factory.mktemp("sc"), fmu_dir)


def _command(tmp_path, *argv) -> tuple[subprocess.CompletedProcess, list]:
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = subprocess.run([sys.executable, "-m", "cruisefmu", *map(str, argv)],
                          capture_output=True, text=True, timeout=300,
                          env={**os.environ, "TMPDIR": str(tmp)})
    return proc, sorted(os.listdir(tmp))


def test_run_leaves_nothing_in_tmpdir(scenario, tmp_path):
    proc, left = _command(tmp_path, "run", scenario, "--out", tmp_path / "out", "--quiet",
                          "--stop-time", "1")
    assert proc.returncode == 0 and left == [], (proc.stderr, left)


def test_compare_leaves_nothing_in_tmpdir(scenario, fmu_dir, tmp_path):
    proc, left = _command(tmp_path, "compare", scenario, "--swap-each",
                          f"engine={fmu_dir / 'EngineComplex.fmu'},{fmu_dir / 'EngineSimple.fmu'}",
                          "--out", tmp_path / "out", "--stop-time", "1")
    assert proc.returncode == 0 and left == [], (proc.stderr, left)


def test_export_fmu_leaves_nothing_in_tmpdir(scenario, tmp_path):
    proc, left = _command(tmp_path, "export-fmu", scenario, tmp_path / "cruise.fmu")
    assert proc.returncode == 0 and left == [], (proc.stderr, left)


def test_a_design_against_an_engine_fmu_that_fails_leaves_nothing_in_tmpdir(fmu_dir, tmp_path):
    """The engine FMU is unpacked, the trim at 200 m/s is impossible: exit 2, the FMU's
    folder removed (a design that succeeds closes it the same way, test_design.py)."""
    proc, left = _command(tmp_path, "design", "--engine-fmu", fmu_dir / "EngineSimple.fmu",
                          "--speed", "200", "--out", tmp_path / "d.toml")
    assert proc.returncode == 2 and "power is insufficient" in proc.stderr
    assert left == []
