"""Zenoh plumbing shared by the world broker and the robot agents.

Two jobs, nothing else:

* build Zenoh ``Config`` objects: a *router* for the broker (it listens; no separate
  ``zenohd`` is needed) and a *client* for agents (they connect to the broker); multicast
  scouting off so two runs on one machine never find each other, and the router's scouting
  delay at 0 (its default 500 ms would dominate start-up, see docs/zenoh.md);
* bridge Zenoh's subscriber callbacks, which run on a Zenoh thread, into asyncio through a
  bounded :class:`Inbox`, so the callback is a non-blocking hand-off (a slow callback would
  stall the whole session) and the event loop does all the work.

Protocol messages are published with ``CongestionControl.BLOCK`` and
``Reliability.RELIABLE`` (:func:`declare_reliable_publisher`): Zenoh's default ``DROP``
silently loses messages under bursts, and loss in this simulator must only come from the
network model the broker applies on purpose.
"""

from __future__ import annotations

import asyncio
import collections
import json
import re
import socket
import threading
from collections.abc import Sequence
from typing import Any

import zenoh

DEFAULT_INBOX_SIZE = 65_536  # far above what one lock-step phase can legitimately queue
# Zenoh's link protocols; those after "unixsock-stream" take HOST:PORT addresses.
IP_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")
PROTOCOLS = (*IP_PROTOCOLS, "unixsock-stream", "unixpipe", "serial", "vsock")


class TransportError(RuntimeError):
    """A Zenoh session could not be opened (bad endpoint, nobody listening, port taken)."""


SHM_POOL_BYTES = 2 * 1024 * 1024
ZENOH_DEFAULT_SHM_POOL_BYTES = 16 * 1024 * 1024


def check_endpoint(endpoint: str, flag: str = "endpoint") -> None:
    """TransportError (one line) unless ``endpoint`` reads PROTOCOL/ADDRESS, e.g. tcp/HOST:PORT.

    Zenoh checks only the shape, and says so in a nested Rust error; this says what to write.
    """
    example = "e.g. tcp/127.0.0.1:7447"
    protocol, slash, rest = endpoint.partition("/")
    address = rest.split("?", 1)[0].split("#", 1)[0]
    if not slash:
        hint = f": did you mean tcp/{endpoint}?" if re.fullmatch(r".+:\d+", endpoint) else ""
        raise TransportError(f"{flag} {endpoint!r}: an endpoint is PROTOCOL/ADDRESS ({example}){hint}")
    if protocol not in PROTOCOLS:
        raise TransportError(f"{flag} {endpoint!r}: unknown protocol {protocol!r} "
                             f"(one of {', '.join(PROTOCOLS)}; {example})")
    if protocol in IP_PROTOCOLS:
        host, colon, port = address.rpartition(":")
        if not (colon and host and port.isdigit() and int(port) <= 65535):
            raise TransportError(f"{flag} {endpoint!r}: a {protocol} address is HOST:PORT with a "
                                 f"port in [0, 65535] ({example}, tcp/[::1]:7447)")


def _insert(config: zenoh.Config, key: str, value: Any) -> None:
    try:
        config.insert_json5(key, json.dumps(value))
    except zenoh.ZError as exc:
        raise TransportError(f"Zenoh config key {key}: {one_line(exc, located=False)}") from None


def _base_config(mode: str, extra: dict[str, Any] | None, config_file: str | None) -> zenoh.Config:
    try:  # a user's file (--zenoh-config) may be missing, malformed or name unknown keys
        config = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    except zenoh.ZError as exc:
        raise TransportError(f"Zenoh config file {config_file}: {one_line(exc)}") from None
    _insert(config, "mode", mode)
    _insert(config, "scouting/multicast/enabled", False)
    # On one host Zenoh passes messages over 3 KB through a shared-memory pool of each
    # process, which every receiver maps: its default 16 MiB per process made a third of the
    # broker's resident memory at n = 1,000 (8 agent pools). 2 MiB holds a tick's messages;
    # a message that does not fit goes over the socket. A user's file setting it wins.
    pool = "transport/shared_memory/transport_optimization/pool_size"
    if json.loads(config.get_json(pool)) == ZENOH_DEFAULT_SHM_POOL_BYTES:
        _insert(config, pool, SHM_POOL_BYTES)
    for key, value in (extra or {}).items():
        _insert(config, key, value)
    return config


def router_config(listen: Sequence[str], *, extra: dict[str, Any] | None = None,
                  config_file: str | None = None, flag: str = "listen endpoint") -> zenoh.Config:
    """Config for the broker: a router listening on ``listen`` (e.g. ``tcp/127.0.0.1:7447``).

    ``config_file`` (a Zenoh JSON5 file) is loaded first, so a user's TLS or access-control
    settings survive; ``extra`` maps Zenoh config keys to values inserted last. A malformed
    endpoint is a TransportError naming ``flag``.
    """
    for endpoint in listen:
        check_endpoint(endpoint, flag)
    config = _base_config("router", extra, config_file)
    _insert(config, "listen/endpoints", list(listen))
    _insert(config, "scouting/delay", 0)
    return config


def client_config(connect: Sequence[str], *, timeout_ms: int = 5000,
                  extra: dict[str, Any] | None = None, config_file: str | None = None,
                  flag: str = "connect endpoint") -> zenoh.Config:
    """Config for an agent: a client that connects to the broker at ``connect``.

    Opening fails with :class:`TransportError` after ``timeout_ms`` if nobody listens there.
    """
    for endpoint in connect:
        check_endpoint(endpoint, flag)
    config = _base_config("client", extra, config_file)
    _insert(config, "connect/endpoints", list(connect))
    _insert(config, "connect/timeout_ms", int(timeout_ms))
    return config


def open_session(config: zenoh.Config) -> zenoh.Session:
    """Open a session; a failure becomes a one-line :class:`TransportError`.

    The caller must close it (``with`` or ``finally``): an open session with callback
    subscribers makes the interpreter hang at exit (docs/zenoh.md).
    """
    try:
        return zenoh.open(config)
    except zenoh.ZError as exc:
        raise TransportError(one_line(exc)) from None


def endpoint_listens(endpoint: str, timeout_s: float = 1.0) -> bool | None:
    """Does anything accept TCP connections at a ``tcp/`` or ``tls/`` endpoint?

    False when the host refuses (it is up and nothing listens on the port: the process is
    gone), True when a connection opens, None when that cannot be told (no answer within
    ``timeout_s``, unreachable, another kind of endpoint). A standard-library probe, because
    Zenoh reports every failed connection alike.
    """
    protocol, _, address = endpoint.partition("/")
    host, _, port = address.split("#", 1)[0].split("?", 1)[0].rpartition(":")
    if protocol not in ("tcp", "tls") or not host or not port.isdigit():
        return None
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
        return True
    except ConnectionRefusedError:
        return False
    except OSError:
        return None


def one_line(exc: BaseException, located: bool = True) -> str:
    """A Zenoh error as one line: its message (and, for a file, the line and column it names),
    without the Rust source location and the nested debug structures it carries."""
    text = re.sub(r" at /\S+\.rs:\d+\.?", "", str(exc)).strip()
    if not text:
        return type(exc).__name__
    message = re.search(r'msg: "((?:[^"\\]|\\.)*)"', text)
    where = re.search(r"line: (\d+), column: (\d+)", text)
    if message:  # Json5Err(Message { msg: "...", location: Some(Location { line, column }) })
        said = message.group(1).replace('\\"', '"')
        return f"line {where[1]}, column {where[2]}: {said}" if located and where else said
    pointer = re.match(r"-->\s*(\d+):(\d+)", text)
    if pointer:  # a parser's report: --> line:column, the source line, "= what it expected"
        expected = re.search(r"^\s*= (.+)$", text, re.M)
        source = re.search(rf"^\s*{pointer[1]} \| (.*)$", text, re.M)
        said = expected[1].strip() if expected else "malformed"
        near = f" (in `{source[1].strip()}`)" if source and source[1].strip() else ""
        return f"line {pointer[1]}, column {pointer[2]}: {said}{near}"
    return text.splitlines()[0].rstrip(". ")


def declare_reliable_publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    """A publisher for protocol messages: reliable, blocking instead of dropping when congested."""
    return session.declare_publisher(
        key,
        congestion_control=zenoh.CongestionControl.BLOCK,
        reliability=zenoh.Reliability.RELIABLE,
    )


DATA, ALIVE, GONE, LINK_UP, LINK_DOWN = "data", "alive", "gone", "link_up", "link_down"
"""Inbox item kinds: a published payload, a liveliness token appearing / disappearing, a
transport to another Zenoh node (key: its role, e.g. "router") opening / closing."""


class Inbox:
    """Bounded hand-off of ``(kind, key, payload)`` items from Zenoh threads to one event loop.

    ``push`` runs on a Zenoh callback thread: it appends and, at most once per batch of
    arrivals, wakes the loop with ``call_soon_threadsafe`` (one wake-up per burst, not per
    message). When ``maxsize`` items are waiting, new ones are dropped and counted in
    ``overflowed``: a flood must not grow memory without bound, nor block Zenoh's thread
    (which would stall every other key of the session). Lock-step protocol traffic never
    comes close to the bound, so only garbage floods are ever dropped here.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop, maxsize: int = DEFAULT_INBOX_SIZE) -> None:
        if maxsize < 1:
            raise ValueError(f"maxsize must be >= 1, got {maxsize}")
        self._loop = loop
        self._maxsize = maxsize
        self._items: collections.deque[tuple[str, str, bytes]] = collections.deque()
        self._lock = threading.Lock()
        self._wake_scheduled = False
        self._ready = asyncio.Event()
        self.overflowed = 0  # dropped because the inbox was full
        self.lost_after_close = 0  # arrived after the loop closed

    def push(self, kind: str, key: str, payload: bytes) -> None:
        """Thread-safe, never blocks: queue one item or count it as overflowed."""
        with self._lock:
            if len(self._items) >= self._maxsize:
                self.overflowed += 1
                return
            self._items.append((kind, key, payload))
            if self._wake_scheduled:
                return
            self._wake_scheduled = True
        try:
            self._loop.call_soon_threadsafe(self._wake)
        except RuntimeError:  # the loop is closed: nobody will read this any more
            with self._lock:
                self.lost_after_close += 1

    def callback(self, sample: zenoh.Sample) -> None:
        """A Zenoh subscriber callback feeding this inbox (copies out key and payload)."""
        self.push(DATA, str(sample.key_expr), sample.payload.to_bytes())

    def liveliness_callback(self, sample: zenoh.Sample) -> None:
        """A Zenoh liveliness-subscriber callback: token appeared (ALIVE) or vanished (GONE)."""
        kind = GONE if sample.kind == zenoh.SampleKind.DELETE else ALIVE
        self.push(kind, str(sample.key_expr), b"")

    def transport_callback(self, event: Any) -> None:
        """A Zenoh transport-events callback: LINK_UP / LINK_DOWN with the peer's role as key."""
        kind = LINK_DOWN if event.kind == zenoh.SampleKind.DELETE else LINK_UP
        self.push(kind, str(event.transport.whatami).rsplit(".", 1)[-1].lower(), b"")

    def _wake(self) -> None:
        with self._lock:
            self._wake_scheduled = False
        self._ready.set()

    def __len__(self) -> int:
        return len(self._items)

    def get_nowait(self) -> tuple[str, str, bytes] | None:
        """The oldest waiting item, or None."""
        try:
            return self._items.popleft()
        except IndexError:
            return None

    async def get(self) -> tuple[str, str, bytes]:
        """Wait for and return the oldest item."""
        while True:
            try:
                return self._items.popleft()
            except IndexError:
                pass
            self._ready.clear()
            if self._items:  # arrived between popleft and clear
                continue
            await self._ready.wait()


class Subscriptions:
    """Subscribers and liveliness tokens of one session feeding one :class:`Inbox`,
    undeclared together (before the event loop closes, see docs/zenoh.md)."""

    def __init__(self, session: zenoh.Session, inbox: Inbox) -> None:
        self._session = session
        self._inbox = inbox
        self._declared: list[Any] = []

    def subscribe(self, key: str) -> None:
        """Deliver samples published on ``key`` (may contain wildcards) as DATA items."""
        self._declared.append(self._session.declare_subscriber(key, self._inbox.callback))

    def watch_liveliness(self, key: str) -> None:
        """Deliver ALIVE/GONE items for liveliness tokens on ``key``, present ones included."""
        self._declared.append(self._session.liveliness().declare_subscriber(
            key, self._inbox.liveliness_callback, history=True))

    def watch_transports(self) -> None:
        """Deliver LINK_UP/LINK_DOWN items as this session's transports open and close
        (a client notices its router vanish within milliseconds this way)."""
        self._declared.append(self._session.info.declare_transport_events_listener(
            self._inbox.transport_callback, history=True))

    def declare_token(self, key: str) -> None:
        """Declare this session's liveliness token ``key`` (gone when the session closes)."""
        self._declared.append(self._session.liveliness().declare_token(key))

    def close(self) -> None:
        """Undeclare everything, last declared first (idempotent)."""
        while self._declared:
            entity = self._declared.pop()
            try:
                entity.undeclare()
            except zenoh.ZError:
                pass  # the session is already closed

    def __enter__(self) -> Subscriptions:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
