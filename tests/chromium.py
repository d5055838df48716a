"""Headless Chromium for the live view's browser test, installed by the test run itself.

The README's test command must pass on a fresh machine with nothing installed beforehand, so
the test session provides Debian's chromium and chromium-driver when a selected test needs
them and they are missing: as root with apt-get it installs them once, in one announced line,
before any test runs (an install inside a test would count against its timeout). Anywhere
else it gives the reason in one line, and the browser tests fail with it (they never skip:
a skipped browser test in CI would pass for nothing).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Callable

PACKAGES = ("chromium", "chromium-driver")
PROGRAMS = ("chromium", "chromedriver")
INSTALL_HINT = "apt-get install chromium chromium-driver"
APT_TIMEOUT_S = 900  # a cold mirror: the update and ~100 MB of packages

_missing_reason: str | None = None  # why the browser tests cannot run, once decided


def missing_programs() -> list[str]:
    """The programs the browser test needs that are not on PATH."""
    return [name for name in PROGRAMS if shutil.which(name) is None]


def _apt(args: list[str]) -> subprocess.CompletedProcess:
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    return subprocess.run(["apt-get", *args], capture_output=True, text=True, env=env, timeout=APT_TIMEOUT_S)


def provide(announce: Callable[[str], None]) -> str | None:
    """Make chromium and chromedriver available if they are not; returns None when they are,
    else one line saying what is missing and what to install."""
    missing = missing_programs()
    if not missing:
        return None
    if os.geteuid() != 0 or shutil.which("apt-get") is None:
        return (f"the live view's browser test needs {' and '.join(missing)} on PATH, which this "
                f"user cannot install here: install them ({INSTALL_HINT}, as root)")
    announce(f"installing {' and '.join(PACKAGES)} with apt-get for the live view's browser test "
             "(once; later runs find them)")
    try:
        for step in (["update", "-qq"], ["install", "-y", "-qq", *PACKAGES]):
            done = _apt(step)
            if done.returncode != 0:
                last = (done.stderr.strip() or done.stdout.strip() or "no output").splitlines()[-1]
                return (f"could not install {' and '.join(PACKAGES)} (apt-get {step[0]} exited "
                        f"{done.returncode}: {last}); install them: {INSTALL_HINT}")
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"could not install {' and '.join(PACKAGES)} ({exc}); install them: {INSTALL_HINT}"
    still = missing_programs()
    if still:
        return f"apt-get installed {' and '.join(PACKAGES)} but {' and '.join(still)} is not on PATH"
    return None


def prepare(announce: Callable[[str], None]) -> None:
    """Decide once per test session whether the browser tests can run (installing if needed)."""
    global _missing_reason
    _missing_reason = provide(announce)


def missing_reason() -> str | None:
    """Why the browser tests cannot run (None: they can); for the browser fixture to fail with."""
    if _missing_reason is None and missing_programs():  # the session did not prepare (run alone)
        return f"chromium and chromium-driver must be installed ({INSTALL_HINT})"
    return _missing_reason
