"""The master, a process that already runs Python, leaves an FMU's carried CPython
packed (cruisefmu/cosim/python_host.py): the runtime joins the master's interpreter, so
the instance runs without it, and every other member is unpacked as before."""
from __future__ import annotations

import zipfile
from pathlib import Path

from cruisefmu.api import load_scenario
from cruisefmu.cosim.archive import SafeArchive, unpack_fmu
from cruisefmu.cosim.master import Master
from cruisefmu.cosim.python_host import RECORD, carried_interpreter
from cruisefmu.cosim.records import Port
from cruisefmu.cosim.system import build_system

from helpers.scenario_files import copy_scenario


def files_under(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}


def test_the_carried_interpreter_is_the_libpython_and_standard_library_the_record_names(fmu_dir):
    with SafeArchive(fmu_dir / "Airframe.fmu") as fmu:
        left = carried_interpreter(fmu)
        record = fmu.read(RECORD).decode()
    assert any(name.startswith("resources/python/libpython3.") for name in left)
    assert any(name.endswith(".zip") for name in left) and "resources/python/lib-dynload" in left
    for name in left:
        assert f" {name[len('resources/'):]}\n" in record


def test_an_instance_of_the_master_runs_without_the_carried_interpreter_unpacked(fmu_dir, tmp_path):
    scenario = copy_scenario("cruise", tmp_path, fmu_dir)
    system = build_system(load_scenario(scenario))
    master = Master(system)
    master.instantiate()
    try:
        for inst in master.instances.values():
            unpacked = files_under(Path(inst.unzipdir))
            assert not [n for n in unpacked if "libpython" in n or n.endswith(".zip")
                        or "lib-dynload" in n], inst.name
            assert "modelDescription.xml" in unpacked and "resources/python/bytecode.bin" in unpacked
        master.initialize()
        master.simulate_until(1.0)
        assert abs(master.algorithm.values()[Port("airframe", "airspeed_mps")] - 54.0) < 1e-6
    finally:
        master.close()


def test_everything_but_the_carried_interpreter_is_unpacked(fmu_dir, tmp_path):
    whole = files_under(unpack_fmu(fmu_dir / "EngineComplex.fmu", tmp_path / "whole"))
    part = files_under(unpack_fmu(fmu_dir / "EngineComplex.fmu", tmp_path / "part",
                                  leave=carried_interpreter))
    left = whole - part
    assert part < whole and left
    assert all(n.startswith("resources/python/") and n != "resources/python/bytecode.bin"
               for n in left)


def test_a_record_cannot_leave_the_binary_or_anything_outside_resources_packed(tmp_path):
    fmu = tmp_path / "odd.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription/>")
        z.writestr("binaries/linux64/odd.so", b"\x7fELF")
        z.writestr("resources/python/libpython3.11.so.1.0", b"")
        z.writestr(RECORD, "libpython ../binaries/linux64/odd.so\nstdlib ../modelDescription.xml\n"
                           "libpython python/libpython3.11.so.1.0\nmodule odd\n")
    unpacked = files_under(unpack_fmu(fmu, tmp_path / "out", leave=carried_interpreter))
    assert unpacked == {"modelDescription.xml", "binaries/linux64/odd.so", RECORD}


def test_an_fmu_without_the_record_unpacks_whole(tmp_path):
    fmu = tmp_path / "plain.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription/>")
        z.writestr("resources/python/lib.zip", b"")
    unpacked = files_under(unpack_fmu(fmu, tmp_path / "out", leave=carried_interpreter))
    assert unpacked == {"modelDescription.xml", "resources/python/lib.zip"}
