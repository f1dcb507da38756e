"""What the entry module of an FMU on the native runtime runs (``build._entry_source`` fills
it in): the private import of the FMU's slave, with pythonfmu's framework under its private
name only meanwhile, and the bundle compiled at build time (``BYTECODE``) that it loads in a
CPython of the build's version (docs/decisions.md, "The FMUs' runtime")."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from .carried_python import PYTHON_DIR

# The native runtime's entry module. It runs in any CPython >= 3.9 and holds the
# interpreter's import lock throughout, so no other thread imports meanwhile.
# * ``pythonfmu`` (and its submodules) point at the private framework only while
#   the bundle is imported; what a host had under that name is put back after.
# * It imports this FMU's slave only. A bundle package already loaded by an FMU of
#   the same build (the same code: the name is its hash) gets this FMU's folder on
#   its ``__path__`` too, so a host that deleted the other FMU's folder loses nothing.
# * In a CPython of the build's version the modules come from the code compiled at
#   build time (``BYTECODE``; their ``__file__`` is still the source beside it), so
#   nothing is compiled at start-up; any other version compiles the sources. The
#   finder stands just before the path finder: import hooks of the host come first.
# * A failed import removes every module of the bundle and of the framework that it
#   added, so the next FMU loads as if this one had never been tried.
PRIVATE_IMPORT = '''\
import sys as _sys
import _imp
from _frozen_importlib import ModuleSpec as _ModuleSpec
from _frozen_importlib_external import MAGIC_NUMBER as _MAGIC, PathFinder as _PathFinder

_BUNDLE, _FRAMEWORK = {bundle!r}, {framework!r}
_HERE = __file__.rpartition("/")[0]


def _ours(name, prefixes):
    return any(name == p or name.startswith(p + ".") for p in prefixes)


class _Compiled:
    """Finds the bundle's modules in the code compiled at build time."""

    def __init__(self, table):
        self.table = table

    def find_spec(self, name, path=None, target=None):
        entry = self.table.get(name)
        if entry is None:
            return None
        package, relative, code = entry
        origin = _HERE + "/" + relative
        spec = _ModuleSpec(name, _Loader(code), origin=origin, is_package=package)
        spec.has_location = True
        if package:
            spec.submodule_search_locations = [origin.rpartition("/")[0]]
        return spec


class _Loader:
    def __init__(self, code):
        self.code = code

    def create_module(self, spec):
        return None

    def exec_module(self, module):
        import marshal
        exec(marshal.loads(self.code), module.__dict__)


def _compiled():
    try:
        with open(_HERE + {bytecode!r}, "rb") as f:
            data = f.read()
    except OSError:
        return None
    if data[:len(_MAGIC)] != _MAGIC:
        return None
    import marshal
    return _Compiled(marshal.loads(data[len(_MAGIC):]))


_imp.acquire_lock()
try:
    _before = set(_sys.modules)
    _hidden = {{n: _sys.modules.pop(n) for n in list(_sys.modules) if _ours(n, ("pythonfmu",))}}
    _finder = _compiled()
    if _finder is not None:  # where it stands in for the sources: the host's finders go first
        _at = [i for i, f in enumerate(_sys.meta_path) if f is _PathFinder]
        _sys.meta_path.insert(_at[0] if _at else len(_sys.meta_path), _finder)
    try:
        for _n in (_BUNDLE, _BUNDLE + ".slaves", _FRAMEWORK):
            _paths = getattr(_sys.modules.get(_n), "__path__", None)
            _mine = _HERE + "/" + _n.replace(".", "/")
            if _paths is not None and _mine not in _paths:
                _paths.append(_mine)
        __import__(_FRAMEWORK + ".fmi2slave")
        for _n in [n for n in _sys.modules if _ours(n, (_FRAMEWORK,))]:
            _sys.modules["pythonfmu" + _n[len(_FRAMEWORK):]] = _sys.modules[_n]
        __import__({slave!r})
    except BaseException:
        for _n in set(_sys.modules) - _before:
            if _ours(_n, (_BUNDLE, _FRAMEWORK)):
                del _sys.modules[_n]
        raise
    finally:
        if _finder is not None:
            _sys.meta_path.remove(_finder)
        for _n in [n for n in _sys.modules if _ours(n, ("pythonfmu",))]:
            del _sys.modules[_n]
        _sys.modules.update(_hidden)
finally:
    _imp.release_lock()
{model} = _sys.modules[{slave!r}].{model}
'''
BYTECODE = (
    f"/{PYTHON_DIR}/bytecode.bin"  # in resources/: the bundle compiled for the carried CPython
)


def compiled_bundle(stage: Path, packages: list[str]) -> bytes:
    """The modules of ``packages`` (folders in the stage) compiled by this interpreter:
    its magic number, then a marshalled {module: (is package, path in resources/, marshalled
    code)}: only the modules an FMU imports are unmarshalled."""
    import marshal

    table = {}
    for package in packages:
        for source in sorted((stage / package).rglob("*.py")):
            rel = source.relative_to(stage)
            parts = rel.with_suffix("").parts
            is_package = parts[-1] == "__init__"
            name = ".".join(parts[:-1] if is_package else parts)
            code = compile(source.read_bytes(), rel.as_posix(), "exec", dont_inherit=True)
            table[name] = (is_package, rel.as_posix(), marshal.dumps(code))  # loaded when imported
    return importlib.util.MAGIC_NUMBER + marshal.dumps(table)
