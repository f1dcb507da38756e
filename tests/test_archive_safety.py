"""Untrusted archives stay in their folder: hostile SSP packages and FMUs, built from
what `cruisefmu export-ssp` writes, are refused with one line naming the package and
the member (exit 2), and nothing is written outside the extraction folder, which is
removed again; XML with a DTD or entities is refused before it is expanded."""
from __future__ import annotations

import os
import tempfile
import uuid
import warnings
import zipfile
from pathlib import Path

import pytest
from hypothesis import given, settings, strategies as st

from cruisefmu.cli import main
from cruisefmu.cosim import archive
from cruisefmu.cosim.archive import SafeArchive, name_problem, unpack_fmu
from cruisefmu.errors import UserError

from helpers.scenario_files import copy_scenario

AIRFRAME = "resources/Airframe.fmu"


@pytest.fixture(scope="module")
def exported(tmp_path_factory, fmu_dir) -> Path:
    """cruise.ssp as `cruisefmu export-ssp scenarios/cruise.toml` writes it."""
    folder = tmp_path_factory.mktemp("exported")
    assert main(["export-ssp", str(copy_scenario("cruise", folder, fmu_dir)),
                 str(folder / "cruise.ssp")]) == 0
    return folder / "cruise.ssp"


def members_of(package: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(package) as z:
        return {n: z.read(n) for n in z.namelist()}


def write_zip(path: Path, entries) -> Path:
    """``entries``: (name, bytes) pairs, duplicates kept as they are."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zipfile warns on a duplicate name; we want one
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
            for name, data in entries:
                z.writestr(zipfile.ZipInfo(name), data)
    return path


def with_airframe_at(exported: Path, dest: Path, member: str) -> Path:
    """The exported package plus a copy of the Airframe's entry named ``member``, the
    SSD's Airframe ``source`` pointing at it (the issue's evil.ssp)."""
    files = members_of(exported)
    ssd = files["SystemStructure.ssd"].decode()
    assert f'source="{AIRFRAME}"' in ssd
    files["SystemStructure.ssd"] = ssd.replace(f'source="{AIRFRAME}"', f'source="{member}"').encode()
    return write_zip(dest, list(files.items()) + [(member, files[AIRFRAME])])


def tree(root: Path) -> dict[str, int]:
    """Every path under ``root`` with its size (folders -1)."""
    out = {}
    for folder, dirs, files in os.walk(root):
        for d in dirs:
            out[os.path.relpath(os.path.join(folder, d), root)] = -1
        for f in files:
            p = os.path.join(folder, f)
            out[os.path.relpath(p, root)] = os.lstat(p).st_size
    return out


@pytest.fixture
def sandbox(tmp_path, monkeypatch):
    """tmp_path holding the package, a private temporary folder (where the reader
    extracts) and an `outside` folder the hostile names aim at."""
    private = tmp_path / "tmp"
    private.mkdir()
    (tmp_path / "outside").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(private))
    return tmp_path


def refused(package: Path, root: Path, capsys, *expected: str) -> str:
    """`cruisefmu run package` exits 2 with one line holding ``expected``, and the tree
    under ``root`` (temporary folder included) and the file system root are unchanged."""
    before, top = tree(root), sorted(os.listdir("/"))
    status = main(["run", str(package), "--stop-time", "1", "--quiet", "--no-plots",
                   "--out", str(root / "run")])
    err = capsys.readouterr().err.strip()
    assert status == 2, err
    assert len(err.splitlines()) == 1 and str(package) in err, err
    for text in expected:
        assert text in err, err
    assert "Traceback" not in err
    assert tree(root) == before
    assert sorted(os.listdir("/")) == top
    return err


def test_the_issue_evil_ssp_climbing_a_dozen_folders_is_refused(exported, sandbox, capsys):
    escape = f"cruisefmu-evil-{uuid.uuid4().hex[:8]}"
    member = "../" * 12 + f"{escape}/Airframe.fmu"
    package = with_airframe_at(exported, sandbox / "evil.ssp", member)
    refused(package, sandbox, capsys, repr(member), "'..'")
    assert not Path("/", escape).exists()


@pytest.mark.parametrize("member, why", [
    ("../../outside/Airframe.fmu", "'..'"),                      # into tmp_path/outside
    ("resources/../../../outside/Airframe.fmu", "'..'"),
    ("..", "'..'"),                                              # the extraction folder's parent
    ("/ABSOLUTE/outside/Airframe.fmu", "absolute"),
    ("..\\..\\outside\\Airframe.fmu", "backslash"),
    ("C:/outside/Airframe.fmu", "drive letter"),
    ("resources/./Airframe2.fmu", "'.' component"),
    ("resources//Airframe2.fmu", "empty"),
])
def test_a_member_that_could_land_outside_the_folder_is_refused(member, why, exported, sandbox,
                                                                  capsys):
    member = member.replace("/ABSOLUTE", str(sandbox))
    package = with_airframe_at(exported, sandbox / "evil.ssp", member)
    refused(package, sandbox, capsys, repr(member), why)
    assert not any((sandbox / "outside").iterdir())


@pytest.mark.parametrize("second", [AIRFRAME, "resources/AIRFRAME.fmu", "resources/airframe.fmu"])
def test_a_duplicate_member_is_refused(second, exported, sandbox, capsys):
    files = members_of(exported)
    package = write_zip(sandbox / "dup.ssp", list(files.items())
                        + [(second, files["resources/EngineComplex.fmu"])])
    refused(package, sandbox, capsys, repr(second), "a second member")


def test_a_file_that_is_also_a_folder_is_refused(exported, sandbox, capsys):
    files = members_of(exported)
    package = write_zip(sandbox / "clash.ssp", [("resources", b"x")] + list(files.items()))
    refused(package, sandbox, capsys, "'resources'", "also the folder")


def test_a_package_declaring_more_than_the_limit_is_refused_unread(exported, sandbox, capsys):
    """A zip bomb's central directory says what it expands to: 3 GiB here, over 2 GiB."""
    files = members_of(exported)
    with zipfile.ZipFile(sandbox / "bomb.ssp", "w", zipfile.ZIP_DEFLATED) as z:
        for n, d in files.items():
            z.writestr(n, d)
        z.writestr("resources/bomb.bin", b"\0" * 1000)
        z.filelist[-1].file_size = 3 * 1024 ** 3  # written into the central directory on close
    refused(sandbox / "bomb.ssp", sandbox, capsys, "'resources/bomb.bin'",
            f"more than {archive.MAX_TOTAL_BYTES} bytes")


def test_a_member_that_really_expands_past_the_limit_is_not_unpacked(exported, sandbox, capsys,
                                                                      monkeypatch):
    """An honest deflated member of 3 MiB of zeros (3 kB packed) where the limit leaves
    2 MiB beyond what the package's own members hold."""
    with zipfile.ZipFile(exported) as z:
        own = sum(info.file_size for info in z.infolist())
    limit = own + 2 * 1024 ** 2
    monkeypatch.setattr(archive, "MAX_TOTAL_BYTES", limit)
    package = sandbox / "bomb.ssp"
    package.write_bytes(exported.read_bytes())
    with zipfile.ZipFile(package, "a", zipfile.ZIP_DEFLATED) as z:
        z.writestr("resources/zeros.bin", b"\0" * (3 * 1024 ** 2))
    assert package.stat().st_size - exported.stat().st_size < 500_000
    refused(package, sandbox, capsys, "'resources/zeros.bin'", f"expand to more than {limit} bytes")


def test_a_member_longer_than_it_declares_is_refused_and_removed(exported, sandbox, capsys):
    """The Airframe's entry declares 1000 bytes: reading stops there and the CRC fails."""
    files = members_of(exported)
    with zipfile.ZipFile(sandbox / "liar.ssp", "w", zipfile.ZIP_DEFLATED) as z:
        for n, d in files.items():
            z.writestr(n, d)
            if n == AIRFRAME:
                z.filelist[-1].file_size = 1000
    refused(sandbox / "liar.ssp", sandbox, capsys, repr(AIRFRAME), "corrupt")


def test_a_package_of_too_many_members_is_refused(exported, sandbox, capsys):
    files = members_of(exported)
    extra = [(f"resources/many/{i}.txt", b"") for i in range(archive.MAX_MEMBERS)]
    package = write_zip(sandbox / "many.ssp", list(files.items()) + extra)
    refused(package, sandbox, capsys, f"more than the {archive.MAX_MEMBERS} an archive may hold")


LAUGHS = ('<!DOCTYPE ssd:SystemStructureDescription [<!ENTITY a0 "lol">'
          + "".join(f'<!ENTITY a{i} "{f"&a{i - 1};" * 10}">' for i in range(1, 10)) + "]>")


def test_an_ssd_with_a_dtd_and_entity_expansion_is_refused(exported, sandbox, capsys):
    files = members_of(exported)
    ssd = files["SystemStructure.ssd"].decode()
    head, rest = ssd.split("?>", 1)
    files["SystemStructure.ssd"] = (head + "?>" + LAUGHS + rest.replace(
        'name="cruise"', 'name="&a9;"', 1)).encode()
    package = write_zip(sandbox / "laughs.ssp", files.items())
    refused(package, sandbox, capsys, "SystemStructure.ssd", "DTD")


def test_an_ssv_with_an_external_entity_is_refused(exported, sandbox, capsys):
    secret = sandbox / "outside" / "secret.txt"
    secret.write_text("not for the package")
    files = members_of(exported)
    ssv = files["resources/engine.ssv"].decode()
    head, rest = ssv.split("?>", 1)
    files["resources/engine.ssv"] = (
        f'{head}?><!DOCTYPE ssv:ParameterSet [<!ENTITY x SYSTEM "file://{secret}">]>'
        + rest.replace('version="1.0"', 'version="&x;"', 1)).encode()
    package = write_zip(sandbox / "xxe.ssp", files.items())
    refused(package, sandbox, capsys, "resources/engine.ssv", "DTD")


# ------------------------------------------------------------------ FMUs


def hostile_fmu(fmu_dir: Path, dest: Path, extra=(), description=None) -> Path:
    files = members_of(fmu_dir / "EngineSimple.fmu")
    if description is not None:
        files["modelDescription.xml"] = description(files["modelDescription.xml"].decode()).encode()
    return write_zip(dest, list(files.items()) + list(extra))


@pytest.mark.parametrize("case, expected", [
    ("climbing member", "member '../escaped.txt'"),
    ("duplicate member", "member 'modelDescription.xml': refused: a second member"),
    ("dtd", "modelDescription.xml: refused: it declares a DTD"),
])
def test_a_hostile_fmu_is_refused_before_fmpy_reads_or_unpacks_it(case, expected, fmu_dir, sandbox,
                                                                   capsys):
    fmu = sandbox / "bad.fmu"
    if case == "climbing member":
        hostile_fmu(fmu_dir, fmu, [("../escaped.txt", b"x")])
    elif case == "duplicate member":
        hostile_fmu(fmu_dir, fmu, [("modelDescription.xml", b"<fmiModelDescription/>")])
    else:
        hostile_fmu(fmu_dir, fmu, description=lambda md: md.replace(
            "?>", '?><!DOCTYPE fmiModelDescription [<!ENTITY x SYSTEM "file:///etc/passwd">]>', 1))
    before = tree(sandbox)
    assert main(["inspect", str(fmu)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(fmu) in err and expected in err, err
    scenario = copy_scenario("cruise", sandbox / "sc", fmu_dir)
    before = tree(sandbox)
    assert main(["run", str(scenario), "--swap", f"engine={fmu}", "--stop-time", "1", "--quiet",
                 "--no-plots", "--out", str(sandbox / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err, err
    assert tree(sandbox) == before
    (sandbox / "tmp" / "unpacked").mkdir()
    with pytest.raises(UserError, match="refused"):
        unpack_fmu(fmu, sandbox / "tmp" / "unpacked")
    assert not any((sandbox / "tmp" / "unpacked").iterdir())


def test_a_sound_fmu_unpacks_as_fmpy_would(fmu_dir, tmp_path):
    from fmpy import extract
    ours = unpack_fmu(fmu_dir / "Airframe.fmu", tmp_path / "ours")
    theirs = Path(extract(str(fmu_dir / "Airframe.fmu"), str(tmp_path / "fmpy")))
    assert tree(ours) == tree(theirs) and len(tree(ours)) > 5
    for name in ("modelDescription.xml", "binaries/linux64/Airframe.so"):
        assert (ours / name).read_bytes() == (theirs / name).read_bytes()


# ------------------------------------------------------------------ any name

NAME_PARTS = st.sampled_from(["a", "B", "b", ".", "..", "...", "", "/", "\\", ":", "C:", "~",
                              "\x00", "\n", " ", "é", "e\u0301", "%2e%2e", "resources"])


@settings(max_examples=150, deadline=None)
@given(st.lists(st.lists(NAME_PARTS, min_size=1, max_size=8).map("".join), min_size=1, max_size=5))
def test_whatever_names_an_archive_accepts_resolve_inside_its_folder(names):
    """Generated member names: every accepted archive unpacks only inside its folder, and
    an accepted name has none of the refused forms."""
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        package = root / "p.zip"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with zipfile.ZipFile(package, "w") as z:
                for i, name in enumerate(names):
                    z.writestr(zipfile.ZipInfo(name), str(i))
        stored = zipfile.ZipFile(package).namelist()  # zipfile cuts a name at a NUL
        folder = root / "inside" / "x"
        folder.mkdir(parents=True)
        try:
            with SafeArchive(package) as a:
                a.extract_all(folder)
        except UserError as exc:
            assert len(str(exc).splitlines()) == 1
            assert not any(folder.iterdir())
            return
        for name in stored:
            assert name_problem(name) is None
            assert not name.startswith("/") and ".." not in name.split("/")
            assert "\\" not in name and ":" not in name
        assert len({n.casefold() for n in stored}) == len(stored)
        written = {p for p in root.rglob("*") if p.is_file()}
        assert written - {package} <= {p for p in folder.rglob("*")}
        for p in written - {package}:
            assert p.resolve().is_relative_to(folder.resolve())
        assert len(written - {package}) == len([n for n in stored if not n.endswith("/")])


def test_the_documented_limits_are_the_code_s():
    root = Path(__file__).resolve().parents[1]
    security = (root / "docs" / "security.md").read_text()
    scenarios = (root / "docs" / "scenarios.md").read_text()
    gib, members = f"{archive.MAX_TOTAL_BYTES / 1024 ** 3:g} GiB", f"{archive.MAX_MEMBERS:,}".replace(",", " ")
    for text in (security, scenarios):
        assert gib in " ".join(text.split()) and members in " ".join(text.split()), (gib, members)
