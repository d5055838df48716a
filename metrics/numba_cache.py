"""Where numba keeps compiled code: a cache folder keyed by the project's compiled sources.

numba checks only a function's own file when it reuses cached machine code, so a change in a
callee in another module (say metrics/coverage.py, inlined into the engine's loop) would
silently keep running the old code. Keying the cache folder by a hash of every source file
that holds compiled functions makes any such change start from a fresh cache.

This runs when any package with compiled functions is first imported (each package's
``__init__`` imports this module, which lives in the bottom layer so that every package may),
before their compiled functions are declared (the folder is read when a function is
decorated). A ``NUMBA_CACHE_DIR`` set by the user wins. It does not import numba itself.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

_ROOT = Path(__file__).resolve().parents[1]
_PACKAGES = ("metrics", "swarm", "world", "runtime")  # every package that declares njit functions


def source_hash() -> str:
    """Hash of the sources of every module that declares numba-compiled functions."""
    h = hashlib.sha256()
    for package in _PACKAGES:
        for path in sorted((_ROOT / package).rglob("*.py")):
            text = path.read_bytes()
            if b"njit" in text:
                h.update(path.relative_to(_ROOT).as_posix().encode() + b"\0" + text)
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """The cache folder for the current sources."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "ldrt-swarm" / f"numba-{source_hash()}"


CHOSEN_HERE = not os.environ.get("NUMBA_CACHE_DIR")  # False: the user's NUMBA_CACHE_DIR is used
if CHOSEN_HERE:
    _dir = cache_dir()
    # numba reads the variable when it is first imported, which this module does not do: a
    # command that compiles nothing (help, a refused flag, a supervising parent) never loads
    # it. Child processes (agents, sweep workers) inherit the same folder without rehashing.
    os.environ["NUMBA_CACHE_DIR"] = str(_dir)
    if "numba" in sys.modules:  # imported before the project (a user's script): tell it too
        sys.modules["numba"].config.CACHE_DIR = str(_dir)
