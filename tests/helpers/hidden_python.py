"""Hiding every Python of the machine from a process: a private mount namespace
(``unshare -m``, root only) in which every Python installation is covered and every libpython
masked, so that an FMU that still needs one fails to start."""
from __future__ import annotations

import functools
import os
import shutil
import subprocess
import sys
from pathlib import Path

from .scenario_files import ROOT

CLEAN_ENV = {"PATH": "/usr/bin:/bin"}


@functools.lru_cache(maxsize=1)
def python_installations() -> tuple[list[str], list[str]]:
    """(folders to cover, files to mask): pyenv's, the system's, the project's venv; every
    libpython and python executable outside them."""
    folders = [os.path.realpath(p) for p in ["/root/.pyenv", str(ROOT / ".venv"), sys.prefix,
                                             sys.base_prefix] if os.path.isdir(p)]
    for root in ("/usr/lib", "/usr/local/lib", "/usr/lib64"):
        folders += [os.path.realpath(p) for p in Path(root).glob("python3*") if p.is_dir()]
    libs = []  # every libpython, and the system's python executables (Debian's links libpython in)
    candidates = [p for root in ("/usr/lib", "/usr/local/lib", "/usr/lib64", "/lib") if Path(root).is_dir()
                  for p in Path(root).rglob("libpython3*.so*")]
    candidates += [p for root in ("/usr/bin", "/usr/local/bin") for p in Path(root).glob("python3*")]
    for p in candidates:
        real = os.path.realpath(p)
        if os.path.isfile(real) and not any(real.startswith(f + "/") for f in folders):
            libs.append(real)
    covered = []
    for f in sorted(set(folders), key=len):  # no folder inside one already covered
        if not any(f.startswith(c + "/") or f == c for c in covered):
            covered.append(f)
    return covered, sorted(set(libs))


def hidden_python_script(command: list[str], keep: list[str]) -> str:
    """A shell script for ``unshare -m``: every Python installation covered by an empty
    folder, every libpython masked by /dev/null, the ``keep`` folders (packages an FMU
    records beyond the standard library) mounted back; then a check that no Python is
    left, then ``command``."""
    folders, libs = python_installations()
    lines = ["set -e", "mount --make-rprivate / 2>/dev/null || true",
             'empty=$(mktemp -d); stash=$(mktemp -d)']
    for i, k in enumerate(keep):
        lines += [f"mkdir -p $stash/{i}", f"mount --bind '{k}' $stash/{i}"]
    lines += [f"mount --bind $empty '{f}'" for f in folders]
    lines += [f"mount --bind /dev/null '{lib}'" for lib in libs]
    for i, k in enumerate(keep):
        cover = next((f for f in folders if k.startswith(f + "/")), None)
        if cover:  # a tmpfs over the cover, so the folder can be made inside it
            lines += [f"mount -t tmpfs none '{cover}'", f"mkdir -p '{k}'"]
        lines.append(f"mount --bind $stash/{i} '{k}'")
    lines += ["for p in /root/.pyenv/versions " + " ".join(f"'{f}/bin/python3'" for f in folders)
              + "; do [ -e \"$p\" ] && { echo \"still visible: $p\" >&2; exit 90; }; done",
              "for lib in " + (" ".join(f"'{lib}'" for lib in libs) or "/dev/null")
              + '; do [ -s "$lib" ] && { echo "not masked: $lib" >&2; exit 91; }; done',
              "exec " + " ".join(f"'{c}'" for c in command)]
    return "\n".join(lines) + "\n"


def no_python_available() -> str | None:
    """Why no private mount namespace can be had here, or None."""
    if shutil.which("unshare") is None:
        return "unshare (util-linux) is not installed"
    if os.geteuid() != 0:
        return "a private mount namespace needs root (unshare -m)"
    res = subprocess.run(["unshare", "-m", "true"], capture_output=True, text=True)
    if res.returncode != 0:
        return f"unshare -m fails here: {res.stderr.strip()}"
    return None


def run_without_python(command: list[str], keep: list[str], cwd: Path, timeout: float = 300):
    script = hidden_python_script(command, keep)
    return subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True,
                          cwd=cwd, env=CLEAN_ENV, timeout=timeout)
