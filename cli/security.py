"""The broker's and the agent's security flags, turned into typed settings (docs/security.md).

The settings themselves (TLS, user/password, access control) are built by runtime.security;
this module only reads flags, files and the password's environment variable, and says in
one line (:class:`runtime.security.SecurityError`) what is unusable.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cli.parsing import parse_ids
from runtime import wire
from runtime.security import (
    ALL_ROBOTS,
    PASSWORD_ENV,
    VIEW,
    Credentials,
    SecurityError,
    TlsSettings,
    access_control_settings,
    check_files,
    check_readable,
    credentials_settings,
    dictionary_settings,
    endpoint_is_tls,
    node_grants,
    tls_connect_settings,
    tls_listen_settings,
    viewer_grants,
)


def parse_grant(text: str, robots: int | None = None) -> tuple[str, tuple[int, ...] | str | None]:
    """``NAME=IDS`` (ids and ranges like ``0-2,5``, ``*``, or ``view``) -> (name, ids,
    ALL_ROBOTS or VIEW)."""
    name, sep, ids_text = text.partition("=")
    if not sep or re.fullmatch(wire.NAME_PATTERN[1:-1], name) is None:
        raise SecurityError(f"--grant takes NAME=IDS with NAME matching {wire.NAME_PATTERN} "
                            f"(e.g. agent-a=0-2), got {text!r}")
    if ids_text.strip() == "*":
        return name, ALL_ROBOTS
    if ids_text.strip() == VIEW:
        return name, VIEW
    try:
        ids = tuple(parse_ids(ids_text))
    except ValueError as exc:
        raise SecurityError(f"--grant {text}: {str(exc).replace('--ids', 'IDS')}") from None
    if robots is not None and ids and max(ids) >= robots:
        raise SecurityError(f"--grant {text}: robot ids must be in 0..{robots - 1}")
    return name, ids




def add_tls_flags(parser, *, broker: bool) -> None:
    """--tls-ca/--tls-cert/--tls-key (and --mtls on the broker)."""
    side = "the broker's" if broker else "this agent's client"
    parser.add_argument("--tls-ca", metavar="PEM",
                        help="root CA that signed the other side's certificate (tls/ endpoints)")
    parser.add_argument("--tls-cert", metavar="PEM", help=f"{side} certificate")
    parser.add_argument("--tls-key", metavar="PEM", help=f"{side} private key")
    if broker:
        parser.add_argument("--mtls", action="store_true",
                            help="require client certificates signed by --tls-ca (mutual TLS); "
                                 "their common names are the identities of --grant")


def add_broker_flags(parser) -> None:
    """The broker's security flags (docs/security.md)."""
    add_tls_flags(parser, broker=True)
    parser.add_argument("--users", metavar="FILE",
                        help="admit only agents with a user:password line of FILE")
    parser.add_argument("--grant", action="append", default=[], metavar="NAME=IDS",
                        help="identity NAME (a --users user, or a certificate common name "
                             "with --mtls) may join as node NAME for robots IDS, and nothing "
                             "else (Zenoh access control); NAME=view: may only watch the "
                             "state stream (launch.py view); repeatable")


def add_agent_flags(parser) -> None:
    """The agent's security flags (docs/security.md)."""
    add_tls_flags(parser, broker=False)
    parser.add_argument("--user", help="user name to authenticate with (the password from "
                                       f"--password-file or ${PASSWORD_ENV}); also the node name")
    parser.add_argument("--password-file", metavar="FILE", help="file holding the password")


def _tls_from(args, *, listening: bool) -> TlsSettings | None:
    if not (args.tls_ca or args.tls_cert or args.tls_key or getattr(args, "mtls", False)):
        return None
    if not args.tls_ca:
        raise SecurityError("TLS: --tls-ca is required with --tls-cert, --tls-key or --mtls")
    mutual = getattr(args, "mtls", False) or (not listening and args.tls_cert is not None)
    tls = TlsSettings(args.tls_ca, args.tls_cert, args.tls_key, mutual=mutual)
    check_files(tls, listening=listening)
    return tls


def broker_settings(args, listen: Sequence[str], run: str,
                    robots: int) -> tuple[dict[str, Any], dict | None]:
    """From the broker's flags: (Zenoh config keys, roster {node: ids or ALL_ROBOTS} or None).

    Raises :class:`SecurityError` (one line) for unusable combinations or files.
    """
    extra: dict[str, Any] = {}
    tls = _tls_from(args, listening=True)
    if tls is not None:
        if not any(endpoint_is_tls(e) for e in listen):
            raise SecurityError("TLS flags given but no --listen tls/HOST:PORT endpoint")
        extra |= tls_listen_settings(tls)
    elif any(endpoint_is_tls(e) for e in listen):
        raise SecurityError("a tls/ endpoint needs --tls-ca, --tls-cert and --tls-key")
    if args.users:
        check_files(dictionary_file=args.users)
        extra |= dictionary_settings(args.users)
    roster = None
    if args.grant:
        if not args.users and not (tls is not None and tls.mutual):
            raise SecurityError("--grant needs identities to bind: --users FILE or --mtls")
        roster, viewers = {}, []
        for text in args.grant:
            name, ids = parse_grant(text, robots)
            if name in roster or name in viewers:
                raise SecurityError(f"--grant: {name} granted twice")
            if ids == VIEW:
                viewers.append(name)
            else:
                roster[name] = ids
        by = "usernames" if args.users else "cert_common_names"
        extra |= access_control_settings(node_grants(run, roster, by) + viewer_grants(run, viewers, by))
    return extra, roster


def agent_settings(args) -> tuple[dict[str, Any], TlsSettings | None, Credentials | None]:
    """From the agent's flags: (Zenoh config keys, TLS settings, credentials)."""
    extra: dict[str, Any] = {}
    tls = _tls_from(args, listening=False)
    if tls is not None:
        extra |= tls_connect_settings(tls)
    elif any(endpoint_is_tls(e) for e in args.connect):
        raise SecurityError("a tls/ endpoint needs --tls-ca (the CA that signed the broker)")
    credentials = None
    if args.user is not None:
        if args.password_file:
            check_readable(args.password_file, "password")
            password = Path(args.password_file).read_text().strip("\r\n")
        else:
            password = os.environ.get(PASSWORD_ENV, "")
        if not password:
            raise SecurityError(f"--user {args.user}: give the password with --password-file "
                                f"or ${PASSWORD_ENV}")
        credentials = Credentials(args.user, password)
        extra |= credentials_settings(credentials)
    elif args.password_file:
        raise SecurityError("--password-file needs --user")
    return extra, tls, credentials
