"""Separate hosts for tests: Linux network namespaces joined by a virtual switch.

A :class:`NetnsLab` makes one namespace per named host plus one for the switch (a Linux
bridge). Each host has one interface, ``eth0``, the end of a veth pair whose other end is a
port of the bridge, with an address in the private ``10.200.0.0/24``; that subnet exists only
inside the lab's namespaces, so nothing outside this machine is ever addressed and two labs
(parallel test runs) never see each other. Hosts run commands with ``ip netns exec``.
:meth:`Host.link_down` / :meth:`Host.link_up` cut and restore the host's cable (the switch
port), the fault the wall-clock tests inject.

Cleanup always happens: :meth:`NetnsLab.close` (context manager, pytest fixture) kills every
process left in the lab's namespaces, by pid, and deletes the namespaces; a
``weakref.finalize`` does the same at interpreter exit if nobody closed the lab; and a new lab
first removes namespaces left by earlier runs of this harness whose creating process is gone
(names carry the creator's pid). Needs root and ``ip`` (iproute2).

Example::

    with NetnsLab(["broker", "agents-a", "agents-b"]) as lab:
        router = lab["broker"].popen([sys.executable, "router.py", lab["broker"].address])
        lab["agents-a"].link_down()
"""

from __future__ import annotations

import os
import re
import secrets
import shutil
import signal
import subprocess
import time
import weakref
from collections.abc import Iterable, Sequence

import pytest

PREFIX = "ldrtns"
"""Every namespace this harness makes is named ``ldrtns-<creator pid>-<run token>-<role>``."""

SUBNET = "10.200.0"
"""The lab's private /24; the switch has no address, hosts get .1, .2, ..."""

_COMMAND_TIMEOUT_S = 10.0
_NAME = re.compile(rf"^{PREFIX}-(\d+)-([0-9a-f]+)-([a-z0-9-]+)$")
_ROLE = re.compile(r"^[a-z][a-z0-9-]{0,19}$")


class NetnsError(RuntimeError):
    """A namespace could not be set up or an ``ip`` command failed."""


def _ip(*args: str, timeout: float = _COMMAND_TIMEOUT_S) -> str:
    """Run one ``ip`` command; raise :class:`NetnsError` with its stderr if it fails."""
    argv = ["ip", *args]
    try:
        done = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        raise NetnsError(f"{' '.join(argv)}: no answer within {timeout} s") from exc
    if done.returncode != 0:
        raise NetnsError(f"{' '.join(argv)}: {done.stderr.strip() or f'exit {done.returncode}'}")
    return done.stdout


def available() -> str | None:
    """Return why namespaces cannot be made here, or None if they can."""
    if shutil.which("ip") is None:
        return "the ip command (iproute2) is not installed"
    if os.geteuid() != 0:
        return "network namespaces need root"
    return None


def list_namespaces() -> list[str]:
    """Names of all network namespaces known to ``ip netns``."""
    return [line.split()[0] for line in _ip("netns", "list").splitlines() if line.strip()]


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _kill_namespace_processes(namespace: str, grace_s: float = 1.0) -> None:
    """SIGTERM, then SIGKILL, every process inside ``namespace`` (by pid), and reap ours."""
    def pids() -> list[int]:
        try:
            return [int(p) for p in _ip("netns", "pids", namespace).split()]
        except NetnsError:
            return []

    for sig in (signal.SIGTERM, signal.SIGKILL):
        remaining = pids()
        if not remaining:
            return
        for pid in remaining:
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + grace_s
        while time.monotonic() < deadline:
            for pid in remaining:
                try:  # reap our own children so they do not linger as zombies in the list
                    os.waitpid(pid, os.WNOHANG)
                except ChildProcessError:
                    pass
            if not pids():
                return
            time.sleep(0.02)


def delete_namespace(namespace: str) -> None:
    """Kill what runs in ``namespace`` and delete it (its veth ends go with it)."""
    _kill_namespace_processes(namespace)
    try:
        _ip("netns", "del", namespace)
    except NetnsError:
        if namespace in list_namespaces():
            raise


def remove_stale(prefix: str = PREFIX) -> list[str]:
    """Delete namespaces of this harness whose creating process has exited; return their names."""
    removed = []
    for name in list_namespaces():
        match = _NAME.match(name)
        if match and name.startswith(prefix) and not _pid_alive(int(match.group(1))):
            delete_namespace(name)
            removed.append(name)
    return removed


class Host:
    """One simulated machine: a network namespace with ``eth0`` at :attr:`address`."""

    def __init__(self, lab: NetnsLab, role: str, namespace: str, address: str, port: str):
        self.lab = lab
        self.role = role
        self.namespace = namespace
        self.address = address
        self._switch_port = port

    def __repr__(self) -> str:
        return f"Host({self.role!r}, {self.address})"

    def argv(self, argv: Sequence[str]) -> list[str]:
        """The command line that runs ``argv`` inside this host."""
        return ["ip", "netns", "exec", self.namespace, *argv]

    def popen(self, argv: Sequence[str], **kwargs) -> subprocess.Popen:
        """Start ``argv`` inside this host; the lab kills it on close if it still runs."""
        process = subprocess.Popen(self.argv(argv), **kwargs)
        self.lab._processes.append(process)
        return process

    def run(self, argv: Sequence[str], timeout: float = _COMMAND_TIMEOUT_S,
            check: bool = True) -> subprocess.CompletedProcess:
        """Run ``argv`` inside this host to completion (bounded by ``timeout`` seconds)."""
        return subprocess.run(self.argv(argv), capture_output=True, text=True,
                              timeout=timeout, check=check)

    def link_down(self) -> None:
        """Unplug this host's cable: its switch port goes down, the host sees no carrier."""
        _ip("-n", self.lab.switch, "link", "set", "dev", self._switch_port, "down")

    def link_up(self) -> None:
        """Plug the cable back in."""
        _ip("-n", self.lab.switch, "link", "set", "dev", self._switch_port, "up")

    def link_is_up(self) -> bool:
        """Whether the host's ``eth0`` has carrier (the switch port is up)."""
        out = _ip("-n", self.namespace, "-o", "link", "show", "dev", "eth0")
        return "LOWER_UP" in out and "NO-CARRIER" not in out


class NetnsLab:
    """Hosts in namespaces on one virtual switch; see the module docstring."""

    def __init__(self, roles: Iterable[str], prefix: str = PREFIX):
        roles = list(roles)
        why = available()
        if why:
            raise NetnsError(f"cannot build a network-namespace lab: {why}")
        if not roles or len(roles) > 200:
            raise NetnsError(f"a lab needs 1 to 200 hosts, got {len(roles)}")
        for role in roles:
            if not _ROLE.match(role) or role == "switch":
                raise NetnsError(f"host name {role!r}: use 1-20 of a-z, 0-9, '-', "
                                 "starting with a letter (not 'switch')")
        if len(set(roles)) != len(roles):
            raise NetnsError(f"host names must be unique, got {roles}")
        self.stale_removed = remove_stale(prefix)
        self.token = f"{os.getpid()}-{secrets.token_hex(3)}"
        self.switch = f"{prefix}-{self.token}-switch"
        self._namespaces: list[str] = []
        self._processes: list[subprocess.Popen] = []
        self.hosts: dict[str, Host] = {}
        # Runs at close() or, if a test crashed before closing, at interpreter exit.
        self._finalizer = weakref.finalize(self, _teardown, self._namespaces, self._processes)
        try:
            self._build(prefix, roles)
        except BaseException:
            self.close()
            raise

    def _add_namespace(self, name: str) -> None:
        _ip("netns", "add", name)
        self._namespaces.append(name)
        _ip("-n", name, "link", "set", "dev", "lo", "up")

    def _build(self, prefix: str, roles: list[str]) -> None:
        self._add_namespace(self.switch)
        _ip("-n", self.switch, "link", "add", "br0", "type", "bridge",
            "forward_delay", "0", "stp_state", "0")
        _ip("-n", self.switch, "link", "set", "dev", "br0", "up")
        for index, role in enumerate(roles, start=1):
            namespace = f"{prefix}-{self.token}-{role}"
            self._add_namespace(namespace)
            port = f"port{index}"
            # Both ends are created directly inside their namespaces: no name ever appears
            # in the root namespace, so parallel labs cannot collide on interface names.
            _ip("link", "add", "eth0", "netns", namespace, "type", "veth",
                "peer", "name", port, "netns", self.switch)
            _ip("-n", self.switch, "link", "set", "dev", port, "master", "br0")
            _ip("-n", self.switch, "link", "set", "dev", port, "up")
            address = f"{SUBNET}.{index}"
            _ip("-n", namespace, "addr", "add", f"{address}/24", "dev", "eth0")
            _ip("-n", namespace, "link", "set", "dev", "eth0", "up")
            self.hosts[role] = Host(self, role, namespace, address, port)

    def __getitem__(self, role: str) -> Host:
        return self.hosts[role]

    def __enter__(self) -> NetnsLab:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    @property
    def namespaces(self) -> list[str]:
        """The lab's namespace names (switch first)."""
        return list(self._namespaces)

    def close(self) -> None:
        """Kill every process in the lab and delete its namespaces; safe to call twice."""
        self._finalizer()


def _teardown(namespaces: list[str], processes: list[subprocess.Popen]) -> None:
    for process in processes:
        if process.poll() is None:
            process.kill()
    for process in processes:
        try:
            process.wait(timeout=_COMMAND_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            pass
    errors = []
    for name in reversed(namespaces):
        try:
            delete_namespace(name)
        except NetnsError as exc:
            errors.append(str(exc))
    namespaces.clear()
    processes.clear()
    if errors:
        raise NetnsError("; ".join(errors))


@pytest.fixture
def netns_lab():
    """Factory fixture: ``lab = netns_lab(["broker", "a", "b"])``; every lab closed at teardown."""
    labs: list[NetnsLab] = []

    def make(roles: Iterable[str]) -> NetnsLab:
        lab = NetnsLab(roles)
        labs.append(lab)
        return lab

    yield make
    for lab in labs:
        lab.close()
