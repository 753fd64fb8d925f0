"""Where numba caches the compiled kernels: one folder per version of the package's source.

numba only checks the timestamp of the file that defines a cached function, so the cached closed-loop kernel
in ``_kernel.py`` would silently keep an old copy of a function it inlines from ``fuzzy.py`` after an edit.
Keying the cache folder on a hash of every module's source makes any edit compile afresh. A user's own
``NUMBA_CACHE_DIR`` wins.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba


def source_hash() -> str:
    """SHA-256 (first 16 hex digits) over the source of every module of the package."""
    h = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:16]


def configure() -> None:
    """Point numba's cache at ``$XDG_CACHE_HOME/omr-tuner/numba-<source hash>`` unless the user set one."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    numba.config.CACHE_DIR = str(base / "omr-tuner" / f"numba-{source_hash()}")


configure()
