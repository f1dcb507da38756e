"""The static FMU checkers the tests run on every FMU they ship or write: fmpy's
``validate_fmu`` and fmu-manipulation-toolbox's ``fmutool -check``."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from fmpy.validation import validate_fmu


def assert_checkers_clean(fmu: Path | str, version: str = "2.0") -> None:
    """fmpy validation finds no problem, and ``fmutool -check`` reports compliance with FMI
    ``version`` (2.0 or 3.0) with no semantic error and no ERROR, CRITICAL or WARNING line."""
    assert validate_fmu(str(fmu)) == []
    tool = Path(sys.executable).with_name("fmutool")
    res = subprocess.run([str(tool), "-input", str(fmu), "-check"], capture_output=True,
                         text=True, timeout=120)
    out = res.stdout + res.stderr
    assert res.returncode == 0, out
    assert f"This FMU seems to be compliant with FMI-{version}." in out
    assert f"No semantic error against the FMI-{version[0]} standard." in out
    assert not re.search(r"^\s*(ERROR|CRITICAL|WARNING)\b", out, re.M), out
