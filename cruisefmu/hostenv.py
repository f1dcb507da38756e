"""Environment settings for FMI hosts that want to override what an FMU recorded.

The FMUs' own binary (cruisefmu/native) needs no settings: it starts the
Python recorded at build time. These variables take precedence over the
record: a libpython already loaded (LD_PRELOAD) is used instead of the
recorded one, PYTHONHOME replaces the recorded home and standard library,
PYTHONPATH the recorded site-packages (CRUISEFMU_LIBPYTHON names another
libpython without preloading it). pythonfmu's binary, which the build ships
when no C compiler is found, needs all three. ``cruisefmu env`` prints them
for the current interpreter; README, "Loading the FMUs in another tool".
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
