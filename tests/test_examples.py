"""examples/: each script runs on the session's FMUs, prints its comparison and
writes its figure."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXPECTED = {
    "swap_engine.py": ("EngineComplex", "EngineSimple", "full throttle s", "swap_engine.png"),
    "doublet.py": ("completed: gamma from", "altitude", "doublet.png"),
    "monte_carlo.py": ("trim throttle: mean", "completed", "monte_carlo.png"),
}


@pytest.fixture(scope="module")
def ran(fmu_dir, tmp_path_factory):
    """script -> (completed process, output folder), each script run once."""
    done = {}

    def run(script):
        if script not in done:
            out = tmp_path_factory.mktemp(script.replace(".py", ""))
            done[script] = (subprocess.run(
                [sys.executable, str(ROOT / "examples" / script), "--fmus", str(fmu_dir),
                 "--out", str(out)], capture_output=True, text=True, timeout=300, cwd=out), out)
        return done[script]
    return run


@pytest.mark.parametrize("script", sorted(EXPECTED))
def test_example_runs_and_writes_its_figure(script, ran):
    res, out = ran(script)
    assert res.returncode == 0, res.stderr[-2000:]
    for text in EXPECTED[script][:-1]:
        assert text in res.stdout, (text, res.stdout)
    assert (out / EXPECTED[script][-1]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "Traceback" not in res.stderr


def test_the_swap_example_shows_the_engines_differ(ran):
    res, _ = ran("swap_engine.py")
    rows = {line.split()[0]: line.split() for line in res.stdout.splitlines()
            if line.startswith("Engine")}
    # the complex engine has less power to spare: longer at full throttle, higher throttle
    assert float(rows["EngineComplex"][3]) > float(rows["EngineSimple"][3])
    assert float(rows["EngineComplex"][4]) > float(rows["EngineSimple"][4])
