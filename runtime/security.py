"""Zenoh security settings: TLS links, user/password authentication, access control.

Every builder here is a pure function from typed settings to a mapping of Zenoh config keys
to JSON values, the shape :mod:`runtime.transport` takes as ``extra`` (each pair becomes one
``Config.insert_json5(key, json.dumps(value))``). The files named must exist; that is
checked once, by :func:`check_files`, with a one-line :class:`SecurityError` naming what
is missing. :func:`explain_connect_failure` turns Zenoh's bare "Unable to connect ...
Timeout!" into the reason (wrong CA, not TLS, client certificate required, ...).

What Zenoh enforces, measured with eclipse-zenoh 1.10.2, is written up in
``docs/security.md``: in short, the broker's router checks TLS certificates, passwords
(a challenge-response, the password never crosses the wire) and access-control rules before
any sample reaches the broker's code, and ACL subjects are matched by authenticated
identity (user name or client-certificate common name), never by a claimed session id.
"""

from __future__ import annotations

import errno
import os
import socket
import ssl
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import msgspec

from runtime import wire
from runtime.state_stream import state_key

TLS_KEYS = "transport/link/tls"
USRPWD_KEYS = "transport/auth/usrpwd"

# Zenoh 1.x ACL message kinds used below (AclMessage in zenoh-config).
_SUBSCRIBE = ("declare_subscriber",)
_LIVELINESS = ("liveliness_token", "declare_liveliness_subscriber", "liveliness_query")


class SecurityError(ValueError):
    """A security setting is unusable; the message is one line naming the file or flag."""


class TlsSettings(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """One side's TLS material (PEM file paths).

    ``root_ca`` is the CA that signed the *other* side: the broker's certificate for an
    agent; the agents' client certificates for a broker with ``mutual``. ``certificate`` and
    ``private_key`` are this side's own: required on the broker (it listens), and on an agent
    only for mutual TLS. ``verify_name`` (agent side): the broker's certificate must name the
    address dialled (a subject alternative name), as rustls checks by default.
    """

    root_ca: str
    certificate: str | None = None
    private_key: str | None = None
    mutual: bool = False
    verify_name: bool = True


class Credentials(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """A user/password an agent presents to the broker (Zenoh usrpwd authentication)."""

    user: str
    password: str


class Grant(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """What one authenticated subject may do on the broker's router.

    The subject is matched by ``usernames`` (usrpwd) or ``cert_common_names`` (mutual TLS).
    ``publish``: key expressions it may put on (the broker's inbound keys for its robots).
    ``subscribe``: key expressions it may declare subscribers on *and* receive samples from
    (its robots' outbound keys). ``liveliness``: key expressions for its liveliness tokens.
    ``matching``: the broker's subscriptions the subject may be told about (default: the
    ``publish`` keys). A client whose router hides every matching subscriber drops its puts
    before sending them, and the ACL filters a declaration by its whole key, so a grant for
    ``node/a/up`` must also let the broker's ``node/*/up`` subscription through (measured).
    """

    subject: str
    usernames: tuple[str, ...] = ()
    cert_common_names: tuple[str, ...] = ()
    publish: tuple[str, ...] = ()
    subscribe: tuple[str, ...] = ()
    liveliness: tuple[str, ...] = ()
    matching: tuple[str, ...] = ()
    watch: tuple[str, ...] = ()  # liveliness tokens it may watch, never declare


def endpoint_is_tls(endpoint: str) -> bool:
    """True for ``tls/HOST:PORT`` endpoints."""
    return endpoint.split("/", 1)[0] == "tls"


def check_files(tls: TlsSettings | None = None, *, dictionary_file: str | None = None,
                listening: bool = False) -> None:
    """Raise :class:`SecurityError` unless every file the settings name is readable and,
    for a listening (broker) side, a certificate and key are given."""
    if tls is not None:
        named = {"root CA": tls.root_ca, "certificate": tls.certificate,
                 "private key": tls.private_key}
        for what, path in named.items():
            if path is not None:
                check_readable(path, f"TLS {what}")
        if (tls.certificate is None) != (tls.private_key is None):
            raise SecurityError("TLS: give both a certificate and its private key, or neither")
        if listening and tls.certificate is None:
            raise SecurityError("TLS: a listening broker needs a certificate and private key")
        if not listening and tls.mutual and tls.certificate is None:
            raise SecurityError("mutual TLS: an agent needs a client certificate and key")
    if dictionary_file is not None:
        check_readable(dictionary_file, "user/password dictionary")
        for number, line in enumerate(Path(dictionary_file).read_text().splitlines(), 1):
            if line.strip() and ":" not in line:
                raise SecurityError(f"user/password dictionary {dictionary_file} line "
                                    f"{number}: expected user:password")


def check_readable(path: str, what: str) -> None:
    if not os.path.isfile(path):
        raise SecurityError(f"{what} file not found: {path}")
    if not os.access(path, os.R_OK):
        raise SecurityError(f"{what} file not readable: {path}")


def tls_listen_settings(tls: TlsSettings) -> dict[str, Any]:
    """Zenoh keys for a broker listening on ``tls/`` endpoints (mutual TLS if ``tls.mutual``)."""
    if tls.certificate is None or tls.private_key is None:
        raise SecurityError("TLS: a listening broker needs a certificate and private key")
    return {
        f"{TLS_KEYS}/root_ca_certificate": _absolute(tls.root_ca),
        f"{TLS_KEYS}/listen_certificate": _absolute(tls.certificate),
        f"{TLS_KEYS}/listen_private_key": _absolute(tls.private_key),
        f"{TLS_KEYS}/enable_mtls": tls.mutual,
    }


def tls_connect_settings(tls: TlsSettings) -> dict[str, Any]:
    """Zenoh keys for an agent connecting to ``tls/`` endpoints."""
    settings: dict[str, Any] = {
        f"{TLS_KEYS}/root_ca_certificate": _absolute(tls.root_ca),
        f"{TLS_KEYS}/verify_name_on_connect": tls.verify_name,
    }
    if tls.mutual:
        if tls.certificate is None or tls.private_key is None:
            raise SecurityError("mutual TLS: an agent needs a client certificate and key")
        settings |= {
            f"{TLS_KEYS}/enable_mtls": True,
            f"{TLS_KEYS}/connect_certificate": _absolute(tls.certificate),
            f"{TLS_KEYS}/connect_private_key": _absolute(tls.private_key),
        }
    return settings


def credentials_settings(credentials: Credentials) -> dict[str, Any]:
    """Zenoh keys for an agent that authenticates with a user name and password."""
    if not credentials.user or ":" in credentials.user:
        raise SecurityError(f"user name {credentials.user!r}: must be non-empty, without ':'")
    if not credentials.password:
        raise SecurityError(f"user {credentials.user!r}: the password is empty")
    return {f"{USRPWD_KEYS}/user": credentials.user,
            f"{USRPWD_KEYS}/password": credentials.password}


def dictionary_settings(dictionary_file: str) -> dict[str, Any]:
    """Zenoh keys for a broker that admits only the ``user:password`` lines of a file.

    With this set, a session without credentials or with a wrong password is refused at
    connection time (measured: the client's open() times out after ``connect/timeout_ms``).
    """
    return {f"{USRPWD_KEYS}/dictionary_file": _absolute(dictionary_file)}


def dictionary_text(credentials: Iterable[Credentials]) -> str:
    """The text of a Zenoh ``user:password`` dictionary file (credentials validated)."""
    lines = []
    for item in credentials:
        credentials_settings(item)  # validates
        if "\n" in item.password:
            raise SecurityError(f"user {item.user!r}: the password contains a newline")
        lines.append(f"{item.user}:{item.password}\n")
    return "".join(lines)


def write_dictionary(path: str | os.PathLike, credentials: Iterable[Credentials]) -> Path:
    """Write a Zenoh ``user:password`` dictionary file readable by its owner only."""
    text = dictionary_text(credentials)
    path = Path(path)
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(descriptor, "w") as handle:
        handle.write(text)
    return path


def access_control_settings(grants: Sequence[Grant]) -> dict[str, Any]:
    """Zenoh ``access_control`` for the broker's router: deny by default, allow each grant.

    The broker's own session is the router, so its local publications and subscriptions are
    not filtered; the rules apply to what crosses the links of the agents' sessions.
    Ingress ``put`` is allowed only on keys *included* in a grant's ``publish`` (a wildcard
    put such as ``robot/*/cmd`` is refused, measured); egress ``put`` only on its
    ``subscribe`` keys, so a session subscribed to ``**`` still receives only its own robots'
    traffic.
    """
    rules: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    seen: set[str] = set()
    for grant in grants:
        if grant.subject in seen:
            raise SecurityError(f"access control: subject {grant.subject!r} granted twice")
        seen.add(grant.subject)
        if not grant.usernames and not grant.cert_common_names:
            raise SecurityError(f"access control: subject {grant.subject!r} has no user name "
                                "or certificate common name to match")
        subject: dict[str, Any] = {"id": grant.subject}
        if grant.usernames:
            subject["usernames"] = list(grant.usernames)
        if grant.cert_common_names:
            subject["cert_common_names"] = list(grant.cert_common_names)
        subjects.append(subject)
        own_rules = []
        for suffix, messages, flows, keys in (
            ("publish", ("put",), ("ingress",), grant.publish),
            # The broker's subscription must reach the agent, or the agent's declared
            # publisher, seeing no subscriber, drops its puts before sending (measured).
            ("matching", _SUBSCRIBE, ("egress",), grant.matching or grant.publish),
            ("subscribe", _SUBSCRIBE, ("ingress",), grant.subscribe),
            ("receive", ("put",), ("egress",), grant.subscribe),
            ("liveliness", _LIVELINESS, ("ingress", "egress"), grant.liveliness),
            ("watch", ("declare_liveliness_subscriber",), ("ingress",), grant.watch),
            ("watch-tokens", ("liveliness_token",), ("egress",), grant.watch),
        ):
            if keys:
                rule_id = f"{grant.subject}/{suffix}"
                rules.append({"id": rule_id, "permission": "allow", "messages": list(messages),
                              "flows": list(flows), "key_exprs": list(keys)})
                own_rules.append(rule_id)
        if own_rules:
            policies.append({"rules": own_rules, "subjects": [grant.subject]})
    return {"access_control": {"enabled": True, "default_permission": "deny",
                               "rules": rules, "subjects": subjects, "policies": policies}}


def robot_grants(roster: Mapping[str, Sequence[int]], *,
                 inbound: Callable[[int], Iterable[str]],
                 outbound: Callable[[int], Iterable[str]],
                 liveliness: Callable[[int], Iterable[str]] = lambda _robot: (),
                 by: str = "usernames") -> list[Grant]:
    """One :class:`Grant` per agent identity in ``roster`` (identity -> the robot ids it
    runs), from the key layout: ``inbound(i)`` are the keys robot ``i`` publishes to the
    broker on, ``outbound(i)`` those the broker publishes to robot ``i`` on. ``by`` says
    whether identities are user names or client-certificate common names."""
    if by not in ("usernames", "cert_common_names"):
        raise SecurityError(f"robot grants: by must be usernames or cert_common_names, got {by!r}")
    owner: dict[int, str] = {}
    grants = []
    for identity, robots in roster.items():
        for robot in robots:
            if robot in owner:
                raise SecurityError(f"robot {robot} is granted to both {owner[robot]!r} "
                                    f"and {identity!r}")
            owner[robot] = identity
        grants.append(Grant(
            subject=f"agent-{identity}",
            **{by: (identity,)},
            publish=tuple(k for r in robots for k in inbound(r)),
            subscribe=tuple(k for r in robots for k in outbound(r)),
            liveliness=tuple(k for r in robots for k in liveliness(r)),
        ))
    return grants


def _absolute(path: str) -> str:
    # Zenoh resolves relative paths against its own working directory; be explicit. Not
    # resolve(): it would follow /dev/fd/N of an in-memory file to a name that does not exist.
    return os.path.abspath(os.path.expanduser(path))


def explain_connect_failure(endpoint: str, *, tls: TlsSettings | None = None,
                            credentials: Credentials | None = None,
                            timeout_s: float = 2.0) -> str:
    """Why a Zenoh client could not connect to ``endpoint``, in one line.

    Zenoh reports every refusal as the same connect timeout; this probes the endpoint with
    the standard library (a TCP connect, then a TLS handshake with the same CA and client
    certificate) to tell the cases apart. Only ``tcp/`` and ``tls/`` endpoints are probed.
    """
    protocol, _, address = endpoint.partition("/")
    address = address.split("#", 1)[0].split("?", 1)[0]
    host, _, port_text = address.rpartition(":")
    host = host.strip("[]")
    if protocol not in ("tcp", "tls") or not host or not port_text.isdigit():
        return f"cannot connect to {endpoint} (not a tcp/ or tls/ HOST:PORT endpoint)"
    port = int(port_text)
    try:
        raw = socket.create_connection((host, port), timeout=timeout_s)
    except ConnectionRefusedError:
        return f"cannot connect to {endpoint}: nothing listens on {host}:{port} (is the broker running?)"
    except TimeoutError:
        return (f"cannot connect to {endpoint}: {host}:{port} did not answer within {timeout_s} s "
                "(network down or firewalled)")
    except OSError as exc:
        reason = errno.errorcode.get(exc.errno or 0, "") or str(exc)
        return f"cannot connect to {endpoint}: {host}:{port} unreachable ({exc.strerror or reason})"
    with raw:
        if protocol == "tcp":
            # A plain Zenoh port waits for the rest of a frame instead of answering: keep the
            # wait short. A TLS port answers a hello at once.
            raw.settimeout(min(timeout_s, 1.0))
            probe = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
            probe.check_hostname = False
            probe.verify_mode = ssl.CERT_NONE
            try:
                with probe.wrap_socket(raw, server_hostname=host):
                    return (f"cannot connect to {endpoint}: the broker speaks TLS on this port; "
                            f"connect with tls/{host}:{port} and its root CA")
            except (ssl.SSLError, OSError):
                pass
            return _refused_session(endpoint, credentials)
    return _explain_tls(endpoint, host, port, tls, credentials, timeout_s)


def _explain_tls(endpoint: str, host: str, port: int, tls: TlsSettings | None,
                 credentials: Credentials | None, timeout_s: float) -> str:
    if tls is None:
        return f"cannot connect to {endpoint}: a tls/ endpoint needs a root CA (--tls-ca)"
    context = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    context.check_hostname = tls.verify_name
    try:
        context.load_verify_locations(cafile=tls.root_ca)
        if tls.certificate and tls.private_key:
            context.load_cert_chain(tls.certificate, tls.private_key)
    except (OSError, ssl.SSLError) as exc:
        return f"cannot connect to {endpoint}: unusable TLS files ({exc})"
    try:
        raw = socket.create_connection((host, port), timeout=timeout_s)
    except OSError as exc:
        return f"cannot connect to {endpoint}: {exc}"
    try:
        with context.wrap_socket(raw, server_hostname=host) as channel:
            # TLS 1.3: a server that rejects our client certificate (or wanted one) says so
            # with an alert after the handshake; Zenoh's server waits for our first frame.
            channel.settimeout(min(timeout_s, 0.5))
            try:
                channel.recv(1)
            except TimeoutError:
                return _refused_session(endpoint, credentials, tls_ok=True)
            except ssl.SSLError as exc:
                return _client_certificate_refused(endpoint, exc, tls)
            return _refused_session(endpoint, credentials, tls_ok=True)
    except ssl.SSLCertVerificationError as exc:
        detail = exc.verify_message or exc.reason or "verification failed"
        if "hostname" in detail.lower() or "ip address mismatch" in detail.lower():
            return (f"cannot connect to {endpoint}: the broker's certificate does not name "
                    f"{host} ({detail})")
        return (f"cannot connect to {endpoint}: the broker's certificate is not trusted by "
                f"the root CA {tls.root_ca} ({detail})")
    except ssl.SSLError as exc:
        if exc.reason in ("WRONG_VERSION_NUMBER", "UNEXPECTED_EOF_WHILE_READING",
                          "RECORD_LAYER_FAILURE", "PACKET_LENGTH_TOO_LONG"):
            return (f"cannot connect to {endpoint}: the broker does not speak TLS on this "
                    "port (is it a tcp/ endpoint?)")
        return _client_certificate_refused(endpoint, exc, tls)
    except TimeoutError:
        return (f"cannot connect to {endpoint}: no TLS answer within {timeout_s} s: the "
                "broker does not speak TLS on this port (is it a tcp/ endpoint?)")
    except (ConnectionResetError, BrokenPipeError, EOFError):
        return (f"cannot connect to {endpoint}: the broker closed the TLS handshake "
                "(it may require a client certificate: mutual TLS)")
    except OSError as exc:
        return f"cannot connect to {endpoint}: {exc}"


def _client_certificate_refused(endpoint: str, exc: ssl.SSLError, tls: TlsSettings) -> str:
    reason = (exc.reason or str(exc)).upper()
    if "CERTIFICATE_REQUIRED" in reason or (not tls.certificate and "HANDSHAKE" in reason):
        return (f"cannot connect to {endpoint}: the broker requires a client certificate "
                "(mutual TLS: --tls-cert and --tls-key)")
    if "UNKNOWN_CA" in reason or "BAD_CERTIFICATE" in reason or "CERTIFICATE" in reason:
        return (f"cannot connect to {endpoint}: the broker rejected our client certificate "
                f"{tls.certificate} (not signed by a CA it trusts)")
    return f"cannot connect to {endpoint}: TLS failed ({exc.reason or exc})"


def _refused_session(endpoint: str, credentials: Credentials | None, tls_ok: bool = False) -> str:
    link = "TLS is fine, but " if tls_ok else ""
    if credentials is None:
        return (f"cannot connect to {endpoint}: {link}the broker refused the Zenoh session "
                "(it may require a user and password)")
    return (f"cannot connect to {endpoint}: {link}the broker refused the Zenoh session "
            f"(user {credentials.user!r}: wrong password or unknown user?)")



PASSWORD_ENV = "LDRT_ZENOH_PASSWORD"
"""An agent's password may come from this environment variable (argv is visible in ``ps``)."""

ALL_ROBOTS = None  # a grant "NAME=*": that identity may drive any robot through any node
VIEW = "view"  # a grant "NAME=view": that identity may only watch the state stream



def node_grants(run: str, roster: Mapping[str, tuple[int, ...] | None], by: str) -> list[Grant]:
    """ACL grants for the wire's key layout: identity NAME may use node NAME's keys (its up
    key, Join included; its down key; its liveliness token) and watch the broker's token.
    An ``ALL_ROBOTS`` identity may use every node's keys (one trusted identity, e.g. the
    agents ``launch.py`` starts itself)."""

    grants = []
    for name, ids in roster.items():
        node = "*" if ids is ALL_ROBOTS else name
        grants.append(Grant(
            subject=f"node-{name}", **{by: (name,)},
            publish=(wire.up_key(run, node),),
            matching=(wire.all_up_keys(run),),
            subscribe=(wire.down_key(run, node),),
            liveliness=(wire.node_token_key(run, node), wire.broker_token_key(run))))
    return grants


def viewer_grants(run: str, viewers: Sequence[str], by: str) -> list[Grant]:
    """ACL grants for read-only viewers (``--grant NAME=view``): each may subscribe to the
    broker's state stream and watch the broker's liveliness token, and nothing else: no put
    on any key, no token of its own."""
    return [Grant(subject=f"viewer-{name}", **{by: (name,)}, subscribe=(state_key(run),),
                  watch=(wire.broker_token_key(run),)) for name in viewers]
