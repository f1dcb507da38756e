"""A modelDescription.xml of another FMI version, or without what FMI 2.0 requires, is one
line naming the FMU file, exit 2, from `inspect`, from `run --swap` and from a scenario
(cruisefmu.cosim.fmi_versions, checked before fmpy reads the file); FMI 3.0's own checks."""
from __future__ import annotations

import re
import zipfile
from pathlib import Path

import pytest

from cruisefmu.cli import main

from helpers.scenario_files import copy_scenario

SUPPORTED = "(cruisefmu reads FMI 2.0 and 3.0)"


def _edited(fmu: Path, out: Path, pattern: bytes, replacement: bytes) -> Path:
    """A copy of ``fmu`` with its model description edited (the first match replaced)."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                data, n = re.subn(pattern, replacement, data, count=1)
                assert n == 1, pattern
            dst.writestr(info, data)
    return out


CASES = {
    "4.0": (rb'fmiVersion="2.0"', b'fmiVersion="4.0"', f"FMI 4.0 is not supported {SUPPORTED}"),
    "3.0": (rb'fmiVersion="2.0"', b'fmiVersion="3.0"',
            "<fmiModelDescription> has no instantiationToken attribute (FMI 3.0 requires it)"),
    "1.0": (rb'fmiVersion="2.0"', b'fmiVersion="1.0"', f"FMI 1.0 is not supported {SUPPORTED}"),
    "missing": (rb' fmiVersion="2.0"', b"", f"has no fmiVersion attribute {SUPPORTED}"),
    "guid": (rb' guid="[^"]*"', b"", "<fmiModelDescription> has no guid attribute"),
    "modelIdentifier": (rb'(<CoSimulation [^>]*) modelIdentifier="[^"]*"', rb"\1",
                        "<CoSimulation> has no modelIdentifier attribute"),
    "valueReference": (rb' valueReference="[^"]*"', b"",
                       "ScalarVariable 1 ('throttle_norm') has no valueReference attribute"),
}


CASES3 = {  # an FMI 3.0 FMU's model description without what FMI 3.0 requires
    "token3": (rb' instantiationToken="[^"]*"', b"",
               "<fmiModelDescription> has no instantiationToken attribute (FMI 3.0 requires it)"),
    "valueReference3": (rb'(<Float64 name="throttle_norm") valueReference="[^"]*"', rb"\1",
                        "Float64 2 ('throttle_norm') has no valueReference attribute (FMI 3.0 "
                        "requires it)"),
}


@pytest.mark.parametrize("case", [*CASES, *CASES3])
def test_another_fmi_version_or_a_missing_attribute_is_one_line_exit_2(case, fmu_dir, fmu3_dir,
                                                                       tmp_path, capsys):
    pattern, replacement, expected = {**CASES, **CASES3}[case]
    source = (fmu3_dir if case in CASES3 else fmu_dir) / "EngineSimple.fmu"
    fmu = _edited(source, tmp_path / "Engine.fmu", pattern, replacement)
    scenario = copy_scenario("cruise", tmp_path, fmu_dir)
    for argv in (["inspect", fmu],
                 ["run", scenario, "--swap", f"engine={fmu}", "--quiet", "--out", tmp_path / "o"]):
        status = main([str(a) for a in argv])
        err = capsys.readouterr().err
        lines = err.strip().splitlines()
        assert status == 2 and len(lines) == 1 and "Traceback" not in err, err
        assert f"{fmu}: " in lines[0] and expected in lines[0], lines[0]
    assert not (tmp_path / "o" / "run.json").exists()

