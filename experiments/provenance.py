"""What produced a result: the code (git commit, engine fingerprint) and the libraries.

Every run folder's ``config.json`` carries :func:`provenance`; the sweep results carry
:func:`engine_fingerprint`, so a resume never mixes numbers of different engine code.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import importlib.util
import os
import platform
import subprocess
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

# The modules whose code decides a configuration's numbers. Their hash is stored with the
# results: after any change to them a resume recomputes instead of mixing old and new numbers.
ENGINE_MODULES = ("world.config", "world.engine", "world.seeding", "world.targets", "world.network",
                  "world.inflight", "world.delivery", "world.search", "world.local_step", "world.neighbour_lists",
                  "swarm.control", "swarm.acmommt", "swarm.dynamics", "swarm.memory",
                  "metrics.observation", "metrics.coverage", "metrics.coverage_kernel",
                  "metrics.coverage_cells", "metrics.cells")

# Distribution name -> the key it is recorded under.
LIBRARIES = {"numpy": "numpy", "numba": "numba", "eclipse-zenoh": "zenoh", "msgspec": "msgspec",
             "matplotlib": "matplotlib"}


def engine_fingerprint() -> str:
    """Short hash of the source of ENGINE_MODULES (found without importing them)."""
    digest = hashlib.sha256()
    for name in ENGINE_MODULES:
        spec = importlib.util.find_spec(name)
        origin = spec.origin if spec is not None else None
        digest.update(name.encode())
        digest.update(Path(origin).read_bytes() if origin and os.path.exists(origin) else b"?")
    return digest.hexdigest()[:16]


def project_version() -> str:
    """The installed version of this project (pyproject.toml), or "unknown"."""
    try:
        return importlib.metadata.version("ldrt-swarm")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


@functools.cache
def git_state() -> tuple[str | None, bool | None]:
    """(commit, dirty) of the checkout this code runs from; (None, None) outside git."""
    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True,
                                  timeout=10)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout if done.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    if commit is None:
        return None, None
    status = git("status", "--porcelain", "--untracked-files=no")
    return commit.strip(), (None if status is None else bool(status.strip()))


def library_versions() -> dict[str, str | None]:
    """Python and the libraries that decide numbers or carry messages."""
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for dist, key in LIBRARIES.items():
        try:
            versions[key] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            versions[key] = None
    return versions


def provenance() -> dict[str, Any]:
    """Everything needed to tell whether two runs ran the same code."""
    commit, dirty = git_state()
    return {"version": project_version(), "git_commit": commit, "git_dirty": dirty,
            "engine_fingerprint": engine_fingerprint(), "versions": library_versions(),
            "platform": platform.platform()}
