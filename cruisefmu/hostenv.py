"""The environment a host sets up for pythonfmu's own binary, and the libpython a user may
preload instead of the Python an FMU carries.

cruisefmu's runtime (cruisefmu/native) needs no settings: in a Python host it joins the
host's interpreter, elsewhere it starts the CPython the FMU carries. It reads none of
``PYTHONHOME``/``PYTHONPATH``; a libpython of the build's version preloaded with
``LD_PRELOAD`` (or named by ``CRUISEFMU_LIBPYTHON``) is started instead of the carried one.
pythonfmu's binary, which the build ships only when no C compiler is found, needs all three
variables. ``cruisefmu env`` prints them for the current interpreter; README, "Loading the
FMUs in another tool".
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
    return {
        "LD_PRELOAD": os.path.join(libdir, soname),
        "PYTHONHOME": sys.base_prefix,
        "PYTHONPATH": site,
    }


def shell_lines() -> list[str]:
    return [f"export {k}={shlex.quote(v)}" for k, v in host_environment().items()]
