"""Where numba caches the compiled kernels, and when a cached kernel is stale: per module, on what it imports.

numba stamps a cached function with a hash of the one file that defines it, but a compiled function carries
the code of every jitted function it calls: ``_kernel.advance_lane`` holds a copy of ``fuzzy.sofnn_output``,
so an edit of ``fuzzy.py`` alone would leave the cached kernel running the old network. Here the stamp of a
function in an ``omr_core`` module is a hash over the source of that module and of every ``omr_core`` module
it imports, directly or not (:func:`module_stamp`): a function can only call, or freeze as a constant, what
its module imports. An edit of ``metrics.py`` then recompiles nothing, an edit of ``fuzzy.py`` recompiles the
functions of ``fuzzy``, ``_kernel`` and ``margin`` (which import it), and the rest loads from the cache.

The cache lives in ``$XDG_CACHE_HOME/omr-tuner/numba`` (one sub-folder per source folder, as numba does); a
user's own ``NUMBA_CACHE_DIR`` wins for the folder, and the stamps apply there too.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import os
from pathlib import Path

import numba
from numba.core.caching import CacheImpl, UserProvidedCacheLocator

PACKAGE = Path(__file__).resolve().parent


def internal_imports(path: Path) -> set[Path]:
    """The files of the package (``path``'s top package folder) that the module at ``path`` imports by name.

    Parameters
    ----------
    path : Path
        A module of the package.

    Returns
    -------
    set of Path
        The modules its ``import`` statements name (absolute ``omr_core.…`` or relative), where they exist as
        files: ``from .a import b`` names ``a`` (and ``a.b`` if that is a module), ``from . import b`` names ``b``.
    """
    st = path.stat()
    return set(_imports(path.resolve(), st.st_mtime_ns, st.st_size))


@functools.cache
def _imports(path: Path, mtime_ns: int, size: int) -> frozenset[Path]:
    root = _root(path)
    out: set[Path] = set()
    for node in ast.walk(ast.parse(path.read_bytes())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = path.parents[node.level - 1]
            elif node.module and node.module.split(".")[0] == root.name:
                base = root.parent
            else:
                continue
            target = base.joinpath(*node.module.split(".")) if node.module else base
            if node.module:
                out |= _module_files(target)
            out |= {f for alias in node.names for f in _module_files(target / alias.name)}
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == root.name:
                    out |= _module_files(root.parent.joinpath(*parts))
    out.discard(path)
    return frozenset(out)


def _root(path: Path) -> Path:
    """The top package folder of a module file (the highest ancestor holding an ``__init__.py``)."""
    root = path.parent
    while (root.parent / "__init__.py").exists():
        root = root.parent
    return root


def _module_files(target: Path) -> set[Path]:
    """The file of module ``target`` (``target.py`` or ``target/__init__.py``), if it exists."""
    return {f for f in (target.with_suffix(".py"), target / "__init__.py") if f.is_file()}


def dependencies(path: Path) -> list[Path]:
    """``path`` and every package module it imports, directly or through others, sorted."""
    seen: set[Path] = set()
    todo = [path.resolve()]
    while todo:
        p = todo.pop()
        if p not in seen:
            seen.add(p)
            todo.extend(internal_imports(p) - seen)
    return sorted(seen)


@functools.cache
def _stamp(path: Path, sources: tuple[tuple[Path, int, int], ...]) -> str:
    h = hashlib.sha256()
    for p, _, _ in sources:
        h.update(p.relative_to(_root(path).parent).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def module_stamp(path: Path) -> str:
    """SHA-256 over the source of a module and of every package module it imports (:func:`dependencies`).

    Memoised on the files' modification times and sizes, so an edit while the process runs is seen.
    """
    deps = dependencies(path)
    return _stamp(path.resolve(), tuple((p, (st := p.stat()).st_mtime_ns, st.st_size) for p in deps))


class ModuleStampLocator(UserProvidedCacheLocator):
    """numba's locator for ``numba.config.CACHE_DIR``, stamped with :func:`module_stamp` (package files only)."""

    def get_source_stamp(self) -> str:
        """The stamp a cached function is fresh against: its module and what that imports."""
        return module_stamp(Path(self._py_file))

    @classmethod
    def from_function(cls, py_func, py_file):  # noqa: ANN001, ANN206 - numba's signature
        """The locator of a package function; None (numba's next locator) for any other function."""
        if not Path(py_file).resolve().is_relative_to(PACKAGE):
            return None
        return super().from_function(py_func, py_file)


def configure() -> None:
    """Stamp the package's cached functions per module; cache in ``$XDG_CACHE_HOME/omr-tuner/numba`` by default."""
    if not os.environ.get("NUMBA_CACHE_DIR"):
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
        numba.config.CACHE_DIR = str(base / "omr-tuner" / "numba")
    if ModuleStampLocator not in CacheImpl._locator_classes:
        CacheImpl._locator_classes.insert(0, ModuleStampLocator)


configure()
