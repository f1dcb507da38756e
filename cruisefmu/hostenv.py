"""What a non-Python FMI host needs to run the pythonfmu FMUs.

The FMU binary calls the Python C-API but does not link libpython: the host
must load libpython first (LD_PRELOAD), and the embedded interpreter needs
its home (PYTHONHOME) and the site-packages holding numpy and scipy
(PYTHONPATH). ``cruisefmu env`` prints these for the current interpreter.
What else a host must know (resource URI, logging, SIGINT): README, section
"Loading the FMUs in another tool"; tests/c_host/fmu_host.c is a working host.
"""
from __future__ import annotations

import os
import shlex
import sys
import sysconfig


def host_environment() -> dict[str, str]:
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    soname = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY") or ""
    site = sysconfig.get_paths()["purelib"]
    return {"LD_PRELOAD": os.path.join(libdir, soname), "PYTHONHOME": sys.base_prefix,
            "PYTHONPATH": site}


def shell_lines() -> list[str]:
    return [f"export {k}={shlex.quote(v)}" for k, v in host_environment().items()]
